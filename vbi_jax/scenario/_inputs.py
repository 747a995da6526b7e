"""A scenario's inputs from a row of a scenario table: the one place where a row's columns become a
`CoupledSystem` and a `GroundMotion`, for campaign chunks, the sensitivity verb and the studies alike.

`scenario_setup(model, ground)` does the set-up that every row shares (the FE model, its modes and the
base coupled system; the record folders; NumPy, once). `scenario_inputs(row, setup)` then gives the row's
system (its speed, irregularity sample, bridge and suspension damping) and its motion (the synthetic
generator or a record: cut at its Arias start, resampled to the common step, scaled to its PGA, rotated by
its incidence, arriving at its time, on the common grid of `duration_s`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._constants import GRAVITY
from .._errors import VbiInputError
from ..coupled import with_irregularity_seed
from ..ground import GroundMotion, synthetic_ground_motion
from ._case import model_case
from ._config import GroundConfig, ModelConfig
from ._schema import DEFAULT_SCENARIO, SYNTHETIC

#: standard gravity, m/s^2


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScenarioSetup:
    """What every row of a scenario table shares: the base coupled system (`system`, at the default
    speed), the record folders by name (`records`), the common motion grid (`duration_s`, s; `ground_dt`,
    s), where a record starts (`arias_start`, a fraction of its Arias intensity), the irregularity options
    (`spectrum`, `taper_length`, m) and the records found unreadable (`bad_records`: name -> reason)."""

    system: object
    records: dict
    duration_s: float = 30.0
    ground_dt: float = 0.005
    arias_start: float = 0.05
    spectrum: str = "low"
    taper_length: float = 20.0
    bad_records: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class InputCache:
    """Reused between rows: the track of each irregularity seed (2-3 s of NumPy each) and each record cut
    and resampled to the common grid."""

    tracks: dict = dataclasses.field(default_factory=dict)
    motions: dict = dataclasses.field(default_factory=dict)


class ScenarioInputs(eqx.Module):
    """A scenario's coupled system and ground motion."""

    system: object
    motion: object


def record_folders(ground: GroundConfig, base_dir=".", *, source: str = "config") -> dict:
    """record name -> folder: the sub-folders of `ground.records` (relative to `base_dir`, the
    configuration's folder); empty for synthetic motions only."""
    if not ground.records:
        return {}
    p = Path(ground.records)
    if not p.is_absolute():
        p = Path(base_dir) / p
    if not p.is_dir():
        raise VbiInputError("records folder not found", source=str(p), field="ground.records")
    return {d.name: d for d in sorted(p.iterdir()) if d.is_dir()}


def check_records(folders: dict, names) -> dict:
    """record name -> reason, for the records among `names` whose folder cannot be read as a three-component
    record (e.g. a missing component file): those scenarios are reported, not run."""
    bad = {}
    for name in sorted(set(names) - {SYNTHETIC}):
        if name not in folders:
            continue
        try:
            GroundMotion.from_folder(folders[name])
        except VbiInputError as exc:
            bad[name] = f"record {name!r} unreadable: {exc}"
    return bad


def base_system(model: ModelConfig, base_dir=".", *, source: str = "config"):
    """The coupled system of `[model]` (FE model, modes, train, track; NumPy set-up): its case
    (`model_case`: the bridge and vehicle files, relative to `base_dir`, and the default speed) with its
    train, truncation and track options."""
    return model_case(model, base_dir, source=source).coupled_system(**model.system_kwargs())


def scenario_setup(
    model: ModelConfig | None = None,
    ground: GroundConfig | None = None,
    base_dir=".",
    *,
    record_names=(),
    source: str = "config",
) -> ScenarioSetup:
    """The set-up shared by the rows: the base system of `model`, the record folders of `ground` (relative
    to `base_dir`) and, for the records among `record_names`, the ones that cannot be read."""
    model = model or ModelConfig()
    ground = ground or GroundConfig()
    folders = record_folders(ground, base_dir, source=source)
    return ScenarioSetup(
        system=base_system(model, base_dir, source=source),
        records=folders,
        duration_s=ground.duration_s,
        ground_dt=ground.dt,
        arias_start=ground.arias_start,
        spectrum=model.spectrum,
        taper_length=model.taper_length,
        bad_records=check_records(folders, record_names),
    )


def _isnan(v) -> bool:
    try:
        return bool(np.isnan(v))
    except TypeError:
        return False


def complete_row(row) -> dict:
    """The row as a dict with `DEFAULT_SCENARIO` for its missing (or NaN) standard columns; a NaN `pga_g`
    stays NaN (it means: scale the record by `scale`)."""
    full = dict(DEFAULT_SCENARIO)
    full.update({k: v for k, v in dict(row).items() if not (k in DEFAULT_SCENARIO and _isnan(v) and k != "pga_g")})
    return full


def scenario_motion(row, setup: ScenarioSetup, cache: InputCache | None = None):
    """The row's `GroundMotion` on the set-up's grid: scaled, rotated, arriving at its time."""
    cache = cache if cache is not None else InputCache()
    row = complete_row(row)
    n = int(round(setup.duration_s / setup.ground_dt)) + 1
    rec = str(row["record"])
    pga = float(row["pga_g"])
    if rec == SYNTHETIC:
        target = pga * GRAVITY if math.isfinite(pga) else 0.1 * GRAVITY * float(row["scale"])
        m = synthetic_ground_motion(
            seed=int(row["seed"]), duration=setup.duration_s, dt=setup.ground_dt, pga_horizontal=target
        )
        acc = np.asarray(m.acc)[:, :n]
    else:
        if rec not in cache.motions:
            m = GroundMotion.from_folder(setup.records[rec])
            raw = np.asarray(m.acc)[:, : int(m.n_valid)]
            arias = np.cumsum(raw[0] ** 2 + raw[1] ** 2)
            i0 = int(np.searchsorted(arias, setup.arias_start * arias[-1])) if arias[-1] > 0 else 0
            cut = GroundMotion(jax.device_put(raw[:, i0:]), m.dt, 0.0).resample(setup.ground_dt)
            a = np.zeros((3, n))
            v = np.asarray(cut.acc)[:, : min(n, int(cut.n_valid))]
            a[:, : v.shape[1]] = v
            cache.motions[rec] = a
        acc = cache.motions[rec]
        hp = float(np.max(np.abs(acc[:2])))
        f = (pga * GRAVITY / hp) if math.isfinite(pga) else float(row["scale"])
        acc = acc * f
    if acc.shape[1] < n:
        acc = np.pad(acc, ((0, 0), (0, n - acc.shape[1])))
    m = GroundMotion(jax.device_put(acc), setup.ground_dt, 0.0)  # device_put: no program per record length
    return m.rotate(math.radians(float(row["incidence_deg"]))).with_arrival(float(row["arrival_time_s"]))


def scenario_system(row, setup: ScenarioSetup, cache: InputCache | None = None):
    """The row's `CoupledSystem`: the base with its speed, irregularity sample and model parameters."""
    cache = cache if cache is not None else InputCache()
    row = complete_row(row)
    base = setup.system
    s = eqx.tree_at(lambda x: x.train.speed, base, jnp.asarray(float(row["speed_kmh"]) / 3.6))
    if base.track.irregularity is not None:  # `[model] irregularity = false`: smooth rails in every row
        key = int(row["irregularity_seed"])
        if key not in cache.tracks:
            cache.tracks[key] = with_irregularity_seed(
                base, key, spectrum=setup.spectrum, taper_length=setup.taper_length
            ).track
        s = eqx.tree_at(lambda x: x.track, s, cache.tracks[key])
    if "bridge_damping_ratio" in row and math.isfinite(float(row["bridge_damping_ratio"])):
        s = eqx.tree_at(lambda x: x.modal.zeta, s, jnp.full_like(s.modal.zeta, float(row["bridge_damping_ratio"])))
    for col, attr in (("primary_damping_scale", "primary_damping"), ("secondary_damping_scale", "secondary_damping")):
        if col in row and math.isfinite(float(row[col])):
            s = eqx.tree_at(
                lambda x, a=attr: getattr(x.train.vehicle, a), s, getattr(s.train.vehicle, attr) * float(row[col])
            )
    return s


def scenario_inputs(row, setup: ScenarioSetup, cache: InputCache | None = None) -> ScenarioInputs:
    """The row's `ScenarioInputs` (system and motion): `scenario_system` and `scenario_motion`. Rows are
    checked beforehand (`scenario_problems`); `cache` keeps tracks and records between
    rows."""
    cache = cache if cache is not None else InputCache()
    return ScenarioInputs(scenario_system(row, setup, cache), scenario_motion(row, setup, cache))
