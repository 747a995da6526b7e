"""Vectorised campaign execution: scenarios -> coupled runs `jax.vmap`ped in chunks -> one results row each.

A chunk of `batch` scenarios becomes one stacked `CoupledSystem` (speed, irregularity, bridge damping,
suspension damping per scenario) and one stacked `GroundMotion` (records resampled to the campaign's dt,
cut to its duration, zero-padded to one length), run by one compiled function: the shapes are fixed for the
whole campaign (the step `dt` and step count come from the slowest scenario), so it compiles once. With
several local devices the batch axis is sharded over them. With a Dask scheduler each worker runs whole
chunks. Finished chunks are written atomically to the `CampaignStore`; a rerun resumes.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._errors import VbiInputError
from .._progress import Stage
from ..scenario import (
    DEFAULT_SCENARIO,
    PARAMETER_COLUMNS,
    SYNTHETIC,
    InputCache,
    ScenarioSetup,
    complete_row,
    scenario_inputs,
    scenario_setup,
)
from ._config import CampaignConfig, as_config, check_config, load_config  # noqa: F401  (re-exported)
from ..scenario import sample_scenarios, scenario_grid, scenario_problems, scenarios_from_file
from ._store import CampaignStore
from ..internal import quiet_steps

#: status bit of a scenario rejected before compute (bad input); its reason is in `status_text`
STATUS_INPUT = 16
#: status bit of a scenario whose gradient columns are not finite
STATUS_GRADIENT = 32

EXAMPLE_CONFIG = """\
# vbi-jax campaign: a small Monte Carlo timing campaign (a few minutes on a laptop).
# Run it:  vbi-jax campaign example.toml --out vbi_out/example
# Resume:  the same command again (finished chunks are skipped).
# Report:  vbi-jax report vbi_out/example

[campaign]
name = "example-timing"
batch = 8                 # scenarios per chunk (one compiled batch); several chunks make resuming useful.
                          # Without it: 32 in shared batches (per scenario about 1.3x cheaper than 16 on the
                          # paper's case; at most each worker's share, rounded up to 8), 8 on the exact path
# mode = "shared"         # how chunks run: "shared" (CPU default: shared-schedule batches, peaks within about
                          # 2e-4 of the exact path), "sequential" (the exact path) or "vmap" (GPU default)

[model]                   # the coupled system (SI units); anything not given takes the package defaults
n_vehicles = 2            # the paper's train has 10
f_max = 20.0              # modes up to this frequency (Hz); the paper's coupled case uses 30
max_deck_element = 6.0    # m; the reference bridge uses 1.5 (coarser is faster, for the example)
pier_elements = 4
stiffness = "effective"
approach_length = 20.0    # m of embankment before the deck (settling run)

[ground]
records = ""              # folder with one sub-folder per record (PEER AT2 / K-NET); "" = synthetic only
duration_s = 12.0         # each motion cut (or generated) to this length, s
dt = 0.01                 # common sampling interval, s
arias_start = 0.05        # records start at this fraction of their Arias intensity

[scenarios]               # sampled (or: file = "scenarios.csv", or [scenarios.grid] with lists)
n = 24
method = "latin-hypercube"
seed = 1

[scenarios.distributions]
arrival_time_s = { dist = "uniform", low = -4.0, high = 4.0 }   # relative to the first axle on the deck
pga_g = { dist = "lognormal", median = 0.1, beta = 0.5 }
seed = { dist = "integers", low = 0, high = 100000 }             # synthetic ground-motion seed
incidence_deg = { dist = "uniform", low = 0.0, high = 180.0 }

[run]
dt = 0.0                  # time step, s (0: the production default, 5 ms at 60 km/h and above)

# Optional: the EN 14363-style evaluation beside the paper's instantaneous Q/P (columns yq_en14363_*,
# offload_sliding_mean_*, flange_climb*); these are the defaults. See docs/safety_evaluation.md.
# [safety]
# window_m = 2.0                  # sliding mean over this length of track, m
# cutoff_hz = 20.0                # low-pass of the wheel forces before Y/Q is formed, Hz
# filter_order = 4                # Butterworth order
# flange_climb_distance_m = 2.0   # flange climb: Y/Q above Nadal's limit over more than this, m
# flange_angle = 1.2217           # rad (70 degrees); default: the contact parameters'
# mu = 0.3                        # Nadal's friction coefficient; default: the contact parameters'

# Optional: per scenario, the KS aggregates of the measures (ks_<measure>) and their gradients
# (d_<measure>__d_<parameter>, forward mode; about 2 x the run per parameter); `vbi-jax report` then adds
# the smoothed exceedance probabilities and their gradients.
# [sensitivity]
# parameters = ["speed_kmh", "secondary_damping_scale"]
# rho = 100.0
"""


def en14363_evaluation(cfg=None):
    """The `vbi_jax.metrics.EN14363Evaluation` of a campaign configuration's `[safety]` section (the
    defaults for None or without one)."""
    from ..metrics import EN14363Evaluation

    return EN14363Evaluation() if cfg is None else as_config(cfg).evaluation()


def campaign_scenarios(cfg) -> pd.DataFrame:
    """The campaign's scenario table (explicit file, grid or sample)."""
    cfg = as_config(cfg)
    sc = cfg.scenarios
    if sc.file is not None:
        f = Path(sc.file)
        if not f.is_absolute():
            f = Path(cfg.base_dir) / f
        return scenarios_from_file(f)
    if sc.grid is not None:
        return scenario_grid(**sc.grid)
    return sample_scenarios(sc.n, sc.distributions, seed=sc.seed, method=sc.method)


# ------------------------------------------------------------------------------------------ inputs


@dataclass(kw_only=True)
class CampaignInputs(ScenarioSetup):
    """What a campaign holds fixed: a scenario's set-up (`vbi_jax.scenario.ScenarioSetup`), the step `dt`
    (s) and step count, the fixed end time (None: each scenario's passage), the gradient columns'
    `sensitivity` options, the `[safety]` evaluation and the size of its sliding-mean ring buffer, and how
    chunks run (`mode`)."""

    dt: float
    n_steps: int
    t_end_fixed: float | None = None
    sensitivity: object = None  # vbi_jax.scenario.SensitivityOptions or None
    en14363: object = None  # the EN14363Evaluation of the [safety] section
    en14363_size: int = 1  # ring buffer of its sliding mean (samples): the slowest scenario's window
    mode: str | None = None  # [campaign] mode: how chunks run (None: `default_mode()`)
    # each group's earthquake-free carry at the last shared batch's start, continued by the next batch of
    # the group in this process (`_shared_rows`): not an input, a cache
    prefixes: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)


def available_records(cfg) -> dict:
    """record name -> folder, for the campaign's records folder (empty without one)."""
    from ..scenario import record_folders

    cfg = as_config(cfg)
    return record_folders(cfg.ground, cfg.base_dir, source=cfg.source)


def prepare(cfg, scenarios: pd.DataFrame) -> CampaignInputs:
    """Set-up shared by every chunk (NumPy, once): the scenarios' set-up (`vbi_jax.scenario.scenario_setup`:
    base system, records), the step and the step count."""
    from ..coupled import default_time_step, run_en14363_setup

    cfg = as_config(cfg)
    setup = scenario_setup(cfg.model, cfg.ground, cfg.base_dir, record_names=scenarios["record"], source=cfg.source)
    base = setup.system
    speeds = scenarios["speed_kmh"].to_numpy(dtype=float) / 3.6
    speeds = speeds[np.isfinite(speeds) & (speeds > 0)]
    vmin = float(speeds.min()) if speeds.size else float(base.train.speed)
    slow = eqx.tree_at(lambda x: x.train.speed, base, jnp.asarray(vmin))
    dt = cfg.run.dt or default_time_step(slow)
    # the slowest scenario has the longest settling run and passage: it fixes the step count
    t_end = cfg.run.t_end or float(slow.passage_time())
    n_steps = max(int(math.ceil((t_end - float(slow.start_time())) / dt - 1e-9)), 1)
    # the standard's evaluation: one ring-buffer size for the whole campaign (the slowest scenario has the
    # longest window in steps), so that every chunk runs the same compiled program; checked here (e.g. a
    # cut-off above the Nyquist frequency of the step), before compute
    std = cfg.evaluation()
    size = int(run_en14363_setup(slow, dt, std).size)
    return CampaignInputs(
        **{f.name: getattr(setup, f.name) for f in dataclasses.fields(ScenarioSetup)},
        dt=dt,
        n_steps=n_steps,
        t_end_fixed=cfg.run.t_end or None,
        sensitivity=cfg.sensitivity,
        en14363=std,
        en14363_size=size,
        mode=cfg.campaign.mode,
    )


# ------------------------------------------------------------------------------------------ the batch


def _one(system, motion, linear, t0, t_stop, dt, n_steps, solver, drift_tolerance, en14363=None):
    from ..coupled import production_run

    res = production_run(
        system, motion, None, t0, dt, 1, n_steps, solver, drift_tolerance, False, linear, t_stop, en14363=en14363
    )
    return (
        res.peaks,
        res.status,
        res.contact_loss_time,
        res.contact_loss_vehicle_time,
        res.contact_loss_wheel,
        res.en14363,
    )


@eqx.filter_jit
def _linearise_batch(systems):
    """The vehicle linearisation of each scenario, one after the other (`lax.map`), in its own program.

    Why not `vmap` it into the run: jaxlib's CPU LAPACK kernels split a batched call over the intra-op
    thread pool and wait for it there; two such calls running concurrently (the linearisation holds several
    independent solves) can occupy every worker of a small pool and wait for each other forever. Seen on
    2 cores at batch 32. Mapped one scenario at a time, each call is unbatched."""
    from ..coupled import vehicle_linearisation

    return jax.lax.map(vehicle_linearisation, systems)


@eqx.filter_jit
def _run_batch(systems, motions, linears, t0, t_stop, dt, n_steps, solver, drift_tolerance, en14363_setups=None):
    return jax.vmap(lambda s, m, lin, a, b, sd: _one(s, m, lin, a, b, dt, n_steps, solver, drift_tolerance, sd))(
        systems, motions, linears, t0, t_stop, en14363_setups
    )


from ..scenario import MODES  # noqa: E402  (execution modes of a chunk, `run_chunk(mode=...)`)


def default_mode() -> str:
    """`"shared"` on CPUs (each group of scenarios with the same system, `scenario_group`, in shared-schedule
    batches, the earthquake-free runs shared; groups too small for a batch and the scenarios the schedule
    does not fit on the exact path), `"vmap"` on accelerators (wide batches of the exact path).

    Measured on the paper's timing campaign (2 workers, chunks of 16, arrival times over the passage):
    180 scenarios a minute in shared batches against 85.5 on the exact path, peaks within 7.7e-6 of it
    (`vbi-jax bench --quick`). `"sequential"` is the exact path, the reference."""
    return "shared" if jax.default_backend() == "cpu" else "vmap"


#: the default chunk of shared-schedule and vmapped campaigns: on the paper's timing campaign a scenario
#: costs 1.32x more in a shared batch of 16 than in one of 32 (`benchmarks/shared_batch_size.py 16 32`)
WIDE_BATCH = 32


def default_batch(mode: str, n_scenarios: int, workers: int = 1) -> int:
    """The chunk size of a campaign that names none (`campaign.batch`, `--batch`): on the exact path
    (`"sequential"`, one scenario after the other) 8; in shared-schedule and vmapped chunks `WIDE_BATCH`,
    but no more than each worker's share of the scenarios rounded up to a multiple of 8 (at least 8), so
    that a small campaign is not padded to a wide batch and every worker gets a chunk."""
    if mode == "sequential":
        return 8
    share = -(-int(n_scenarios) // max(int(workers), 1))
    return int(min(WIDE_BATCH, max(8, 8 * -(-share // 8))))


@eqx.filter_jit
def _run_sequential(
    systems, motions, linears, t0, t_stop, dt, n_steps, solver, drift_tolerance, en14363_setups, quiet, shared, active
):
    """The scenarios of a chunk one after the other (`lax.scan`, each at batch 1), the earthquake-free part
    of each run shared: scenario i starts from the previous scenario's carry after its `quiet[i - 1]`
    earthquake-free steps when `shared[i]` (same system, quiet[i] >= quiet[i - 1]), else from its own start,
    and runs with its ground motion to `n_steps`, keeping its carry after `quiet[i]` steps (`quiet_steps`:
    the motion is exactly zero before them, so that carry is the earthquake-free run's) for the next one.
    The observers (peaks, flags, the standard's windows) ride in the carry, so every scenario's result
    equals its full run's. Step counts are traced (`while_loop`): one program for every arrival time. A
    scenario not `active` (the padding of a short chunk) takes no step."""
    from ..coupled import Run, production_observers, production_result, run_start, run_step, start_state

    def body(prev, x):
        s, m, lin, a, b, sd, kq, same, act = x
        observers = production_observers(s, b, sd)
        run = Run(s, m, lin, a, dt, solver)
        fresh = run_start(run, observers, start_state(s, lin, None))
        carry = jax.tree_util.tree_map(lambda p, f: jnp.where(same, p, f), prev, fresh)

        def advance(c):
            c1 = run_step(run, observers, c[0])[0]
            keep = c1.k == kq
            return c1, jax.tree_util.tree_map(lambda new, old: jnp.where(keep, new, old), c1, c[1])

        k_end = jnp.where(act, n_steps, 0)
        end, quiet_carry = jax.lax.while_loop(lambda c: c[0].k < k_end, advance, (carry, carry))
        return quiet_carry, production_result(run, observers, end, drift_tolerance)

    def first(x):
        return jax.tree_util.tree_map(lambda v: v[0], x)

    s0, m0, lin0, a0, b0, sd0 = first((systems, motions, linears, t0, t_stop, en14363_setups))
    obs0 = production_observers(s0, b0, sd0)
    shape = jax.eval_shape(lambda: run_start(Run(s0, m0, lin0, a0, dt, solver), obs0, start_state(s0, lin0, None)))
    init = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shape)  # never used: shared[0] is False
    _, res = jax.lax.scan(body, init, (systems, motions, linears, t0, t_stop, en14363_setups, quiet, shared, active))
    return (
        res.peaks,
        res.status,
        res.contact_loss_time,
        res.contact_loss_vehicle_time,
        res.contact_loss_wheel,
        res.en14363,
    )


def scenario_group(row) -> tuple:
    """The key of the scenarios whose coupled systems are identical (speed, irregularity sample, model
    parameters): they share their earthquake-free run."""
    row = complete_row(row)
    key = [float(row["speed_kmh"]), int(row["irregularity_seed"])]
    for col in PARAMETER_COLUMNS:
        v = row.get(col, np.nan)
        key.append(float(v) if v is not None and not np.isnan(float(v)) else float("nan"))
    return tuple("nan" if isinstance(k, float) and math.isnan(k) else k for k in key)


def order_for_sharing(scenarios: pd.DataFrame) -> pd.DataFrame:
    """The scenario table in the order a campaign runs it: grouped by `scenario_group`, by arrival time
    within a group (so consecutive scenarios of a chunk continue one earthquake-free run); ties keep the
    table's order."""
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


def _stack(items):
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *items)


def _shard(tree, n_dev):
    if n_dev <= 1:
        return tree
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()), ("batch",))
    sh = NamedSharding(mesh, PartitionSpec("batch"))
    return jax.tree_util.tree_map(lambda x: jax.device_put(x, sh) if getattr(x, "ndim", 0) >= 1 else x, tree)


def arrival_problems(rows: pd.DataFrame, inputs: CampaignInputs) -> list[str]:
    """Per row, "" or why its earthquake cannot act on the run: it arrives after the run ends (the last
    axle leaves the deck at the row's speed, or `[run] t_end`), or its shaking (`[ground] duration_s`
    long) is over before the first axle reaches the deck."""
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
    """Before compute: the arrival times a `[scenarios.grid]` or `[scenarios.distributions]` gives must act
    on the run (`arrival_problems`), else `VbiInputError` naming the file, the table and the key. The rows
    of a scenario file run as given (an arrival after the run has the earthquake-free run's outcome), unless
    none of them can act on the run: then it is an error too."""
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


def run_chunk(
    rows: pd.DataFrame,
    inputs: CampaignInputs,
    *,
    drift_tolerance: float = 1e-5,
    caches=None,
    batch: int | None = None,
    mode: str | None = None,
    share_prefix: bool = True,
) -> pd.DataFrame:
    """Run one chunk of scenarios (a DataFrame slice) and return its results rows (one per scenario, same
    order). Rows with input problems are not simulated: their `status` carries `STATUS_INPUT` and the reason.
    `batch`: pad the chunk to this many scenarios (the compiled shape). `mode` (default `inputs.mode`, the
    configuration's `[campaign] mode`, else `default_mode()`): `"sequential"` (the exact path, one scenario
    after the other in one program), `"vmap"` (the exact path, one vmapped batch; the accelerators'
    default) or `"shared"` (the CPU default: each group's scenarios in shared-schedule batches; the rest and
    the scenarios the schedule does not fit, `SCHEDULE_TOLERANCE_M` or constraint drift, on the exact path
    one after the other). `share_prefix`: consecutive
    scenarios of one `scenario_group` continue one earthquake-free run up to each one's arrival
    (`quiet_steps`) instead of integrating it again (sequential: the same results to rounding; shared: each
    batch starts at its earliest arrival)."""
    from ..coupled import status_text

    caches = caches if caches is not None else InputCache()
    mode = mode or inputs.mode or default_mode()
    if mode not in MODES:
        raise VbiInputError(f"expected mode in {MODES}, got {mode!r}", field="mode")
    problems = scenario_problems(rows, records=set(inputs.records) | {SYNTHETIC})
    bad = inputs.bad_records or {}
    problems = [p or bad.get(str(r), "") for p, r in zip(problems, rows["record"])]
    good = [i for i, p in enumerate(problems) if not p]
    n = inputs.system.n_vehicles
    out = rows.reset_index(drop=True).copy()
    cols = _result_columns(n)
    res = {c: np.full(len(rows), np.nan) for c in cols}
    status = np.full(len(rows), STATUS_INPUT, dtype=np.int64)
    text = [f"input: {p}" if p else "" for p in problems]
    if good:
        sub = rows.iloc[good]
        pairs = [scenario_inputs(r, inputs, caches) for _, r in sub.iterrows()]
        systems, motions = [p.system for p in pairs], [p.motion for p in pairs]
        pk, st, lt, lvt, lw, sd, offset, again = _simulate_rows(
            sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix
        )
        res["schedule_offset_m"][good] = offset
        res["schedule_run_again"][good] = again
        rowsres = _peaks_columns(pk, n)
        rowsres.update(_en14363_columns(sd, n))
        if inputs.sensitivity:
            pad = [motions[-1]] * (max(batch or 0, len(motions)) - len(motions))  # the campaign's compiled shape
            rowsres.update(
                _gradient_columns(systems + [systems[-1]] * len(pad), _stack(motions + pad), inputs, len(good))
            )
            for c in rowsres:
                res.setdefault(c, np.full(len(rows), np.nan))
        for c, v in rowsres.items():
            res[c][good] = v
        res["contact_loss_time_s"][good] = lt
        lvt = np.asarray(lvt, dtype=float).reshape(len(good), n)
        lv = np.argmin(lvt, axis=1)  # the first to lose contact (the lowest number at a tie, as in the run)
        res["contact_loss_vehicle"][good] = np.where(np.isfinite(lt), lv + 1, np.nan)
        for i in range(n):
            res[f"contact_loss_time_s_v{i + 1}"][good] = np.where(np.isfinite(lvt[:, i]), lvt[:, i], np.nan)
        if inputs.sensitivity:
            grads = np.column_stack([rowsres[c] for c in rowsres if c.startswith("d_")])
            st = st | np.where(np.all(np.isfinite(grads), axis=1), 0, STATUS_GRADIENT)
        for j, i in enumerate(good):
            status[i] = int(st[j])
            text[i] = (
                status_text(int(st[j]))
                if not st[j] & STATUS_GRADIENT
                else "; ".join(
                    x for x in (status_text(int(st[j]) & ~STATUS_GRADIENT), "non-finite gradient") if x != "ok"
                )
            )
    names = list(cols) + [c for c in res if c not in cols]
    new = pd.DataFrame({**{c: res[c] for c in names}, "status": status, "status_text": text}, index=out.index)
    # one concatenation (a column at a time fragments the frame); result columns replace any of the input's
    return pd.concat([out.drop(columns=[c for c in new.columns if c in out.columns]), new], axis=1)


def _exact_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix):
    """The exact production path over rows `sub` (their systems and motions): one vmapped batch (`"vmap"`)
    or one scenario after the other with shared earthquake-free runs (otherwise), padded to `batch`."""
    from ..coupled import run_en14363_setup
    from ..integrate import ScanRungeKutta

    n_dev = jax.local_device_count() if mode == "vmap" else 1  # sequential: one device per process
    # every call is padded to the campaign's batch size (and to a multiple of the device count) with
    # copies of its last scenario, so that one compiled program serves the whole campaign
    size = max(len(systems), batch or 0)
    size += (-size) % n_dev
    pad = size - len(systems)
    systems = list(systems) + [systems[-1]] * pad
    motions = list(motions) + [motions[-1]] * pad
    t0s = [float(s.start_time()) for s in systems]
    tstops = [inputs.t_end_fixed if inputs.t_end_fixed else float(s.passage_time()) for s in systems]
    # the standard's evaluation: each scenario's window in steps at its speed, one ring-buffer size
    ev = inputs.en14363 if inputs.en14363 is not None else en14363_evaluation()
    size = max(inputs.en14363_size, 1)
    stds = [run_en14363_setup(s, inputs.dt, ev, size=size) for s in systems]
    S, M = _shard(_stack(systems), n_dev), _shard(_stack(motions), n_dev)
    D = _shard(_stack(stds), n_dev)
    L = _linearise_batch(S)
    if mode == "vmap":
        out = _run_batch(
            S,
            M,
            L,
            jnp.asarray(t0s),
            jnp.asarray(tstops),
            jnp.asarray(inputs.dt),
            inputs.n_steps,
            ScanRungeKutta.rk4(),
            jnp.asarray(drift_tolerance),
            D,
        )
    else:
        quiet, shared = _sharing(sub, t0s, inputs, pad, share_prefix)
        out = _run_sequential(
            S,
            M,
            L,
            jnp.asarray(t0s),
            jnp.asarray(tstops),
            jnp.asarray(inputs.dt),
            jnp.asarray(inputs.n_steps),
            ScanRungeKutta.rk4(),
            jnp.asarray(drift_tolerance),
            D,
            jnp.asarray(quiet),
            jnp.asarray(shared),
            jnp.arange(len(systems)) < len(sub),
        )
    out = jax.tree_util.tree_map(lambda x: np.asarray(x)[: len(sub)], out)
    return out + (np.zeros(len(sub)) * np.nan,)


def _shared_rows(sub, system, motions, inputs, drift_tolerance, batch, share_prefix):
    """One group's rows `sub` (sorted by arrival) as one shared-schedule batch padded to `batch` members
    (`vbi_jax.coupled.simulate_shared`), started from the group's earthquake-free run at the earliest arrival.
    That run continues the one an earlier batch of the group left in `inputs.prefixes` (this process's chunks
    come in arrival order: each worker integrates its groups' earthquake-free runs once, not once a chunk)."""
    from ..coupled import jitted_linearisation, prefix_placeholder, run_en14363_setup, shared_production_run
    from ..integrate import ScanRungeKutta

    pad = max(batch or 0, len(motions)) - len(motions)
    M = _stack(list(motions) + [motions[-1]] * pad)
    t0 = float(system.start_time())
    t_stop = inputs.t_end_fixed if inputs.t_end_fixed else float(system.passage_time())
    ev = inputs.en14363 if inputs.en14363 is not None else en14363_evaluation()
    std = run_en14363_setup(system, inputs.dt, ev, size=max(inputs.en14363_size, 1))
    k = 0
    if share_prefix:
        k = min(
            quiet_steps(t0, inputs.dt, float(complete_row(r)["arrival_time_s"]), inputs.n_steps)
            for _, r in sub.iterrows()
        )
    linear = jitted_linearisation(system)
    args = (jnp.asarray(t0), jnp.asarray(inputs.dt))
    key = (
        repr(scenario_group(complete_row(sub.iloc[0]))),
        float(inputs.dt),
        int(inputs.n_steps),
        float(t_stop),
        int(std.size) if std is not None else 0,
    )
    # a carry past this batch's start is ignored inside the run, as the placeholder is
    prefix = inputs.prefixes.get(key)
    if prefix is None:  # one placeholder per shape (tracing it costs a field's trace)
        shape = (
            jax.tree_util.tree_structure((system, linear, std)),
            tuple(np.shape(x) for x in jax.tree_util.tree_leaves((system, linear, std))),
        )
        if shape not in _PLACEHOLDERS:
            _PLACEHOLDERS[shape] = prefix_placeholder(
                system, linear, *args, ScanRungeKutta.rk4(), jnp.asarray(t_stop), std
            )
        prefix = _PLACEHOLDERS[shape]
    res, off, pre = shared_production_run(
        system,
        M,
        linear,
        *args,
        jnp.asarray(inputs.n_steps),
        ScanRungeKutta.rk4(),
        jnp.asarray(drift_tolerance),
        jnp.asarray(t_stop),
        std,
        jnp.asarray(k),
        prefix=prefix,
    )
    inputs.prefixes.pop(key, None)
    while len(inputs.prefixes) >= MAX_CACHED_PREFIXES:  # the oldest groups' first
        inputs.prefixes.pop(next(iter(inputs.prefixes)))
    inputs.prefixes[key] = jax.tree_util.tree_map(np.asarray, pre)
    out = (
        res.peaks,
        res.status,
        res.contact_loss_time,
        res.contact_loss_vehicle_time,
        res.contact_loss_wheel,
        res.en14363,
        off,
    )
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[: len(sub)], out)


#: the groups whose earthquake-free carry a process keeps for the group's next shared batch
MAX_CACHED_PREFIXES = 16
_PLACEHOLDERS: dict = {}  # `prefix_placeholder` per shape of (system, linearisation, standard set-up)

#: shared-schedule batches: a scenario whose wheelsets strayed further than this (m) from the positions its
#: rail was evaluated at, or that drifted off the constraint, is run again on the exact path
SCHEDULE_TOLERANCE_M = 0.2
#: the smallest group run as a shared-schedule batch (smaller ones run on the exact path)
MIN_SHARED_GROUP = 2


def _simulate_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix):
    """(peaks, status, loss time, vehicle, wheel, standard peaks, schedule offsets, run again) of rows `sub`,
    numpy arrays with a leading axis over the rows (run again: 1 for a row of a shared batch run again on the
    exact path, 0 for one whose shared result stands, NaN for rows only run on the exact path).
    `"shared"`: each run of consecutive rows of one `scenario_group` with
    in shared-schedule batches of up to `batch` (a batch of fewer than `MIN_SHARED_GROUP` or a quarter of
    `batch` rows runs on the exact path instead); the other rows, and those beyond `SCHEDULE_TOLERANCE_M`
    or flagged for drift, on the exact path (sequential)."""
    if mode != "shared":
        return _exact_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix) + (
            np.full(len(sub), np.nan),
        )
    keys = [scenario_group(r) for _, r in sub.iterrows()]
    runs, start = [], 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[start]:
            runs.append(list(range(start, i)))
            start = i
    parts, exact = [], []
    size = batch or len(sub)
    # a batch costs its padded size (plus the earthquake-free member) at about a quarter of an exact run
    # per member: fewer scenarios than a quarter of the batch run faster on the exact path
    fewest = max(MIN_SHARED_GROUP, size // 4)
    for idx in runs:
        for j in range(0, len(idx), size):
            part = idx[j : j + size]
            if len(part) < fewest:
                exact += part
                continue
            parts.append(
                (
                    part,
                    _shared_rows(
                        sub.iloc[part],
                        systems[part[0]],
                        [motions[i] for i in part],
                        inputs,
                        drift_tolerance,
                        size,
                        share_prefix,
                    ),
                )
            )
    from ..coupled import STATUS_DRIFT

    out = None
    offset = np.full(len(sub), np.nan)
    again = np.full(len(sub), np.nan)
    for part, r in parts:
        out = _scatter(out, part, r, len(sub))
        offset[part] = r[6]
        bad = (r[6] > SCHEDULE_TOLERANCE_M) | ((r[1] & STATUS_DRIFT) != 0) | ~np.isfinite(r[6])
        again[part] = bad.astype(float)
        exact += [i for i, b_ in zip(part, bad) if b_]
    if exact:
        exact = sorted(exact)
        r = _exact_rows(
            sub.iloc[exact],
            [systems[i] for i in exact],
            [motions[i] for i in exact],
            inputs,
            drift_tolerance,
            batch,
            "sequential",
            share_prefix,
        )
        out = _scatter(out, exact, r, len(sub))
    # the shared batches' offsets stay on the rows run again: why they were
    return out[:6] + (offset, again)


def _scatter(out, idx, r, n):
    """Put the rows `idx` of a result tuple `r` into the full result `out` (allocated like `r` for `n`)."""
    if out is None:
        out = jax.tree_util.tree_map(lambda x: np.zeros((n,) + np.shape(x)[1:], np.asarray(x).dtype), r)
    idx = np.asarray(idx)

    def put(o, x):
        o[idx] = x
        return o

    return jax.tree_util.tree_map(put, out, r)


def _sharing(sub: pd.DataFrame, t0s, inputs: CampaignInputs, pad: int, share: bool):
    """Per scenario of a chunk (padding included): its earthquake-free steps (`quiet_steps`) and whether it
    continues the previous scenario's earthquake-free run (same group, no earlier arrival, and at least one
    earthquake-free step there)."""
    quiet, shared, prev = [], [], None
    for (_, r), t0 in zip(sub.iterrows(), t0s):
        r = complete_row(r)
        k = quiet_steps(t0, inputs.dt, float(r["arrival_time_s"]), inputs.n_steps) if share else 0
        g = scenario_group(r)
        # a carry after 0 steps holds the start's evaluation with the previous motion (which may be on at t0)
        shared.append(bool(share and prev is not None and prev[0] == g and k >= prev[1] > 0))
        quiet.append(k)
        prev = (g, k)
    for _ in range(pad):  # copies of the last scenario continue its run (nothing left before the arrival)
        quiet.append(quiet[-1])
        shared.append(bool(share and quiet[-1] > 0))
    shared[0] = False
    return np.asarray(quiet, dtype=np.int64), np.asarray(shared, dtype=bool)


def _gradient_columns(systems, M, inputs: CampaignInputs, n_good: int) -> dict:
    """KS aggregates and their gradients (forward mode, `vbi_jax.sensitivity.batch_jacobian`) per scenario:
    columns `ks_<measure>` and `d_<measure>__d_<parameter>` (per unit of the parameter; scale factors
    relative to the scenario's own values)."""
    from ..sensitivity import MEASURES, batch_jacobian, end_position, parameter_value, window_start

    sens = inputs.sensitivity
    names = tuple(sens.parameters)
    thetas = np.array([[parameter_value(nm, s) for nm in names] for s in systems])
    ends = np.array([end_position(s, inputs.t_end_fixed) for s in systems])
    k0 = np.array([window_start(s, inputs.n_steps, e) for s, e in zip(systems, ends)])
    resp, jac = batch_jacobian(
        _stack(systems),
        M,
        names,
        jnp.asarray(thetas),
        inputs.n_steps,
        jnp.asarray(k0),
        jnp.asarray(ends),
        float(sens.rho),
    )
    ks, jac = np.asarray(resp.ks)[:n_good], np.asarray(jac)[:n_good]
    out = {}
    for i, m in enumerate(MEASURES):
        out[f"ks_{m}"] = ks[:, i]
        for j, nm in enumerate(names):
            out[f"d_{m}__d_{nm}"] = jac[:, i, j]
    return out


#: The results columns of a campaign (one row per scenario; `{i}` the vehicle number 1..n from the front):
#: the paper's instantaneous measures, then the EN 14363-style ones (see docs/safety_evaluation.md).
RESULT_COLUMNS = {
    "derailment_v{i}": "the paper's derailment factor: max over the run and the vehicle's 8 wheels of the "
    "instantaneous, unfiltered |Q| / P (-)",
    "offload_v{i}": "the paper's offload factor: max of (P0 - P) / P0, instantaneous (-)",
    "car_acc_vertical_v{i}": "peak vertical car-body acceleration (m/s^2)",
    "car_acc_lateral_v{i}": "peak lateral car-body acceleration (m/s^2)",
    "min_wheel_load_kN": "smallest wheel load of the train (kN)",
    "midspan_vertical_amplitude_mm": "max - min of the midspan vertical displacement (mm)",
    "midspan_radial_amplitude_mm": "max - min of the midspan radial displacement (mm, + outward)",
    "midspan_vertical_peak_mm": "max |midspan vertical displacement| (mm)",
    "midspan_radial_peak_mm": "max |midspan radial displacement| (mm)",
    "deck_vertical_peak_mm": "max |vertical displacement| over the deck (mm)",
    "max_constraint_residual_m": "largest wheel-rail constraint residual |g_N| (m)",
    "adjacent_relative_m": "largest relative displacement of adjacent car bodies (m)",
    "contact_loss_time_s": "first time a wheel load reached 0 (s; NaN if never)",
    "contact_loss_vehicle": "the vehicle of that first loss of contact (1..n; NaN if never)",
    "contact_loss_time_s_v{i}": "first time a wheel load of vehicle i reached 0 (s; NaN if never): the vehicle "
    "counts as exceeding every wheel-load limit (see exceedance_table)",
    "schedule_offset_m": "shared-schedule batches: the largest distance between the scenario's wheelsets and "
    "the positions its rail was evaluated at (m; above SCHEDULE_TOLERANCE_M the row was "
    "run again on the exact path; NaN for rows only run on the exact path)",
    "schedule_run_again": "shared-schedule batches: 1 if the row was run again on the exact path (its offset above "
    "SCHEDULE_TOLERANCE_M, or its constraint drift above the tolerance in the shared batch), "
    "0 if its shared result stands, NaN for rows only run on the exact path",
    "yq_en14363_v{i}": "Y/Q as EN 14363 evaluates it: max over the run and the vehicle's 8 wheels of the "
    "[safety] window_m (2 m) sliding mean of |Y| / Q formed from the cutoff_hz (20 Hz) "
    "low-passed wheel forces (-)",
    "yq_en14363_max": "the train's largest yq_en14363 (-)",
    "yq_en14363_vehicle": "its vehicle (1..n)",
    "yq_en14363_wheel": "its wheel (1..8: 2 x wheelset + side - 1, wheelsets from the front, side 1 the "
    "left, 2 the right wheel)",
    "yq_en14363_time_s": "when it occurred (s; 0 = first axle on the deck)",
    "yq_en14363_position_m": "where: the wheel's track arc length at that time (m from the deck entry; the "
    "window covers the window_m behind it)",
    "offload_sliding_mean_v{i}": "max of the window_m sliding mean of the offload factor of the low-passed "
    "wheel load (our choice: EN 14363 has no running criterion for it) (-)",
    "nadal_limit": "Nadal's limit (tan g - mu) / (1 + mu tan g) of the flange angle g and mu used (-)",
    "nadal_distance_max_m": "the longest distance over which a wheel's low-passed Y/Q stayed above Nadal's limit (m)",
    "flange_climb_v{i}": "1 if a wheel of the vehicle stayed above Nadal's limit over more than "
    "flange_climb_distance_m (2 m), else 0",
    "flange_climb": "1 if any vehicle's flange_climb_v{i} is 1, else 0",
}


def _result_columns(n):
    cols = []
    for m in ("derailment", "offload", "car_acc_vertical", "car_acc_lateral"):
        cols += [f"{m}_v{i + 1}" for i in range(n)]
    cols += [
        "min_wheel_load_kN",
        "midspan_vertical_amplitude_mm",
        "midspan_radial_amplitude_mm",
        "midspan_vertical_peak_mm",
        "midspan_radial_peak_mm",
        "deck_vertical_peak_mm",
        "max_constraint_residual_m",
        "adjacent_relative_m",
        "contact_loss_time_s",
        "contact_loss_vehicle",
        "schedule_offset_m",
        "schedule_run_again",
    ]
    cols += [f"contact_loss_time_s_v{i + 1}" for i in range(n)]
    cols += [f"yq_en14363_v{i + 1}" for i in range(n)]
    cols += ["yq_en14363_max", "yq_en14363_vehicle", "yq_en14363_wheel", "yq_en14363_time_s", "yq_en14363_position_m"]
    cols += [f"offload_sliding_mean_v{i + 1}" for i in range(n)]
    cols += ["nadal_limit", "nadal_distance_max_m"] + [f"flange_climb_v{i + 1}" for i in range(n)] + ["flange_climb"]
    return cols


def _en14363_columns(sd, n) -> dict:
    """The EN 14363-style columns from batched `EN14363Peaks` (arrays (b, n, 8))."""
    out = {}
    yq = np.asarray(sd.yq)
    b = yq.shape[0]
    per = yq.max(axis=-1)
    for i in range(n):
        out[f"yq_en14363_v{i + 1}"] = per[:, i]
    flat = np.where(np.isfinite(yq), yq, -np.inf).reshape(b, -1)
    j = np.argmax(flat, axis=1)
    veh, wheel = np.unravel_index(j, yq.shape[1:])
    rows = np.arange(b)
    found = np.isfinite(flat[rows, j])
    out["yq_en14363_max"] = np.where(found, flat[rows, j], np.nan)
    out["yq_en14363_vehicle"] = np.where(found, veh + 1, np.nan)
    out["yq_en14363_wheel"] = np.where(found, wheel + 1, np.nan)
    out["yq_en14363_time_s"] = np.where(found, np.asarray(sd.yq_time)[rows, veh, wheel], np.nan)
    out["yq_en14363_position_m"] = np.where(found, np.asarray(sd.yq_position)[rows, veh, wheel], np.nan)
    off = np.asarray(sd.offload).max(axis=-1)
    climb = np.asarray(sd.flange_climb).any(axis=-1)
    for i in range(n):
        out[f"offload_sliding_mean_v{i + 1}"] = off[:, i]
    out["nadal_limit"] = np.asarray(sd.nadal_limit, dtype=float)
    out["nadal_distance_max_m"] = np.asarray(sd.nadal_distance).max(axis=(-1, -2))
    for i in range(n):
        out[f"flange_climb_v{i + 1}"] = climb[:, i].astype(float)
    out["flange_climb"] = climb.any(axis=-1).astype(float)
    return out


def _peaks_columns(pk, n) -> dict:
    out = {}
    for m, v in (
        ("derailment", pk.derailment.max(axis=-1)),
        ("offload", pk.offload.max(axis=-1)),
        ("car_acc_vertical", pk.car_acc_vertical),
        ("car_acc_lateral", pk.car_acc_lateral),
    ):
        for i in range(n):
            out[f"{m}_v{i + 1}"] = v[:, i]
    out["min_wheel_load_kN"] = pk.min_wheel_load.min(axis=(-1, -2)) / 1e3
    out["midspan_vertical_amplitude_mm"] = 1e3 * (pk.midspan_vertical_max - pk.midspan_vertical_min)
    out["midspan_radial_amplitude_mm"] = 1e3 * (pk.midspan_radial_max - pk.midspan_radial_min)
    out["midspan_vertical_peak_mm"] = 1e3 * np.maximum(np.abs(pk.midspan_vertical_max), np.abs(pk.midspan_vertical_min))
    out["midspan_radial_peak_mm"] = 1e3 * np.maximum(np.abs(pk.midspan_radial_max), np.abs(pk.midspan_radial_min))
    out["deck_vertical_peak_mm"] = 1e3 * pk.deck_vertical
    out["max_constraint_residual_m"] = pk.max_gap
    out["adjacent_relative_m"] = pk.adjacent_relative
    return out


# ------------------------------------------------------------------------------------------ the campaign


def _dask_chunk(rows, cfg, dt, n_steps, drift_tolerance, batch, en14363_size=1, mode=None, share_prefix=True):
    """A chunk on a worker (Dask or `worker_pool`): its own set-up (cached per worker process), the
    campaign's step (and ring buffer of the standard's sliding mean). A Dask cluster's workers are its own
    processes, not pinned here: on a CPU give them one thread each (`--nthreads 1`, one worker per core) and
    `OPENBLAS_NUM_THREADS=1` (see `worker_pool` for why)."""
    cfg = as_config(cfg)
    key = repr(cfg) + repr(sorted(cfg.tables.items()))
    inp = _WORKER_CACHE.get(key)
    if inp is None:
        inp = _WORKER_CACHE[key] = (prepare(cfg, rows), InputCache())
    inp[0].dt, inp[0].n_steps, inp[0].en14363_size = dt, n_steps, en14363_size
    return run_chunk(
        rows, inp[0], drift_tolerance=drift_tolerance, caches=inp[1], batch=batch, mode=mode, share_prefix=share_prefix
    )


_WORKER_CACHE: dict = {}

#: XLA flags of a worker process: no Eigen intra-op threads (one process per core instead, each pinned to
#: its core: `pin_to_one_cpu`, which is what sizes XLA's own pool; the pool's batched LAPACK calls can also
#: wait for each other on small machines), and LLVM's -O2 for the generated code instead of XLA's default
#: -O3: the paper's production run 1.06x faster, shared-schedule batches 1.07x, the same results to 2e-11
#: (one program compiled both ways in one process, `benchmarks/xla_options.py`)
WORKER_XLA_FLAGS = "--xla_cpu_multi_thread_eigen=false --xla_backend_optimization_level=2"


def worker_xla_flags(existing: str = "") -> str:
    """`existing` XLA_FLAGS with the single-threaded flags of `WORKER_XLA_FLAGS` added where not set
    (`vbi_jax._jaxconfig.merge_xla_flags`: a token that is not a `--flag` is dropped with a warning)."""
    from .._jaxconfig import merge_xla_flags

    return merge_xla_flags(existing, WORKER_XLA_FLAGS)


def _worker_init(env: dict, cache_dir: str | None, parent: int | None = None, slots=None):
    import signal

    os.environ.update(env)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle (it stops the workers)
    if parent is not None:  # a worker whose parent was killed (SIGKILL: no clean shutdown) exits
        import threading

        def watch():
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="vbi-jax-parent-watch").start()
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    if slots is not None:  # a CPU worker: a core of its own (`pin_to_one_cpu`), the next in turn
        from .._jaxconfig import pin_to_one_cpu

        with slots.get_lock():
            slot = slots.value
            slots.value += 1
        pin_to_one_cpu(slot)


def default_workers() -> int:
    """Worker processes of a campaign by default: the cores this process may use on a CPU, 1 on an
    accelerator (its batches are vmapped)."""
    if jax.default_backend() != "cpu":
        return 1
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:
        return max(os.cpu_count() or 1, 1)


def worker_pool(n: int, pin: bool = True):
    """A pool of `n` spawned processes that run campaign chunks with single-threaded XLA on the CPU (the
    accelerators keep their defaults), sharing this process's persistent compilation cache. On the CPU
    each worker runs on a core of its own with one BLAS thread (`pin`: `vbi_jax._jaxconfig.pin_to_one_cpu`,
    in turn over the cores this process may use; `pin=False` leaves the threads as XLA and OpenBLAS make
    them, which on a small machine makes the workers spin against each other)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    cpu = jax.default_backend() == "cpu"
    env = {"XLA_FLAGS": worker_xla_flags(os.environ.get("XLA_FLAGS", ""))} if cpu else {}
    ctx = mp.get_context("spawn")
    # set by the initializer, before the worker's first computation creates its XLA client (which reads it)
    pool = cf.ProcessPoolExecutor(
        max_workers=int(n),
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(env, jax.config.jax_compilation_cache_dir, os.getpid(), ctx.Value("i", 0) if cpu and pin else None),
    )
    return pool


def _log_timing(out, chunk, n, wall):
    """Wall time per chunk (the first includes compilation), appended to DIR/timing.jsonl (not part of the
    results table, which must not depend on the machine)."""
    import json

    with open(Path(out) / "timing.jsonl", "a") as f:
        f.write(
            json.dumps({"chunk": int(chunk), "n_scenarios": int(n), "wall_s": float(wall), "rss_mib": _rss_mib()})
            + "\n"
        )


def _rss_mib() -> float:
    """Resident memory of this process now (MiB; NaN where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * (os.sysconf("SC_PAGE_SIZE") / 2**20)
    except (OSError, ValueError):
        return float("nan")


def _shape_key(cfg, batch, mode, workers) -> tuple[str, str]:
    """Keys of the set-up and of the first chunk (compilation) for the times kept by `Stage`: what sets
    their cost (the model; and its run's shapes and how chunks run)."""
    import hashlib

    def h(x):
        return hashlib.sha1(repr(x).encode()).hexdigest()[:12]

    model = (cfg.model, cfg.ground)
    return h(model), h((model, cfg.run, cfg.sensitivity, cfg.safety, batch, mode or cfg.campaign.mode, workers))


class _Progress:
    """The campaign's progress: until the first chunk is back, a `Stage` ("compiling the run program and
    running the first chunk", with the time left from the last such wait on this machine); then a bar over
    the scenarios whose time left comes from the chunks after the first (compilation left out)."""

    def __init__(self, enabled: bool, total: int, key: str, first: int):
        self.enabled, self.total, self.done = enabled, total, 0
        self.stage = Stage(f"first chunk: compiling the run program, then {first} scenarios", key=key, enabled=enabled)
        self.bar = None

    def __enter__(self):
        self.stage.__enter__()
        return self

    def update(self, n: int):
        self.done += n
        if self.bar is None and self.stage is not None:
            self.stage.__exit__(None, None, None)
            self.stage = None
            if self.enabled and self.done < self.total:
                from tqdm.auto import tqdm

                # `initial`: the rate (and the time left) counts the scenarios after the first chunk only
                self.bar = tqdm(
                    total=self.total,
                    initial=self.done,
                    unit="scenario",
                    desc="campaign",
                    smoothing=0.1,
                    dynamic_ncols=True,
                )
            return
        if self.bar is not None:
            self.bar.update(n)

    def __exit__(self, exc_type, exc, tb):
        if self.stage is not None:
            self.stage.__exit__(exc_type, exc, tb)
        if self.bar is not None:
            self.bar.close()
        return False


def run_campaign(
    cfg,
    out,
    *,
    batch: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    drift_tolerance: float = 1e-5,
    max_chunks: int | None = None,
    workers: int = 1,
    mode: str | None = None,
    share_prefix: bool = True,
) -> pd.DataFrame:
    """Run (or resume) the campaign `cfg` (a `CampaignConfig`, or its tables) into the folder `out`: scenarios
    validated before any compute,
    chunks of `batch` (default `campaign.batch`, else `default_batch`) run and written one by one (atomically) under
    `out/results/`, finished chunks skipped. The scenarios are stored and chunked in the order of
    `order_for_sharing` (grouped by system, by arrival time within a group).

    Execution: `workers` = 1 runs the chunks in this process; `workers` > 1 in that many spawned worker
    processes, each with single-threaded XLA (`worker_xla_flags`: on a CPU one such process per core beats
    XLA's intra-op threads and wide batches) and the persistent compilation cache of this process;
    `scheduler`: a Dask distributed scheduler address instead (each Dask worker runs whole chunks).
    Results are written here as they arrive. `mode`, `share_prefix`: as `run_chunk` (default: sequential
    chunks with shared earthquake-free runs on CPUs, vmapped batches on accelerators). `max_chunks`: stop
    after that many new chunks (for tests and partial runs). Returns the results table (finished chunks,
    sorted by scenario_id)."""
    workers = int(workers)
    if workers < 1:
        raise VbiInputError(f"expected workers >= 1, got {workers}", field="workers")
    if mode is not None and mode not in MODES:
        raise VbiInputError(f"expected mode in {MODES}, got {mode!r}", field="mode")
    cfg = as_config(cfg)
    scen = order_for_sharing(campaign_scenarios(cfg))
    store = CampaignStore(out)
    batch = batch or cfg.campaign.batch
    if batch is None:  # a campaign that is resumed or grown keeps its chunks
        batch = (
            store.chunk_size
            if store.config_path.is_file()
            else default_batch(mode or cfg.campaign.mode or default_mode(), len(scen), workers)
        )
    batch = int(batch)
    if batch < 1:
        raise VbiInputError(f"expected --batch >= 1, got {batch}", field="batch")
    # validate before compute: unknown record names and bad values are reported per row; a campaign in
    # which no row can run is an error
    probs = scenario_problems(scen, records=set(available_records(cfg)) | {SYNTHETIC})
    if len(scen) and all(p for p in probs):
        raise VbiInputError(f"no scenario can run; first problem: {probs.iloc[0]}", field="scenarios")
    public = cfg.public()
    shape = _shape_key(cfg, batch, mode, workers if not scheduler else 0)
    setup = Stage("set-up: bridge FE model, modes, train and track", key=f"campaign-setup:{shape[0]}", enabled=progress)

    # a new campaign is set up (system, records, step) before its folder is written: a set-up error
    # leaves nothing behind that a corrected run would refuse as "a different campaign"
    inputs = None
    if not store.config_path.is_file():
        with setup:
            inputs = prepare(cfg, scen)
        check_arrivals(cfg, scen, inputs)
    from ._grow import grow_campaign  # only n of a nested sample grew: the finished rows kept, the new appended

    scen = grow_campaign(store, public, scen, batch)
    store.initialise(public, scen, batch)
    pending = store.pending()
    if max_chunks is not None:
        pending = pending[:max_chunks]
    if not pending:
        return store.results()
    if inputs is None:
        with setup:
            inputs = prepare(cfg, scen)
    n_todo = sum(len(store.chunk(i)) for i in pending)
    progress_ = _Progress(progress, n_todo, f"campaign-first-chunk:{shape[1]}", len(store.chunk(pending[0])))
    if scheduler:
        from distributed import Client, as_completed

        client = Client(scheduler)
        futs = {
            client.submit(
                _dask_chunk,
                store.chunk(i),
                cfg,
                inputs.dt,
                inputs.n_steps,
                drift_tolerance,
                batch,
                inputs.en14363_size,
                mode,
                share_prefix,
                pure=False,
            ): i
            for i in pending
        }
        with progress_:
            for fut in as_completed(futs):
                df = fut.result()
                store.write_chunk(futs[fut], df)
                progress_.update(len(df))
        client.close()
    elif workers > 1:
        import concurrent.futures as cf

        with worker_pool(min(workers, len(pending))) as pool:
            tics = {}
            futs = {}
            for i in pending:
                futs[
                    pool.submit(
                        _dask_chunk,
                        store.chunk(i),
                        cfg,
                        inputs.dt,
                        inputs.n_steps,
                        drift_tolerance,
                        batch,
                        inputs.en14363_size,
                        mode,
                        share_prefix,
                    )
                ] = i
                tics[i] = time.perf_counter()
            try:
                with progress_:
                    for fut in cf.as_completed(futs):
                        df = fut.result()
                        store.write_chunk(futs[fut], df)
                        _log_timing(out, futs[fut], len(df), time.perf_counter() - tics[futs[fut]])
                        progress_.update(len(df))
            except KeyboardInterrupt:  # Ctrl-C: stop the workers now (they ignore it), keep the finished chunks
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    else:
        caches = InputCache()
        with progress_:
            for i in pending:
                tc = time.perf_counter()
                df = run_chunk(
                    store.chunk(i),
                    inputs,
                    drift_tolerance=drift_tolerance,
                    caches=caches,
                    batch=batch,
                    mode=mode,
                    share_prefix=share_prefix,
                )
                store.write_chunk(i, df)
                _log_timing(out, i, len(df), time.perf_counter() - tc)
                progress_.update(len(df))
    return store.results()
