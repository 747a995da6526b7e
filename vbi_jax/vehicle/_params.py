"""Vehicle parameter sets (38-DOF car body + 2 bogies + 4 wheelsets) and their TOML files."""

from __future__ import annotations

import difflib
import tomllib
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import VbiInputError, check_positive
from .._constants import GRAVITY
from ..contact import ContactParameters


# (field, kind): kind "s" scalar, "v3" 3-vector; every field of VehicleParameters except `name`
_FIELDS: tuple[tuple[str, str], ...] = (
    ("car_mass", "s"),
    ("car_inertia", "v3"),
    ("bogie_mass", "s"),
    ("bogie_inertia", "v3"),
    ("wheelset_mass", "s"),
    ("wheelset_inertia", "v3"),
    ("primary_stiffness", "v3"),
    ("primary_damping", "v3"),
    ("secondary_stiffness", "v3"),
    ("secondary_damping", "v3"),
    ("yaw_damper_damping", "s"),
    ("yaw_damper_half_span", "s"),
    ("half_bogie_spacing", "s"),
    ("half_wheelbase", "s"),
    ("primary_half_span", "s"),
    ("secondary_half_span", "s"),
    ("wheel_radius", "s"),
    ("primary_height", "s"),
    ("bogie_height", "s"),
    ("secondary_bottom_height", "s"),
    ("secondary_top_height", "s"),
    ("car_height", "s"),
    ("vehicle_length", "s"),
    ("traction_frequency", "s"),
    ("traction_damping_ratio", "s"),
)
_SET_NAMES = ("crh380a", "manchester", "pioneer")


def _nearest(word: str, options) -> str:
    """ "; did you mean 'x'?" for the option nearest `word` (difflib), "" when none is near."""
    near = difflib.get_close_matches(str(word), sorted(options), n=1, cutoff=0.6)
    return f"; did you mean {near[0]!r}?" if near else ""


def _arr(x):
    return jnp.asarray(x, dtype=jnp.float64)


class VehicleParameters(eqx.Module):
    """Parameters of one 38-DOF vehicle (paper Section 2.2, Figure 4). SI units throughout.

    Every value is an array leaf (so parameters can be sampled and vmapped); `name` is static. Primary
    values are **per axle box** (8 per vehicle), secondary values **per bogie side** (4 per vehicle). Vectors
    are (x longitudinal, y lateral, z vertical). Defaults: the CRH380A-type set of
    `reference/vehicle.md` (transcribed in public vehicle-dynamics code, unconfirmed against a paper).

    **Masses and inertias**

    - `car_mass` kg [43 862.5]; `car_inertia` (Ixx roll, Iyy pitch, Izz yaw) kg m^2 [1.094e5, 1.654e6, 1.561e6].
    - `bogie_mass` kg [2 400]; `bogie_inertia` kg m^2 [1 944, 1 314, 2 400].
    - `wheelset_mass` kg [1 850]; `wheelset_inertia` kg m^2 [967, 123, 967] (Iyy the spin axis).

    **Suspension** (linear springs and viscous dampers between the real attachment points)

    - `primary_stiffness` (kx, ky, kz) N/m per axle box [14.68e6, 6.47e6, 1.176e6].
    - `primary_damping` (cx, cy, cz) N s/m per axle box [0, 0, 13e3] (cz: linear part of a bilinear damper).
    - `secondary_stiffness` N/m per bogie side [0.16e6, 0.16e6, 0.19e6] (air springs).
    - `secondary_damping` N s/m per bogie side [0, 58.8e3, 40e3] (linear parts).
    - `yaw_damper_damping` N s/m, one longitudinal damper per bogie side between bogie and car body
      [250e3: chosen here, a typical linear-range value of high-speed yaw dampers; not in the source set].
    - `yaw_damper_half_span` m, lateral half distance of the yaw dampers [1.35, chosen].

    **Geometry**

    - `half_bogie_spacing` m [8.75]; `half_wheelbase` m [1.25]; `vehicle_length` m [25.0].
    - `primary_half_span` m [1.0]; `secondary_half_span` m [1.23].
    - Heights above the rail head, m (reference/vehicle.md, "Heights above the rail head"):
      `wheel_radius` (= wheelset centre) [0.43], `primary_height` (bogie end of the primary springs) [0.52],
      `bogie_height` (bogie centre of mass) [0.60], `secondary_bottom_height` [0.89],
      `secondary_top_height` [1.16], `car_height` (car-body centre of mass) [1.70].

    **Speed holding** (not in the paper's text, needed by its constant-speed assumption): the wheelsets
    roll freely (pitch = s / r_w), so nothing holds the vehicle's longitudinal rigid mode and curving
    resistance would slow it down. A soft spring-damper between the car body and its nominal moving position
    stands in for the traction control: `traction_frequency` Hz [0.05] and `traction_damping_ratio` [1.0] of
    the whole vehicle mass on it. Far below every other frequency of the model.

    **Wheel-rail contact**: `contact`, a `vbi_jax.contact.ContactParameters` (friction, steel, rail crown,
    conicity 0.05, flange clearance and stiffness); its `wheel_radius` is set to the vehicle's by the
    constructors `from_dict` / `from_toml` / `vehicle_parameters` (a TOML set may hold a `contact` table).
    """

    car_mass: Float[Array, ""] = eqx.field(converter=_arr, default=43862.5)
    car_inertia: Float[Array, "3"] = eqx.field(converter=_arr, default=(1.094e5, 1.654e6, 1.561e6))
    bogie_mass: Float[Array, ""] = eqx.field(converter=_arr, default=2400.0)
    bogie_inertia: Float[Array, "3"] = eqx.field(converter=_arr, default=(1944.0, 1314.0, 2400.0))
    wheelset_mass: Float[Array, ""] = eqx.field(converter=_arr, default=1850.0)
    wheelset_inertia: Float[Array, "3"] = eqx.field(converter=_arr, default=(967.0, 123.0, 967.0))
    primary_stiffness: Float[Array, "3"] = eqx.field(converter=_arr, default=(14.68e6, 6.47e6, 1.176e6))
    primary_damping: Float[Array, "3"] = eqx.field(converter=_arr, default=(0.0, 0.0, 13e3))
    secondary_stiffness: Float[Array, "3"] = eqx.field(converter=_arr, default=(0.16e6, 0.16e6, 0.19e6))
    secondary_damping: Float[Array, "3"] = eqx.field(converter=_arr, default=(0.0, 58.8e3, 40e3))
    yaw_damper_damping: Float[Array, ""] = eqx.field(converter=_arr, default=250e3)
    yaw_damper_half_span: Float[Array, ""] = eqx.field(converter=_arr, default=1.35)
    half_bogie_spacing: Float[Array, ""] = eqx.field(converter=_arr, default=8.75)
    half_wheelbase: Float[Array, ""] = eqx.field(converter=_arr, default=1.25)
    primary_half_span: Float[Array, ""] = eqx.field(converter=_arr, default=1.0)
    secondary_half_span: Float[Array, ""] = eqx.field(converter=_arr, default=1.23)
    wheel_radius: Float[Array, ""] = eqx.field(converter=_arr, default=0.43)
    primary_height: Float[Array, ""] = eqx.field(converter=_arr, default=0.52)
    bogie_height: Float[Array, ""] = eqx.field(converter=_arr, default=0.60)
    secondary_bottom_height: Float[Array, ""] = eqx.field(converter=_arr, default=0.89)
    secondary_top_height: Float[Array, ""] = eqx.field(converter=_arr, default=1.16)
    car_height: Float[Array, ""] = eqx.field(converter=_arr, default=1.70)
    vehicle_length: Float[Array, ""] = eqx.field(converter=_arr, default=25.0)
    traction_frequency: Float[Array, ""] = eqx.field(converter=_arr, default=0.05)
    traction_damping_ratio: Float[Array, ""] = eqx.field(converter=_arr, default=1.0)
    contact: ContactParameters = eqx.field(default_factory=ContactParameters)
    name: str = eqx.field(static=True, default="crh380a")

    # ------------------------------------------------------------------ derived (pure jnp)

    @property
    def total_mass(self) -> Float[Array, ""]:
        """Vehicle mass, kg: car body + 2 bogies + 4 wheelsets."""
        return self.car_mass + 2.0 * self.bogie_mass + 4.0 * self.wheelset_mass

    @property
    def nominal_wheel_load(self) -> Float[Array, ""]:
        """P0 = vehicle weight / 8, N (g = `vbi_jax.GRAVITY`, 9.80665 m/s^2)."""
        return self.total_mass * GRAVITY / 8.0

    # ------------------------------------------------------------------ set-up (Python, validating)

    def validate(self, source: str = "VehicleParameters") -> "VehicleParameters":
        """Raise `VbiInputError` for non-physical values; return `self`. Call before any compute."""
        for f, kind in _FIELDS:
            vals = [getattr(self, f)] if kind == "s" else list(getattr(self, f))
            nonneg = "damping" in f or f in ("traction_frequency", "traction_damping_ratio")
            for i, v in enumerate(vals):
                fname = f if kind == "s" else f"{f}[{i}]"
                check_positive(v, fname, source=source, allow_zero=nonneg)
        hs, hw = float(self.half_bogie_spacing), float(self.half_wheelbase)
        if hw >= hs:
            raise VbiInputError(
                f"half_wheelbase = {hw} m must be shorter than half_bogie_spacing = {hs} m (the wheelsets of a "
                "bogie would overlap the other bogie)",
                source=source,
                field="half_wheelbase",
            )
        if 2.0 * (hs + hw) > float(self.vehicle_length):
            raise VbiInputError(
                f"first-to-last axle distance 2 (half_bogie_spacing + half_wheelbase) = {2 * (hs + hw)} m exceeds "
                f"vehicle_length = {float(self.vehicle_length)} m",
                source=source,
                field="vehicle_length",
            )
        heights = [
            ("wheel_radius", self.wheel_radius),
            ("primary_height", self.primary_height),
            ("bogie_height", self.bogie_height),
            ("secondary_bottom_height", self.secondary_bottom_height),
            ("secondary_top_height", self.secondary_top_height),
            ("car_height", self.car_height),
        ]
        for (n0, h0), (n1, h1) in zip(heights[:-1], heights[1:]):
            if float(h1) < float(h0) and not (n0 == "primary_height" and n1 == "bogie_height"):
                raise VbiInputError(
                    f"{n1} = {float(h1)} m is below {n0} = {float(h0)} m; expected heights increasing from the "
                    "wheelset centre to the car body",
                    source=source,
                    field=n1,
                )
        return self

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "VehicleParameters", name: str = "custom") -> "VehicleParameters":
        """Build from a mapping of field names (see the class docstring) to numbers or 3-lists; missing fields
        take the CRH380A-type defaults. Unknown keys and wrong shapes raise `VbiInputError`."""
        known = {f: k for f, k in _FIELDS}
        kw = {}
        contact_kw = {}
        for key, val in d.items():
            if key in ("name", "source", "notes", "description"):
                continue
            if key == "contact":
                if not isinstance(val, dict):
                    raise VbiInputError(
                        f"expected a table of contact parameters, got {val!r}", source=source, field=key
                    )
                cfields = set(ContactParameters.__dataclass_fields__)
                for ck, cv in val.items():
                    if ck not in cfields:
                        raise VbiInputError(
                            f"unknown contact parameter {ck!r}; expected one of {sorted(cfields)}"
                            + _nearest(ck, cfields),
                            source=source,
                            field=f"contact.{ck}",
                        )
                    contact_kw[ck] = check_positive(cv, f"contact.{ck}", source=source, allow_zero=True)
                continue
            if key not in known:
                raise VbiInputError(
                    f"unknown vehicle parameter {key!r}; expected one of {sorted(known)}{_nearest(key, known)}",
                    source=source,
                    field=key,
                )
            if known[key] == "v3":
                if not isinstance(val, (list, tuple)) or len(val) != 3:
                    raise VbiInputError(
                        f"expected a list of 3 numbers (x, y, z), got {val!r}", source=source, field=key
                    )
                if any(isinstance(v, bool) for v in val):
                    raise VbiInputError(
                        f"expected a list of 3 numbers (x, y, z), got {val!r}", source=source, field=key
                    )
                kw[key] = tuple(
                    check_positive(v, f"{key}[{i}]", source=source, allow_zero=True) for i, v in enumerate(val)
                )
            else:
                if isinstance(val, (list, tuple, dict)) or isinstance(val, bool):
                    raise VbiInputError(f"expected a number, got {val!r}", source=source, field=key)
                kw[key] = check_positive(val, key, source=source, allow_zero=True)
        contact_kw.setdefault("wheel_radius", kw.get("wheel_radius", 0.43))
        contact = ContactParameters(**contact_kw).validate(source)
        return cls(**kw, contact=contact, name=str(d.get("name", name))).validate(source)

    @classmethod
    def from_toml(cls, path, set_name: str | None = None) -> "VehicleParameters":
        """Read a parameter set from a TOML file. The file holds either the fields at top level or tables
        `[<set name>]`; with tables, `set_name` picks one (the only one if omitted)."""
        p = Path(path)
        try:
            data = tomllib.loads(p.read_text())
        except FileNotFoundError:
            raise VbiInputError("file not found", source=str(p)) from None
        except tomllib.TOMLDecodeError as e:
            raise VbiInputError(f"not valid TOML: {e}", source=str(p)) from None
        return cls._from_data(data, str(p), set_name)

    @classmethod
    def _from_data(cls, data: dict, src: str, set_name: str | None) -> "VehicleParameters":
        tables = {k: v for k, v in data.items() if isinstance(v, dict) and k != "contact"}
        if not tables:
            return cls.from_dict(data, source=src, name=set_name or "custom")
        if set_name is None:
            if len(tables) != 1:
                raise VbiInputError(f"several sets {sorted(tables)}; pass set_name", source=src, field="set_name")
            set_name = next(iter(tables))
        if set_name not in tables:
            raise VbiInputError(
                f"unknown set {set_name!r}; expected one of {sorted(tables)}", source=src, field="set_name"
            )
        return cls.from_dict(tables[set_name], source=f"{src} [{set_name}]", name=set_name)


def vehicle_parameters(name: str = "crh380a") -> VehicleParameters:
    """A shipped vehicle parameter set; the sets and the source of every value are in `vbi_jax/data/vehicles.toml`.

    Arguments:
        name: "crh380a" (default, 3D), "manchester" (Iwnicki 1998 benchmark vehicle 1) or "pioneer" (Antolin
            et al. 2013, 2D values; the rest filled with documented typical values); case-insensitive.

    Returns:
        The `VehicleParameters`. Raises `VbiInputError` for an unknown `name`."""
    if not isinstance(name, str) or name.lower() not in _SET_NAMES:
        raise VbiInputError(f"unknown vehicle set {name!r}; expected one of {list(_SET_NAMES)}", field="name")
    text = resources.files("vbi_jax").joinpath("data/vehicles.toml").read_text()
    return VehicleParameters._from_data(tomllib.loads(text), "vbi_jax/data/vehicles.toml", name.lower())
