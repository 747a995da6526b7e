"""verify stage: the verification suite of `reference/verification.md` as a product feature.

Each case builds its structure with the public API (`vbi_jax.bridge` for the beam, `vbi_jax.integrate`'s
`StructuralTerm` and `GeneralizedAlpha` for the time integration), computes a quantity with a known answer
and compares it with an independent reference within a stated tolerance. `run_verification()` runs them
all (`vbi-jax verify` on the command line); `register_case(name, fn)` adds more (the hook for the coupled
train-bridge solver's checks). SI units: m, kg, s, N, Pa.

The same building blocks check a user's own structure, e.g. a 30 m span under a moving force and a
sprung mass:

```python
import numpy as np
from vbi_jax.bridge import assemble_bridge, modal_reduction
from vbi_jax.verify import (beam_spec, select_modes, moving_force_response, sprung_mass_response,
                            fryba_daf, check)

spec = beam_spec(30.0, youngs_modulus=34.5e9, inertia=3.0, mass_per_length=20e3)   # or any BridgeSpec
model = assemble_bridge(spec)
modal = select_modes(modal_reduction(model, model.n_dofs), "vertical", 10)
c_cr = float(modal.omega[0]) * 30.0 / np.pi                      # alpha = speed / c_cr
r = moving_force_response(modal, 1e5, 0.3 * c_cr, n_steps=2048)  # 100 kN at alpha = 0.3
daf = float(r.peak_midspan) / (1e5 * 30.0**3 / (48 * 34.5e9 * 3.0))
print(check("my span, alpha=0.3", daf, fryba_daf(0.3), 0.01))
s = sprung_mass_response(modal, 5750.0, 1.595e6, 0.0, 27.8, n_steps=2000)
print(float(s.peak_midspan), float(s.peak_acceleration))
```
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._moving import (
    SPRUNG_MASS_CASE_GRAVITY,
    MovingForceResponse,
    SprungMassResponse,
    moving_force_batch,
    moving_force_response,
    sprung_mass_response,
    stack_modal,
)
from ._registry import CaseResult, check, register_case, registered_cases, run_case, run_verification, unregister_case
from ._cases import (
    BIGGS,
    FRYBA_TABLE,
    VEHICLE,
    beam_spec,
    biggs_modal,
    critical_speed,
    fryba_daf,
    fryba_midspan,
    frequency_cases,
    fryba_series_case,
    integrator_case,
    large_radius_case,
    mode_convergence_case,
    moving_force_case,
    select_modes,
    sprung_mass_case,
    time_step_convergence_case,
)

__all__ = [
    "BIGGS",
    "FRYBA_TABLE",
    "SPRUNG_MASS_CASE_GRAVITY",
    "VEHICLE",
    "CaseResult",
    "MovingForceResponse",
    "SprungMassResponse",
    "beam_spec",
    "biggs_modal",
    "check",
    "critical_speed",
    "frequency_cases",
    "fryba_daf",
    "fryba_midspan",
    "fryba_series_case",
    "integrator_case",
    "large_radius_case",
    "mode_convergence_case",
    "moving_force_batch",
    "moving_force_case",
    "moving_force_response",
    "register_case",
    "registered_cases",
    "run_case",
    "run_verification",
    "select_modes",
    "sprung_mass_case",
    "sprung_mass_response",
    "stack_modal",
    "time_step_convergence_case",
    "unregister_case",
]

# the coupled train-bridge solver's cases (registered at import)
from ._coupled_cases import coupled_paths_case, coupled_static_case, slow_crossing, static_fe_deflection

__all__ += ["coupled_paths_case", "coupled_static_case", "slow_crossing", "static_fe_deflection"]

# the vehicle's wheel-rail kinematics and gravitational terms (registered at import)
from ._vehicle_cases import (  # noqa: E402
    car_sway_hand,
    creepage_deck_slope_case,
    creepage_inclined_rail_case,
    creepage_translating_rail_case,
    curving_moment_balance,
    gravity_car_sway_case,
    gravity_load_transfer_case,
)

__all__ += [
    "car_sway_hand",
    "creepage_deck_slope_case",
    "creepage_inclined_rail_case",
    "creepage_translating_rail_case",
    "curving_moment_balance",
    "gravity_car_sway_case",
    "gravity_load_transfer_case",
]

# the coupled solver against dynamic references: Fryba's series, a planar vehicle-bridge model (registered at import)
from ._coupled_dynamic import coupled_dynamic_runs, coupled_fryba_case, coupled_vehicle_mass_case  # noqa: E402,F401
