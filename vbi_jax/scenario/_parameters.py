"""The named scalar model inputs a sensitivity differentiates with respect to: names, units and meanings,
shared by the campaign's `[sensitivity]` check and the sensitivity stage (which sets them on a system)."""

from __future__ import annotations

#: The named parameters, {name: (unit of its value, meaning)}, in the order the sensitivity lists them. Scale
#: factors (unit "-") multiply the scenario's values, so 1 is the scenario itself. Any other scalar leaf of
#: the coupled system is reachable by its attribute path (`vbi_jax.sensitivity.parameter`).
SENSITIVITY_PARAMETERS: dict[str, tuple[str, str]] = {
    "speed_kmh": ("km/h", "train speed"),
    "bridge_damping_ratio": ("-", "modal damping ratio, the same for every bridge mode"),
    "bridge_damping_scale": ("-", "factor on every bridge mode's damping ratio"),
    "primary_damping_scale": ("-", "factor on the primary suspension dampers (cx, cy, cz)"),
    "secondary_damping_scale": ("-", "factor on the secondary suspension dampers (lateral, vertical)"),
    "yaw_damper_scale": ("-", "factor on the yaw dampers"),
    "car_mass_scale": ("-", "factor on the car-body mass and inertias (passenger load)"),
}
