"""Scalar model inputs to differentiate with respect to: names, units, how each is set on a `CoupledSystem`."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable

import equinox as eqx
import jax.numpy as jnp

from .._errors import VbiInputError
from ..scenario import SENSITIVITY_PARAMETERS


@dataclass(frozen=True)
class Parameter:
    """A differentiable scalar input. `set(system, reference, value)` returns `system` with the input at
    `value`; scale factors multiply the `reference` system's values (so the derivative with respect to a
    scale at 1 is the response to a relative change). `unit` is the unit of `value`."""

    name: str
    unit: str
    doc: str
    set: Callable


def _speed(system, reference, v):
    return eqx.tree_at(lambda s: s.train.speed, system, jnp.asarray(v, dtype=float) / 3.6)


def _zeta(system, reference, z):
    return eqx.tree_at(lambda s: s.modal.zeta, system, jnp.zeros_like(reference.modal.zeta) + z)


def _zeta_scale(system, reference, f):
    return eqx.tree_at(lambda s: s.modal.zeta, system, reference.modal.zeta * f)


def _vehicle_scale(*fields):
    def set_(system, reference, f):
        ref = reference.train.vehicle
        return eqx.tree_at(
            lambda s: tuple(getattr(s.train.vehicle, k) for k in fields),
            system,
            tuple(getattr(ref, k) * f for k in fields),
        )

    return set_


#: the setters of the named parameters (`vbi_jax.scenario.SENSITIVITY_PARAMETERS`: their units and meanings)
_SETTERS: dict[str, Callable] = {
    "speed_kmh": _speed,
    "bridge_damping_ratio": _zeta,
    "bridge_damping_scale": _zeta_scale,
    "primary_damping_scale": _vehicle_scale("primary_damping"),
    "secondary_damping_scale": _vehicle_scale("secondary_damping"),
    "yaw_damper_scale": _vehicle_scale("yaw_damper_damping"),
    "car_mass_scale": _vehicle_scale("car_mass", "car_inertia"),
}

#: the named parameters (any other scalar leaf is reachable by its path, see `parameter`)
PARAMETERS: dict[str, Parameter] = {
    name: Parameter(name, unit, doc, _SETTERS[name]) for name, (unit, doc) in SENSITIVITY_PARAMETERS.items()
}

_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*(\[\d+\])?$")


def _path_parameter(path: str) -> Parameter:
    """A scalar leaf of the system pytree by attribute path, e.g. `train.vehicle.yaw_damper_damping` or
    `train.vehicle.secondary_damping[2]`; `value` is absolute, in the leaf's SI unit."""
    m = re.match(r"^(.*?)(\[(\d+)\])?$", path)
    attrs, index = m.group(1).split("."), m.group(3)

    def get(s):
        for a in attrs:
            s = getattr(s, a)
        return s

    def set_(system, reference, v):
        leaf = get(system)
        new = jnp.asarray(v, dtype=float) if index is None else jnp.asarray(leaf).at[int(index)].set(v)
        return eqx.tree_at(get, system, new)

    return Parameter(path, "SI", f"the system leaf {path}", set_)


def parameter(name: str, system=None) -> Parameter:
    """The `Parameter` called `name`: one of `PARAMETERS`, or an attribute path into the system pytree
    (checked against `system` when given). Raises `VbiInputError` naming the parameter otherwise."""
    if name in PARAMETERS:
        return PARAMETERS[name]
    if not _PATH.match(name):
        raise VbiInputError(
            f"unknown parameter {name!r}; expected one of {sorted(PARAMETERS)} or a path into "
            "the system such as 'train.vehicle.yaw_damper_damping'",
            field="parameters",
        )
    p = _path_parameter(name)
    if system is not None:
        try:
            leaf = _leaf(system, name)
        except (AttributeError, IndexError, TypeError) as exc:
            raise VbiInputError(
                f"parameter path {name!r} does not name a leaf of the system: {exc}", field="parameters"
            ) from None
        if "[" not in name and leaf.ndim != 0:
            raise VbiInputError(
                f"parameter path {name!r} names an array of shape {leaf.shape}; index it, e.g. {name}[0]",
                field="parameters",
            )
    return p


def _leaf(system, path):
    m = re.match(r"^(.*?)(\[(\d+)\])?$", path)
    s = system
    for a in m.group(1).split("."):
        s = getattr(s, a)
    s = jnp.asarray(s)
    return s if m.group(3) is None else s[int(m.group(3))]


def parameter_value(name: str, system) -> float:
    """The value of parameter `name` in `system` (scale factors: 1)."""
    if name == "speed_kmh":
        return float(system.train.speed) * 3.6
    if name == "bridge_damping_ratio":
        z = jnp.asarray(system.modal.zeta)
        if float(jnp.max(z) - jnp.min(z)) > 1e-12:
            raise VbiInputError(
                "the bridge modes have different damping ratios (Rayleigh damping): give "
                "bridge_damping_ratio a value, or use bridge_damping_scale",
                field="parameters",
            )
        return float(z[0])
    if name in PARAMETERS:
        return 1.0
    return float(_leaf(system, name))


def apply_parameters(system, names, values, reference=None):
    """`system` with the parameters `names` set to `values` (a 1-D array, traced or not); scale factors
    multiply `reference`'s values (default `system` itself)."""
    reference = system if reference is None else reference
    for i, nm in enumerate(names):
        system = parameter(nm).set(system, reference, values[i])
    return system
