"""A campaign's plan, decided without JAX: its scenario table, the order it runs in, how chunks run and how large
they are, which rows of a chunk run in shared-schedule batches, which programs are built before the chunks
(`ahead_programs`), and whether each earthquake acts on the run; and the one check that computes before the
campaign does: the train's steady curving at each of its speeds (`check_scenario_speeds`).

Scenarios whose coupled systems are identical (`scenario_group`) share their earthquake-free run; the
campaign stores and chunks them grouped, by arrival time within a group (`order_for_sharing`). On a CPU a
chunk's groups run in shared-schedule batches (`shared_batches`; a row the schedule does not fit,
`schedule_misfit`, runs again on the exact path); on accelerators the exact path runs in wide vmapped batches
(`default_mode`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .._errors import VbiInputError
from .._status import Status
from ..ground import survey_record_folder
from ..scenario import DEFAULT_SCENARIO, PARAMETER_COLUMNS, check_steady_curving, complete_row, record_folders
from ..scenario import sample_scenarios, scenario_grid, scenarios_from_file
from ._config import as_config

if TYPE_CHECKING:  # annotations only: the inputs come from `prepare`, which needs JAX
    from ._chunks import CampaignInputs

#: the default chunk of shared-schedule and vmapped campaigns: on the paper's timing campaign a scenario
#: costs 1.32x more in a shared batch of 16 than in one of 32
WIDE_BATCH = 32
#: shared-schedule batches: a scenario whose wheelsets strayed further than this (m) from the positions its
#: rail was evaluated at, or that drifted off the constraint, is run again on the exact path
SCHEDULE_TOLERANCE_M = 0.2
#: the smallest group run as a shared-schedule batch (smaller ones run on the exact path)
MIN_SHARED_GROUP = 2


def campaign_scenarios(cfg) -> pd.DataFrame:
    """The scenario table of a campaign configuration.

    Arguments:
        cfg: a `CampaignConfig` (or its tables).

    Returns:
        The table of its `[scenarios]` section: the file it names (relative to the configuration's folder),
        its grid, or its sample (Monte Carlo or Latin hypercube), in the order given; where it sets no
        `speed_kmh`, every row runs at `[model] speed_kmh` (default 120 km/h).
    """
    cfg = as_config(cfg)
    sc = cfg.scenarios
    speed = cfg.model.default_speed_kmh
    if sc.file is not None:
        f = Path(sc.file)
        if not f.is_absolute():
            f = Path(cfg.base_dir) / f
        return scenarios_from_file(f, defaults={"speed_kmh": speed})
    if sc.grid is not None:
        return scenario_grid(**{**sc.grid, "speed_kmh": sc.grid.get("speed_kmh", [speed])})
    distributions = dict(sc.distributions)
    spec = distributions.get("record")
    if isinstance(spec, Mapping) and spec.get("dist") == "all":
        if set(spec) != {"dist"}:
            raise VbiInputError(
                f'record = {{ dist = "all" }} takes no parameters, got {sorted(set(spec) - {"dist"})}',
                source=cfg.source,
                field="scenarios.distributions.record",
            )
        distributions["record"] = {"dist": "choice", "values": usable_records(cfg)}
    table = sample_scenarios(sc.n, distributions, seed=sc.seed, method=sc.method)
    return table if "speed_kmh" in distributions else table.assign(speed_kmh=speed)


def usable_records(cfg) -> list[str]:
    """The records of a campaign's `[ground] records` folder that make a three-component run (`vbi-jax
    records` says which: `vbi_jax.ground.survey_records`), by name: what `record = { dist = "all" }` samples,
    with equal weights.

    Arguments:
        cfg: a `CampaignConfig` (or its tables).

    Returns:
        The names, sorted. Raises `VbiInputError` when the folder holds none (or none is configured).
    """
    cfg = as_config(cfg)
    folders = available_records(cfg)
    usable = sorted(name for name, folder in folders.items() if survey_record_folder(folder)["usable"])
    if not usable:
        where = f"in {cfg.ground.records!r}" if cfg.ground.records else "([ground] records is not set)"
        raise VbiInputError(
            f'record = {{ dist = "all" }}: no usable record {where}',
            source=cfg.source,
            field="scenarios.distributions.record",
        )
    return usable


def available_records(cfg) -> dict:
    """The ground-motion records a campaign can use.

    Arguments:
        cfg: a `CampaignConfig` (or its tables).

    Returns:
        Record name -> its folder, for the campaign's `[ground] records` folder (empty without one).
    """
    cfg = as_config(cfg)
    return record_folders(cfg.ground, cfg.base_dir, source=cfg.source)


def default_mode(backend: str) -> str:
    """How a campaign's chunks run when neither `[campaign] mode` nor `--mode` says.

    On CPUs `"shared"`: each group of scenarios with the same system (`scenario_group`) in shared-schedule
    batches, the earthquake-free runs shared; groups too small for a batch and the scenarios the schedule
    does not fit on the exact path. On accelerators `"vmap"`: wide batches of the exact path.
    `"sequential"` is the exact path, the reference. On the paper's timing campaign shared batches run
    about 2.7 times as many scenarios a minute as the exact path, peaks within 1e-5 of it (`vbi-jax bench
    --quick`: `shared_schedule_speedup`, `shared_schedule_peak_error`).

    Arguments:
        backend: the JAX backend's name (`jax.default_backend()`: "cpu", "gpu", "tpu", ...).

    Returns:
        `"shared"` for "cpu", else `"vmap"`.
    """
    return "shared" if backend == "cpu" else "vmap"


def default_batch(mode: str, n_scenarios: int, workers: int = 1) -> int:
    """The chunk size of a campaign that names none (`[campaign] batch`, `--batch`).

    Arguments:
        mode: how the chunks run (`"sequential"`, `"shared"` or `"vmap"`).
        n_scenarios: the campaign's number of scenarios.
        workers: the processes that run chunks at once.

    Returns:
        8 on the exact path one scenario after the other (`"sequential"`: chunks are only for resuming); in
        shared-schedule and vmapped chunks `WIDE_BATCH`, but no more than each worker's share of the
        scenarios rounded up to a multiple of 8 (at least 8), so that a small campaign is not padded to a
        wide batch; with several workers half that share, so that each worker gets two chunks: chunks run
        in arrival order and a shared batch integrates from its first arrival, so the first chunk costs the
        most and the last the least, and the worker that took the first takes the last.
    """
    if mode == "sequential":
        return 8
    w = max(int(workers), 1)
    share = -(-int(n_scenarios) // (2 * w if w > 1 else 1))
    return int(min(WIDE_BATCH, max(8, 8 * -(-share // 8))))


def scenario_group(row) -> tuple:
    """The key of the scenarios whose coupled systems are identical: they share their earthquake-free run.

    Arguments:
        row: a scenario (a row of a scenario table; missing standard columns take `DEFAULT_SCENARIO`).

    Returns:
        (speed in km/h, irregularity seed, the model parameters of `PARAMETER_COLUMNS`), a missing or NaN
        parameter as "nan" (so that equal rows give equal keys).
    """
    row = complete_row(row)
    key = [float(row["speed_kmh"]), int(row["irregularity_seed"])]
    for col in PARAMETER_COLUMNS:
        v = row.get(col, np.nan)
        key.append(float(v) if v is not None and not np.isnan(float(v)) else float("nan"))
    return tuple("nan" if isinstance(k, float) and math.isnan(k) else k for k in key)


def order_for_sharing(scenarios: pd.DataFrame) -> pd.DataFrame:
    """The scenario table in the order a campaign stores and runs it.

    Arguments:
        scenarios: the scenario table.

    Returns:
        Its rows grouped by `scenario_group` (groups in the order of their first row), by arrival time within
        a group, so that consecutive scenarios of a chunk continue one earthquake-free run; ties keep the
        table's order. The index is reset.
    """
    if not len(scenarios):
        return scenarios
    keys = [repr(scenario_group(r)) for _, r in scenarios.iterrows()]
    arr = pd.to_numeric(scenarios.get("arrival_time_s", pd.Series(np.nan, index=scenarios.index)), errors="coerce")
    order = pd.DataFrame(
        {"g": keys, "t": arr.fillna(DEFAULT_SCENARIO["arrival_time_s"]).to_numpy(), "i": np.arange(len(scenarios))}
    )
    first = order.groupby("g", sort=False)["i"].transform("min")
    idx = order.assign(f=first).sort_values(["f", "t", "i"], kind="stable")["i"].to_numpy()
    return scenarios.iloc[idx].reset_index(drop=True)


@dataclasses.dataclass(frozen=True)
class SharedBatches:
    """How a chunk's rows run in `"shared"` mode: `batches`, the row positions of each shared-schedule batch
    (consecutive rows of one `scenario_group`, at most `size` of them), in the order they run; `exact`, the
    rows of runs too short for a batch, for the exact path; `size`, the members of a batch (its padded
    shape)."""

    batches: tuple[tuple[int, ...], ...]
    exact: tuple[int, ...]
    size: int


def shared_batches(rows: pd.DataFrame, batch: int | None) -> SharedBatches:
    """Split a chunk's rows into shared-schedule batches and rows for the exact path.

    Each run of consecutive rows of one `scenario_group` is cut into batches of `batch` rows; a batch of
    fewer than `MIN_SHARED_GROUP` or a quarter of `batch` rows goes to the exact path instead (a batch costs
    its padded size, plus the earthquake-free member, at about a quarter of an exact run per member: fewer
    scenarios than that run faster on the exact path).

    Arguments:
        rows: the chunk's scenarios, in the campaign's order (`order_for_sharing`).
        batch: the campaign's chunk size (None: the chunk's length).

    Returns:
        The `SharedBatches` of the chunk (row positions 0..len(rows) - 1).
    """
    keys = [scenario_group(r) for _, r in rows.iterrows()]
    runs, start = [], 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[start]:
            runs.append(list(range(start, i)))
            start = i
    batches, exact = [], []
    size = batch or len(rows)
    fewest = max(MIN_SHARED_GROUP, size // 4)
    for idx in runs:
        for j in range(0, len(idx), size):
            part = idx[j : j + size]
            if len(part) < fewest:
                exact += part
            else:
                batches.append(tuple(part))
    return SharedBatches(batches=tuple(batches), exact=tuple(exact), size=size)


#: the programs a chunk of each mode may run (`compile_chunk_program`): the shared-schedule batch and the
#: exact path the rows it does not fit run again on; the exact path
CHUNK_PROGRAMS = {"shared": ("shared", "exact"), "sequential": ("exact",), "vmap": ("exact",)}


def ahead_programs(mode: str, scenarios: pd.DataFrame, batch: int | None) -> tuple[str, ...]:
    """The programs a campaign builds before its chunks run: `CHUNK_PROGRAMS[mode]`, but in `"shared"` mode
    the exact path only where a chunk leaves rows to it (a group too small for a shared batch,
    `shared_batches`). Otherwise the exact path is built by the first task that runs rows again that a
    schedule does not fit; most campaigns of moderate shaking have none (the paper's case, 64 scenarios at
    a median PGA of 0.05 g: none; at 0.1 g: one), and then the campaign compiles one program fewer.

    Arguments:
        mode: the campaign's mode (`MODES`).
        scenarios: its rows in the campaign's order (`order_for_sharing`), cut into chunks of `batch`.
        batch: the chunk size (None: one chunk).

    Returns:
        The programs' names (`CHUNK_PROGRAMS`' order: the one the chunks wait for first).
    """
    programs = CHUNK_PROGRAMS[mode]
    if mode != "shared":
        return programs
    size = batch or max(len(scenarios), 1)
    chunks = (scenarios.iloc[k : k + size] for k in range(0, len(scenarios), size))
    return programs if any(shared_batches(c, batch).exact for c in chunks) else programs[:1]


def schedule_misfit(offset: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Which members of a shared-schedule batch run again on the exact path.

    Arguments:
        offset: each member's largest distance between its wheelsets and the positions its rail was
            evaluated at (m).
        status: each member's status bits in the shared batch.

    Returns:
        A boolean array: the offset beyond `SCHEDULE_TOLERANCE_M` or not finite, or the constraint drift
        flagged (`Status.DRIFT`).
    """
    return (offset > SCHEDULE_TOLERANCE_M) | ((status & int(Status.DRIFT)) != 0) | ~np.isfinite(offset)


def arrival_problems(rows: pd.DataFrame, inputs: CampaignInputs) -> list[str]:
    """Why each row's earthquake cannot act on the run, if it cannot.

    Arguments:
        rows: scenarios.
        inputs: the campaign's set-up (`prepare`): its base system, `[run] t_end` and `[ground] duration_s`.

    Returns:
        Per row, "" or the reason: it arrives after the run ends (the last axle leaves the deck at the row's
        speed, or `[run] t_end`), or its shaking (`[ground] duration_s` long) is over before the first axle
        reaches the deck.
    """
    if not len(rows):
        return []
    full = [complete_row(r) for _, r in rows.iterrows()]
    arrival = np.array([float(r["arrival_time_s"]) for r in full])
    speed = np.array([float(r["speed_kmh"]) for r in full]) / 3.6
    base = inputs.system
    length = float(base.passage_time()) * float(base.train.speed)  # the passage's track length, m
    with np.errstate(divide="ignore", invalid="ignore"):
        t_stop = np.full(len(full), inputs.t_end_fixed) if inputs.t_end_fixed else length / speed
    out = []
    for a, t, v in zip(arrival, t_stop, speed):
        if np.isfinite(a) and np.isfinite(t) and a > t:
            end = "[run] t_end" if inputs.t_end_fixed else f"the last axle leaves the deck at {v * 3.6:g} km/h"
            out.append(f"arrival_time_s={a:g} s is after the run ends ({t:.4g} s: {end}): no shaking in the run")
        elif np.isfinite(a) and a < -inputs.duration_s:
            out.append(
                f"arrival_time_s={a:g} s < -{inputs.duration_s:g} s ([ground] duration_s): the shaking is "
                "over before the train reaches the deck"
            )
        else:
            out.append("")
    return out


def check_arrivals(cfg, scenarios: pd.DataFrame, inputs: CampaignInputs) -> None:
    """Before compute: the arrival times a `[scenarios.grid]` or `[scenarios.distributions]` gives must act on
    the run (`arrival_problems`). The rows of a scenario file run as given (an arrival after the run has the
    earthquake-free run's outcome), unless none of them can act on the run.

    Arguments:
        cfg: the `CampaignConfig` (or its tables).
        scenarios: its scenario table.
        inputs: its set-up (`prepare`).

    Returns:
        None; raises `VbiInputError` naming the file, the table and the key when the arrivals do not act.
    """
    cfg = as_config(cfg)
    problems = arrival_problems(scenarios, inputs)
    bad = [p for p in problems if p]
    if not bad:
        return
    table = "grid" if cfg.scenarios.grid is not None else "distributions" if cfg.scenarios.distributions else None
    if table is not None:
        raise VbiInputError(
            f"{len(bad)} of {len(problems)} scenarios: {bad[0]}",
            source=cfg.source,
            field=f"scenarios.{table}.arrival_time_s",
        )
    if len(bad) == len(problems):
        raise VbiInputError(f"no scenario can run; first problem: {bad[0]}", source=cfg.source, field="scenarios")


def scenario_speeds(scenarios: pd.DataFrame) -> np.ndarray:
    """The distinct speeds a campaign runs at.

    Arguments:
        scenarios: the scenario table.

    Returns:
        Its `speed_kmh` values (a missing column or value: `DEFAULT_SCENARIO`'s, as the rows run), rounded
        to 0.1 km/h, without the speeds that are not > 0 (`scenario_problems` reports those rows), sorted.
    """
    default = float(DEFAULT_SCENARIO["speed_kmh"])
    col = scenarios["speed_kmh"] if "speed_kmh" in scenarios.columns else pd.Series(default, index=scenarios.index)
    v = pd.to_numeric(col, errors="coerce").fillna(default).to_numpy(dtype=float)
    return np.unique(np.round(v[np.isfinite(v) & (v > 0)], 1))


def check_scenario_speeds(cfg, scenarios: pd.DataFrame, inputs: CampaignInputs, table=None) -> pd.DataFrame:
    """Before compute: the train's steady curving on the case's curve and cant at every distinct speed of the
    campaign (`scenario_speeds`; `vbi_jax.scenario.check_steady_curving`). A speed at which the steady state
    already exceeds the derailment or offload limit, or lifts a wheel, is refused unless `[run]
    allow_unsafe`; with it the campaign runs and a warning gives the same figures.

    Arguments:
        cfg: the `CampaignConfig` (or its tables).
        scenarios: its scenario table.
        inputs: its set-up (`prepare`): the base system (vehicle, track).
        table: the steady-curving table of `inputs.system` at `scenario_speeds(scenarios)` where already
            computed (a worker's, `vbi_jax.campaign._workers.steady_curving_table`); None: computed here.

    Returns:
        The steady-curving table (one row per speed). Raises `VbiInputError` naming each unsafe speed (km/h),
        its cant deficiency (mm), steady Q/P, offload and smallest wheel load, and how to run anyway.
    """
    cfg = as_config(cfg)
    return check_steady_curving(
        inputs.system,
        scenario_speeds(scenarios),
        allow_unsafe=cfg.run.allow_unsafe,
        override="set [run] allow_unsafe = true (or vbi-jax campaign --allow-unsafe)",
        source=cfg.source,
        field="scenarios.speed_kmh",
        table=table,
    )
