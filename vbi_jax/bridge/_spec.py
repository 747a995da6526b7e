"""`BridgeSpec`: the description of a (curved) continuous railway bridge, with the reference bridge as default.

Set-up objects (frozen dataclasses, never jitted). Every default is a value of `reference/bridge.md`
(the seed paper's bridge, Zeng & Dimitrakopoulos 2016, Section 2.1, with the documented assumptions).
SI units: m, kg, s, N, Pa, rad.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
from pathlib import Path
from typing import Any

from .._errors import VbiInputError, check_positive
from ._sections import DeckSection, Material, hollow_rectangle

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


STIFFNESS_CASES = ("uncracked", "effective")


@dataclasses.dataclass(frozen=True)
class PierSpec:
    """One single-cell hollow rectangular pier, fixed at its base, monolithic with the deck at its top.

    - `height`: base to deck axis (m).
    - `tangential_top`, `tangential_base`: outer dimension along the deck tangent at the top and the base (m);
      linear taper in between.
    - `radial_top`, `radial_base`: outer dimension along the deck's radial direction (m).
    - `wall_thickness`: t (m).
    - `position`: arc length s of the pier along the deck (m); `None` puts the piers at the span joints.
    """

    height: float
    tangential_top: float = 4.0
    tangential_base: float = 4.0
    radial_top: float = 6.0
    radial_base: float = 6.0
    wall_thickness: float = 0.5
    position: float | None = None

    def __post_init__(self):
        for name in ("height", "tangential_top", "tangential_base", "radial_top", "radial_base", "wall_thickness"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        hollow_rectangle(self.tangential_top, self.radial_top, self.wall_thickness)
        hollow_rectangle(self.tangential_base, self.radial_base, self.wall_thickness)
        if self.position is not None:
            try:
                pos = float(self.position)
            except (TypeError, ValueError):
                raise VbiInputError(f"expected a number, got {self.position!r}", field="position") from None
            if not math.isfinite(pos):
                raise VbiInputError(f"expected a finite arc length, got {pos!r}", field="position")
            object.__setattr__(self, "position", pos)

    def section_at(self, z_from_base: float):
        """The hollow rectangle at height `z_from_base` (m) above the base (linear taper)."""
        f = z_from_base / self.height
        b = self.tangential_base + f * (self.tangential_top - self.tangential_base)
        d = self.radial_base + f * (self.radial_top - self.radial_base)
        return hollow_rectangle(b, d, self.wall_thickness)


@dataclasses.dataclass(frozen=True)
class AbutmentBearings:
    """Which deck DOFs the bearings at both abutments restrain, in the deck's local frame (t, n, z).

    Default (reference bridge): vertical and radial translation and torsion restrained; tangential translation
    and both bending rotations free.
    """

    tangential: bool = False
    radial: bool = True
    vertical: bool = True
    torsion: bool = True
    rotation_radial_axis: bool = False
    rotation_vertical_axis: bool = False

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if not isinstance(getattr(self, f.name), bool):
                raise VbiInputError(f"expected true or false, got {getattr(self, f.name)!r}", field=f.name)

    def restrained_local_dofs(self) -> tuple[int, ...]:
        """Local DOF indices (0..5 = t, n, z, rot_t, rot_n, rot_z) that the bearings fix."""
        flags = (
            self.tangential,
            self.radial,
            self.vertical,
            self.torsion,
            self.rotation_radial_axis,
            self.rotation_vertical_axis,
        )
        return tuple(i for i, f in enumerate(flags) if f)


@dataclasses.dataclass(frozen=True)
class TrackSpec:
    """Track 1 on the deck (the line the train runs on).

    - `outward_offset`: track centre line radially outward of the deck axis (m), default 2.5. In the deck's
      local frame (n toward the centre of curvature) the track centre is at lateral = -outward_offset.
    - `rail_height`: rail head above the deck axis (m), default 2.0.
    - `contact_distance`: 2b, distance between the two contact points (m), default 1.5.
    - `cant`: cant angle (rad, outer rail raised), default 0.105.
    """

    outward_offset: float = 2.5
    rail_height: float = 2.0
    contact_distance: float = 1.5
    cant: float = 0.105

    def __post_init__(self):
        object.__setattr__(self, "contact_distance", check_positive(self.contact_distance, "contact_distance"))
        for name in ("outward_offset", "rail_height", "cant"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise VbiInputError(f"expected a number, got {v!r}", field=name) from None
            if not math.isfinite(v):
                raise VbiInputError(f"expected a finite number, got {v!r}", field=name)
            object.__setattr__(self, name, v)
        if abs(self.cant) >= 0.5:
            raise VbiInputError(f"expected |cant| < 0.5 rad, got {self.cant!r}", field="cant")

    @property
    def lateral(self) -> float:
        """Track centre along the deck's local n axis (toward the centre of curvature), m."""
        return -self.outward_offset


_REFERENCE_PIERS = (
    PierSpec(height=19.0, tangential_base=4.38),
    PierSpec(height=39.5, tangential_base=4.79),
    PierSpec(height=37.5, tangential_base=4.75),
    PierSpec(height=13.5, tangential_base=4.27),
)


@dataclasses.dataclass(frozen=True)
class BridgeSpec:
    """A horizontally curved (or straight) continuous deck on piers, with bearings at both abutments.

    Fields (defaults: the reference bridge of `reference/bridge.md`):

    - `spans`: span lengths along the deck axis (m), default 36 + 45 + 45 + 45 + 36.
    - `radius`: horizontal radius of curvature R (m), default 750; `math.inf` for a straight deck.
    - `piers`: one `PierSpec` per interior support (at the span joints unless each gives a `position`).
    - `deck`: `DeckSection` (A, J, I vertical plane, I horizontal plane).
    - `deck_material`, `pier_material`: `Material` (E, nu, density); G = E / (2 (1 + nu)).
    - `superimposed_mass`: superimposed dead load on the deck axis (kg/m), default 12 000.
    - `superimposed_radius_of_gyration`: of that load about the deck axis (m), default 3.0.
    - `torsional_mass`: deck torsional mass moment of inertia per length (kg m^2/m); `None` computes
      density (I_vertical + I_horizontal) + superimposed_mass radius^2 = 720 378 for the reference bridge.
    - `stiffness`: "uncracked" or "effective" (pier EI about both axes times `effective_pier_flexure_factor`,
      deck GJ times `effective_deck_torsion_factor`, both 0.5). Default "effective", the case of every
      seismic analysis in the paper.
    - `damping_ratio`, `damping_modes`: Rayleigh damping, ratio 0.05 in modes (1, 2) (1-based).
    - `max_deck_element`: longest deck element (m), default 1.5; `pier_elements`: default 8.
    - `bearings`: `AbutmentBearings`; `track`: `TrackSpec`.
    """

    spans: tuple[float, ...] = (36.0, 45.0, 45.0, 45.0, 36.0)
    radius: float = 750.0
    piers: tuple[PierSpec, ...] = _REFERENCE_PIERS
    deck: DeckSection = DeckSection()
    deck_material: Material = Material()
    pier_material: Material = Material()
    superimposed_mass: float = 12000.0
    superimposed_radius_of_gyration: float = 3.0
    torsional_mass: float | None = None
    stiffness: str = "effective"
    effective_pier_flexure_factor: float = 0.5
    effective_deck_torsion_factor: float = 0.5
    damping_ratio: float = 0.05
    damping_modes: tuple[int, int] = (1, 2)
    max_deck_element: float = 1.5
    pier_elements: int = 8
    bearings: AbutmentBearings = AbutmentBearings()
    track: TrackSpec = TrackSpec()

    def __post_init__(self):
        _validate(self)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def reference(cls, **changes) -> "BridgeSpec":
        """The reference bridge (all defaults), optionally with `changes`."""
        return cls(**changes)

    def replace(self, **changes) -> "BridgeSpec":
        """A copy with `changes` (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path) -> "BridgeSpec":
        """Read a spec from a TOML file (layout of `vbi_jax/data/reference_bridge.toml`; absent keys keep
        their defaults)."""
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise VbiInputError("file not found", source=str(path)) from None
        except tomllib.TOMLDecodeError as exc:
            raise VbiInputError(f"not valid TOML ({exc})", source=str(path)) from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "<dict>") -> "BridgeSpec":
        """Build a spec from the nested dict of the TOML layout."""
        kw: dict[str, Any] = {}
        sub = {
            "deck": DeckSection,
            "deck_material": Material,
            "pier_material": Material,
            "bearings": AbutmentBearings,
            "track": TrackSpec,
        }
        names = {f.name for f in dataclasses.fields(cls)}
        for key, value in data.items():
            if key not in names:
                raise VbiInputError(
                    f"unknown key (expected one of {sorted(names)}){_nearest(key, names)}", source=source, field=key
                )
            if key in sub:
                if not isinstance(value, dict):
                    raise VbiInputError("expected a table", source=source, field=key)
                kw[key] = _build(sub[key], value, source, key)
            elif key == "piers":
                if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                    raise VbiInputError("expected an array of tables [[piers]]", source=source, field=key)
                kw[key] = tuple(_build(PierSpec, v, source, f"piers[{i}]") for i, v in enumerate(value))
            else:
                kw[key] = value
        try:
            return cls(**kw)
        except VbiInputError as exc:
            raise VbiInputError(_bare(exc), source=source, field=exc.field) from None

    def to_toml(self, path) -> None:
        """Write the spec as commented TOML that `from_toml` reads back to an equal spec."""
        Path(path).write_text(_to_toml_text(self))

    # ------------------------------------------------------------------ derived values
    @property
    def length(self) -> float:
        """Deck length along its axis (m)."""
        return float(sum(self.spans))

    @property
    def pier_positions(self) -> tuple[float, ...]:
        """Arc length of each pier (m)."""
        if all(p.position is None for p in self.piers):
            out, acc = [], 0.0
            for span in self.spans[:-1]:
                acc += span
                out.append(acc)
            return tuple(out)
        return tuple(float(p.position) for p in self.piers)

    @property
    def deck_mass_per_length(self) -> float:
        """Structure + superimposed dead load (kg/m); 46 320 for the reference bridge."""
        return self.deck_material.density * self.deck.area + self.superimposed_mass

    @property
    def deck_torsional_mass(self) -> float:
        """Deck torsional mass moment of inertia per length (kg m^2/m)."""
        if self.torsional_mass is not None:
            return float(self.torsional_mass)
        return (
            self.deck_material.density * (self.deck.inertia_vertical + self.deck.inertia_horizontal)
            + self.superimposed_mass * self.superimposed_radius_of_gyration**2
        )


def _nearest(word: str, options) -> str:
    """ "; did you mean 'x'?" for the option nearest `word` (difflib), "" when none is near."""
    near = difflib.get_close_matches(str(word), sorted(options), n=1, cutoff=0.6)
    return f"; did you mean {near[0]!r}?" if near else ""


def _bare(exc: VbiInputError) -> str:
    msg = str(exc)
    if exc.field is not None and msg.startswith(f"{exc.field}: "):
        msg = msg[len(exc.field) + 2 :]
    return msg


def _build(klass, values: dict, source: str, prefix: str):
    names = {f.name for f in dataclasses.fields(klass)}
    for key in values:
        if key not in names:
            raise VbiInputError(
                f"unknown key (expected one of {sorted(names)}){_nearest(key, names)}",
                source=source,
                field=f"{prefix}.{key}",
            )
    try:
        return klass(**values)
    except VbiInputError as exc:
        raise VbiInputError(_bare(exc), source=source, field=f"{prefix}.{exc.field}") from None
    except TypeError as exc:
        raise VbiInputError(str(exc), source=source, field=prefix) from None


def _validate(spec: BridgeSpec) -> None:
    def setf(name, value):
        object.__setattr__(spec, name, value)

    try:
        spans = tuple(spec.spans)
    except TypeError:
        raise VbiInputError(f"expected a list of span lengths, got {spec.spans!r}", field="spans") from None
    if len(spans) == 0:
        raise VbiInputError("expected at least one span", field="spans")
    setf("spans", tuple(check_positive(s, f"spans[{i}]") for i, s in enumerate(spans)))
    try:
        radius = float(spec.radius)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a number (m) or inf, got {spec.radius!r}", field="radius") from None
    if not radius > 0 or math.isnan(radius):
        raise VbiInputError(f"expected a radius > 0 (inf for a straight deck), got {radius!r}", field="radius")
    setf("radius", radius)
    length = sum(spec.spans)
    if length / radius >= math.pi:
        raise VbiInputError(f"deck of {length} m subtends more than a half circle at R = {radius} m", field="radius")

    if not isinstance(spec.piers, (tuple, list)) or not all(isinstance(p, PierSpec) for p in spec.piers):
        raise VbiInputError("expected a sequence of PierSpec", field="piers")
    setf("piers", tuple(spec.piers))
    given = [p.position is not None for p in spec.piers]
    if any(given) and not all(given):
        raise VbiInputError("give a position to every pier or to none", field="piers")
    if not any(given) and len(spec.piers) != len(spec.spans) - 1:
        raise VbiInputError(
            f"{len(spec.spans)} spans need {len(spec.spans) - 1} piers at the span joints, got "
            f"{len(spec.piers)} (or give each pier a position)",
            field="piers",
        )
    if all(given):
        prev = 0.0
        for i, p in enumerate(spec.piers):
            if not (0.0 < p.position < length):
                raise VbiInputError(
                    f"pier at s = {p.position} m is outside the deck (0, {length}) m", field=f"piers[{i}].position"
                )
            if p.position <= prev and i > 0:
                raise VbiInputError("pier positions must increase strictly", field=f"piers[{i}].position")
            prev = p.position

    for name, klass in (
        ("deck", DeckSection),
        ("deck_material", Material),
        ("pier_material", Material),
        ("bearings", AbutmentBearings),
        ("track", TrackSpec),
    ):
        if not isinstance(getattr(spec, name), klass):
            raise VbiInputError(f"expected a {klass.__name__}, got {getattr(spec, name)!r}", field=name)

    setf("superimposed_mass", check_positive(spec.superimposed_mass, "superimposed_mass", allow_zero=True))
    setf(
        "superimposed_radius_of_gyration",
        check_positive(spec.superimposed_radius_of_gyration, "superimposed_radius_of_gyration", allow_zero=True),
    )
    if spec.torsional_mass is not None:
        setf("torsional_mass", check_positive(spec.torsional_mass, "torsional_mass"))
    if spec.stiffness not in STIFFNESS_CASES:
        raise VbiInputError(f"expected one of {STIFFNESS_CASES}, got {spec.stiffness!r}", field="stiffness")
    for name in ("effective_pier_flexure_factor", "effective_deck_torsion_factor"):
        v = check_positive(getattr(spec, name), name)
        if v > 1.0:
            raise VbiInputError(f"expected a reduction factor in (0, 1], got {v!r}", field=name)
        setf(name, v)
    zeta = check_positive(spec.damping_ratio, "damping_ratio", allow_zero=True)
    if zeta >= 1.0:
        raise VbiInputError(f"expected a damping ratio < 1, got {zeta!r}", field="damping_ratio")
    setf("damping_ratio", zeta)
    try:
        modes = tuple(int(m) for m in spec.damping_modes)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected two mode numbers, got {spec.damping_modes!r}", field="damping_modes") from None
    if len(modes) != 2 or modes[0] == modes[1] or min(modes) < 1:
        raise VbiInputError(f"expected two distinct mode numbers >= 1, got {modes!r}", field="damping_modes")
    setf("damping_modes", modes)
    setf("max_deck_element", check_positive(spec.max_deck_element, "max_deck_element"))
    n = spec.pier_elements
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise VbiInputError(f"expected an integer >= 1, got {n!r}", field="pier_elements")


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    raise TypeError(v)  # pragma: no cover


_UNITS = {
    "spans": "m, along the deck axis",
    "radius": "m, horizontal radius of curvature (inf: straight)",
    "superimposed_mass": "kg/m, superimposed dead load on the deck axis",
    "superimposed_radius_of_gyration": "m, of the superimposed load about the deck axis",
    "torsional_mass": "kg m^2/m (absent: density (I_v + I_h) + sdl r^2)",
    "stiffness": '"uncracked" or "effective"',
    "effective_pier_flexure_factor": "-, pier EI factor (both axes) in the effective case",
    "effective_deck_torsion_factor": "-, deck GJ factor in the effective case",
    "damping_ratio": "-, Rayleigh",
    "damping_modes": "-, the two modes the Rayleigh damping is fitted to",
    "max_deck_element": "m",
    "pier_elements": "-",
    "area": "m^2",
    "torsion_constant": "m^4",
    "inertia_vertical": "m^4, bending in the vertical plane",
    "inertia_horizontal": "m^4, bending in the horizontal plane",
    "youngs_modulus": "Pa",
    "poisson_ratio": "-",
    "density": "kg/m^3",
    "height": "m, base to deck axis",
    "tangential_top": "m, outer size along the deck tangent at the top",
    "tangential_base": "m, at the base (linear taper)",
    "radial_top": "m, outer size along the radius",
    "radial_base": "m",
    "wall_thickness": "m",
    "position": "m, arc length (absent: span joints)",
    "outward_offset": "m, track 1 centre radially outward of the deck axis",
    "rail_height": "m, rail head above the deck axis",
    "contact_distance": "m, 2b",
    "cant": "rad, outer rail raised",
    "tangential": "restrained at the abutments? (deck frame t)",
    "radial": "restrained? (n)",
    "vertical": "restrained? (z)",
    "torsion": "restrained? (rotation about t)",
    "rotation_radial_axis": "restrained? (rotation about n)",
    "rotation_vertical_axis": "restrained? (rotation about z)",
}


def _to_toml_text(spec: BridgeSpec) -> str:
    lines = ["# vbi-jax bridge description (BridgeSpec). SI units: m, kg, s, N, Pa, rad.", ""]

    def kv(name, value):
        if value is None:
            lines.append(f"# {name} = ...  # {_UNITS.get(name, '')}")
        else:
            lines.append(f"{name} = {_fmt(value)}  # {_UNITS.get(name, '')}")

    for f in dataclasses.fields(spec):
        if f.name in ("piers", "deck", "deck_material", "pier_material", "bearings", "track"):
            continue
        kv(f.name, getattr(spec, f.name))
    for name in ("deck", "deck_material", "pier_material", "bearings", "track"):
        obj = getattr(spec, name)
        lines += ["", f"[{name}]"]
        for f in dataclasses.fields(obj):
            kv(f.name, getattr(obj, f.name))
    for pier in spec.piers:
        lines += ["", "[[piers]]"]
        for f in dataclasses.fields(pier):
            kv(f.name, getattr(pier, f.name))
    return "\n".join(lines) + "\n"
