"""The wheel-rail contact of a user's case: the contact model ("knife-edge", the paper's and the default, or
"profile") and, for the profile model, the wheel and rail profiles (package data or files) and where the
wheelset and the rails sit (`vbi_jax.contact.WheelsetTrackGeometry`).

A vehicle file's `[contact]` table holds them beside the numbers of `vbi_jax.contact.ContactParameters`
(`read_vehicle_file` splits the two; the keys are `VEHICLE_CONTACT_KEYS`, listed in docs/configuration.md).
Everything is checked when the file is read, before any compute: unknown keys with the nearest known one,
unknown models, missing or unreadable profile files (naming the file), inclinations and distances out of
range. The profile model's tables are built later, once per case and process (`ContactCase.vehicle`, some
15 s for S1002 on 60E1), and travel inside the vehicle's `ContactParameters.profile` (a pickled campaign
set-up carries them to the workers).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path

import jax
import numpy as np

from .._errors import VbiInputError, read_toml
from ..contact import (
    Profile,
    WheelsetTrackGeometry,
    read_profile_file,
    read_simpack_profile,
    rail_60e1,
    s1002_wheel,
)
from ..vehicle import VehicleParameters, with_profile_contact
from ._schema import (
    CONTACT_MODEL_NAMES,
    CONTACT_PARAMETER_NAMES,
    SLOPE_KIND,
    VEHICLE_CONTACT_KEYS,
    _nearest,
    check_value,
)

#: the profiles shipped as package data, by name (lower case)
PACKAGE_WHEELS = {"s1002": ("S1002", s1002_wheel)}
PACKAGE_RAILS = {"60e1": ("60E1", rail_60e1), "uic60": ("60E1", rail_60e1)}
#: the extension of a SIMPACK profile file of each kind (other files are read as two columns)
SIMPACK_SUFFIXES = {"wheel": ".prw", "rail": ".prr"}
#: the profile vehicles built in this process (`ContactCase.vehicle`), by their inputs' digest; a few cases
#: at most (each some 1 MB of tables)
_BUILT: dict[str, VehicleParameters] = {}
_MAX_BUILT = 8

_RATIO = re.compile(r"^\s*1\s*:\s*([0-9]+(?:\.[0-9]*)?)\s*$")


def _sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def rail_inclination_slope(value, *, source: str | None, field: str) -> float:
    """A rail inclination as a slope.

    Arguments:
        value: a slope in [0, 0.1] (0.025) or the text "1:n" (n >= 10: "1:40", "1:20").
        source, field: the file and the key the error names.

    Returns:
        The slope (1:40 is 0.025). Raises `VbiInputError` for anything else (a number above 0.1 such as 40 is
        taken for the n of 1:n and refused with that hint)."""
    if isinstance(value, str):
        m = _RATIO.match(value)
        if m is None or float(m.group(1)) < 10.0:
            raise VbiInputError(
                f'expected a slope in [0, 0.1] or "1:n" with n >= 10 ("1:40", "1:20"), got {value!r}',
                source=source,
                field=field,
            )
        return 1.0 / float(m.group(1))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise VbiInputError(f'expected a {SLOPE_KIND} (0.025 or "1:40"), got {value!r}', source=source, field=field)
    if not 0.0 <= value <= 0.1:
        hint = f'; for 1:{value:g} write "1:{value:g}" or {1.0 / value:g}' if value >= 10 else ""
        raise VbiInputError(
            f"expected an inclination slope in [0, 0.1] (1:40 = 0.025, 1:20 = 0.05, upright 0), got {value!r}{hint}",
            source=source,
            field=field,
        )
    return float(value)


def inclination_text(slope: float) -> str:
    """A slope as "1:n" (n to 4 significant digits; "upright" for 0)."""
    return "upright" if slope == 0.0 else f"1:{1.0 / slope:.4g}"


@dataclasses.dataclass(frozen=True)
class ContactCase:
    """The wheel-rail contact model of a case and the profile model's inputs (SI units).

    - `model`: "knife-edge" (the paper's; the vehicle's `ContactParameters` as they are) or "profile".
    - `wheel_profile`, `rail_profile`: a package profile's name ("S1002"; "60E1") or a file's absolute path
      (SIMPACK .prw / .prr, else two columns: `vbi_jax.contact.read_profile_file`).
    - `profile_units`: "mm" or "m" for two-column files that do not say (None: the file must say).
    - `rail_inclination`: the rails' inclination as a slope (0.025 is 1:40).
    - `track_gauge`, `gauge_measuring_depth`, `back_to_back`, `flange_back_offset`: m, as
      `vbi_jax.contact.WheelsetTrackGeometry`'s fields (the standard gauge track's by default).
    - `source`: the file it was read from (None: given in Python or by a verb's --contact).

    The profiles and the geometry are the profile model's only: the knife-edge model does not read them.
    """

    model: str = "knife-edge"
    wheel_profile: str = "S1002"
    rail_profile: str = "60E1"
    profile_units: str | None = None
    rail_inclination: float = 0.025
    track_gauge: float = 1.435
    gauge_measuring_depth: float = 0.014
    back_to_back: float = 1.360
    flange_back_offset: float = 0.070
    source: str | None = None

    @classmethod
    def from_table(cls, table: dict, *, source: str, base_dir) -> "ContactCase":
        """The contact of a vehicle file's `[contact]` keys (`VEHICLE_CONTACT_KEYS` only).

        Arguments:
            table: {key: value} as the TOML gives them.
            source: the vehicle file, for errors.
            base_dir: the folder profile files are relative to (the vehicle file's).

        Returns:
            The checked `ContactCase` (`checked`); errors name `source` and `contact.<key>`."""
        kw = {}
        for k, v in table.items():
            field = f"contact.{k}"
            if k == "rail_inclination":
                kw[k] = rail_inclination_slope(v, source=source, field=field)
                continue
            check_value(VEHICLE_CONTACT_KEYS[k], v, source=source, field=field)
            if k in ("wheel_profile", "rail_profile"):
                kw[k] = _profile_path(v, k, source=source, base_dir=base_dir)
            else:
                kw[k] = float(v) if VEHICLE_CONTACT_KEYS[k].kind == "float" else v
        return cls(**kw, source=source).checked()

    def with_model(self, model: str | None, *, source: str | None = None, field: str = "contact") -> "ContactCase":
        """The contact with another model.

        Arguments:
            model: "knife-edge" or "profile" (None: this one's).
            source, field: what the error names (a configuration's `model.contact`, a verb's `--contact`).

        Returns:
            The `ContactCase`; an unknown model raises `VbiInputError` with the nearest known one."""
        if model is None:
            return self
        if model not in CONTACT_MODEL_NAMES:
            raise VbiInputError(
                f"unknown contact model {model!r}; expected one of {list(CONTACT_MODEL_NAMES)}"
                + _nearest(model, CONTACT_MODEL_NAMES),
                source=source,
                field=field,
            )
        return dataclasses.replace(self, model=model)

    def checked(self) -> "ContactCase":
        """`self`, checked: the model known, the profiles readable as their kind, the geometry in range.

        Returns:
            `self`; raises `VbiInputError` naming the source and `contact.<key>`."""
        src = self.source or "contact"
        self.with_model(self.model, source=src, field="contact.model")
        rail_inclination_slope(self.rail_inclination, source=src, field="contact.rail_inclination")
        for k in ("track_gauge", "gauge_measuring_depth", "back_to_back", "flange_back_offset"):
            check_value(VEHICLE_CONTACT_KEYS[k], getattr(self, k), source=src, field=f"contact.{k}")
        if not self.back_to_back < self.track_gauge:
            raise VbiInputError(
                f"expected a back-to-back distance below the track gauge {self.track_gauge!r} m (1.360 on 1.435), "
                f"got {self.back_to_back!r}",
                source=src,
                field="contact.back_to_back",
            )
        self.geometry()
        self.wheel()
        self.rail()
        return self

    def geometry(self) -> WheelsetTrackGeometry:
        """The `vbi_jax.contact.WheelsetTrackGeometry` (validated)."""
        return WheelsetTrackGeometry(
            track_gauge=self.track_gauge,
            gauge_measuring_depth=self.gauge_measuring_depth,
            back_to_back=self.back_to_back,
            flange_back_offset=self.flange_back_offset,
            rail_inclination=self.rail_inclination,
        ).validate(self.source or "contact")

    def wheel(self) -> Profile:
        """The wheel `vbi_jax.contact.Profile` (package data or the file read)."""
        return _read_profile(self.wheel_profile, "wheel", self.profile_units, self.source)

    def rail(self) -> Profile:
        """The upright rail `vbi_jax.contact.Profile` (package data or the file read)."""
        return _read_profile(self.rail_profile, "rail", self.profile_units, self.source)

    def vehicle(self, params: VehicleParameters) -> VehicleParameters:
        """The vehicle with this contact model.

        Arguments:
            params: the `VehicleParameters` (its contact numbers; a profile model's tables in it are replaced).

        Returns:
            knife-edge: `params` with the knife-edge model (as given when it has it); profile: `params` with
            the contact tables of these profiles and geometry (`vbi_jax.vehicle.with_profile_contact`, some
            15 s), built once per process for the same inputs."""
        if self.model == "knife-edge":
            if params.contact.model == "knife-edge":
                return params
            contact = dataclasses.replace(params.contact, model="knife-edge", profile=None)
            return dataclasses.replace(params, contact=contact)
        key = json.dumps([self.description(), _leaves_digest(params)], sort_keys=True)
        built = _BUILT.get(key)
        if built is None:
            built = with_profile_contact(params, self.wheel(), self.rail(), self.geometry())
            if len(_BUILT) >= _MAX_BUILT:
                _BUILT.pop(next(iter(_BUILT)))
            _BUILT[key] = built
        return built

    def description(self) -> dict:
        """What the contact is, for the record (`model.json`).

        Returns:
            {"model": "knife-edge"}, or for the profile model {"model": "profile", "wheel_profile",
            "rail_profile": {name (a package profile's), file (None: package data), sha256 (the file's),
            points_sha256 (the profile's points as read)}, "profile_units", "rail_inclination" (slope),
            "rail_inclination_ratio" ("1:40"), "track_gauge_m", "gauge_measuring_depth_m", "back_to_back_m",
            "flange_back_offset_m"}."""
        if self.model == "knife-edge":
            return {"model": self.model}
        return {
            "model": self.model,
            "wheel_profile": _profile_description(self.wheel_profile, self.wheel()),
            "rail_profile": _profile_description(self.rail_profile, self.rail()),
            "profile_units": self.profile_units,
            "rail_inclination": self.rail_inclination,
            "rail_inclination_ratio": inclination_text(self.rail_inclination),
            "track_gauge_m": self.track_gauge,
            "gauge_measuring_depth_m": self.gauge_measuring_depth,
            "back_to_back_m": self.back_to_back,
            "flange_back_offset_m": self.flange_back_offset,
        }

    def label(self) -> str:
        """A short description: "knife-edge contact", or e.g. "profile contact (S1002 on 60E1 at 1:40)"."""
        if self.model == "knife-edge":
            return "knife-edge contact"
        wheel, rail = (Path(p).name for p in (self.wheel_profile, self.rail_profile))
        return f"profile contact ({wheel} on {rail} at {inclination_text(self.rail_inclination)})"


def _leaves_digest(params) -> str:
    """A digest of a pytree's array leaves and structure (what makes two vehicles the same)."""
    leaves, tree = jax.tree_util.tree_flatten(params)
    h = hashlib.sha256(str(tree).encode())
    for leaf in leaves:
        h.update(np.ascontiguousarray(np.asarray(leaf, dtype=float)).tobytes())
    return h.hexdigest()


def _profile_path(value: str, key: str, *, source: str, base_dir) -> str:
    """A profile key's value: a package profile's name as it is, else the file's absolute path (relative to
    `base_dir`), which must exist."""
    kind = key.split("_")[0]
    package = PACKAGE_WHEELS if kind == "wheel" else PACKAGE_RAILS
    if value.lower() in package:
        return package[value.lower()][0]
    p = Path(value)
    p = p if p.is_absolute() else Path(base_dir).resolve() / p
    if not p.is_file():
        names = sorted({name for name, _ in package.values()})
        raise VbiInputError(
            f"{kind} profile file not found: {p} (expected a file, relative to the vehicle file's folder, or "
            f"the package's {' or '.join(names)})",
            source=source,
            field=f"contact.{key}",
        )
    return str(p)


def _read_profile(name: str, kind: str, units: str | None, source: str | None) -> Profile:
    """The `Profile` of a package name or a file; a file that cannot be read as a `kind` profile raises
    `VbiInputError` naming `source`, the key and the file's own error (its line)."""
    package = PACKAGE_WHEELS if kind == "wheel" else PACKAGE_RAILS
    if name.lower() in package:
        return package[name.lower()][1]()
    field = f"contact.{kind}_profile"
    try:
        if Path(name).suffix.lower() in SIMPACK_SUFFIXES.values():
            profile = read_simpack_profile(name)
        else:
            profile = read_profile_file(name, kind, units=units)
    except VbiInputError as exc:
        raise VbiInputError(f"cannot read the {kind} profile: {exc}", source=source, field=field) from None
    if profile.kind != kind:
        raise VbiInputError(
            f"{name} is a {profile.kind} profile, expected a {kind} profile", source=source, field=field
        )
    return profile


def _profile_description(name: str, profile: Profile) -> dict:
    """{name (a package profile's; None for a file), file (None: package data), sha256 (the file's),
    points_sha256 (the points, m)}: a file's path is not part of the case (`_without_paths`), its content is."""
    is_file = Path(name).is_absolute()
    points = np.ascontiguousarray(np.column_stack([profile.lateral, profile.vertical]), dtype=float)
    return {
        "name": None if is_file else name,
        "file": name if is_file else None,
        "sha256": _sha256_bytes(Path(name).read_bytes()) if is_file else None,
        "points_sha256": _sha256_bytes(points.tobytes()),
    }


def split_contact_table(table, *, source: str, base_dir) -> tuple[dict, ContactCase]:
    """A vehicle file's `[contact]` table split into the numbers of `ContactParameters` and the contact model's
    keys.

    Arguments:
        table: the table as the TOML gives it.
        source: the vehicle file (or its set), for errors.
        base_dir: the folder profile files are relative to.

    Returns:
        ({number key: value}, the checked `ContactCase`). An unknown key raises `VbiInputError` with the
        nearest known one (`contact.<key>`)."""
    if not isinstance(table, dict):
        raise VbiInputError(f"expected a table [contact], got {table!r}", source=source, field="contact")
    known = CONTACT_PARAMETER_NAMES + tuple(VEHICLE_CONTACT_KEYS)
    numbers, case_keys = {}, {}
    for k, v in table.items():
        if k in CONTACT_PARAMETER_NAMES:
            numbers[k] = v
        elif k in VEHICLE_CONTACT_KEYS:
            case_keys[k] = v
        else:
            raise VbiInputError(
                f"unknown key {k!r} in [contact]; expected one of {sorted(known)}{_nearest(k, known)}",
                source=source,
                field=f"contact.{k}",
            )
    return numbers, ContactCase.from_table(case_keys, source=source, base_dir=base_dir)


def read_vehicle_file(path) -> tuple[VehicleParameters, ContactCase]:
    """Read a vehicle file: `VehicleParameters` fields at top level or in one `[<set name>]` table (absent
    fields at the CRH380A-type defaults), with an optional `[contact]` table (`split_contact_table`).

    Arguments:
        path: the TOML file; profile files in it are relative to its folder.

    Returns:
        (the checked `VehicleParameters` with the knife-edge model's contact numbers, the file's checked
        `ContactCase`), nothing built: errors name the file and the field."""
    p = Path(path)
    src = str(p)
    data = read_toml(p, "vehicle")
    sets = {k: v for k, v in data.items() if isinstance(v, dict) and k != "contact"}
    name = "custom"
    if sets:
        if len(sets) != 1:
            raise VbiInputError(f"several sets {sorted(sets)}; expected one", source=src, field="set_name")
        name = next(iter(sets))
        if "contact" in data:
            raise VbiInputError(
                f"a [contact] table beside the set [{name}] is not the set's; write it as [{name}.contact]",
                source=src,
                field="contact",
            )
        data, src = sets[name], f"{src} [{name}]"
    data = dict(data)
    numbers, contact = split_contact_table(data.pop("contact", {}), source=src, base_dir=p.resolve().parent)
    if numbers:
        data["contact"] = numbers
    return VehicleParameters.from_dict(data, source=src, name=name), dataclasses.replace(contact, source=str(p))
