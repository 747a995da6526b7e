"""A campaign chunk: the set-up every chunk shares (`prepare` -> `CampaignInputs`), the chunk's rows run by the
batch programs (`_programs`) on the exact path or in shared-schedule batches, and its results rows
(`run_chunk`).

A chunk of `batch` scenarios becomes one stacked `CoupledSystem` (speed, irregularity, bridge damping,
suspension damping per scenario) and one stacked `GroundMotion` (records resampled to the campaign's dt, cut
to its duration, zero-padded to one length), run by one compiled program (`cpu_options` on the CPU): the
shapes are fixed for the whole campaign (`dt` and the step count from the slowest scenario). Vmapped batches
are sharded over the local devices. A group's shared-schedule batches continue its earthquake-free run from
one batch to the next through a `PrefixCache` that the process running the chunks owns.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._errors import VbiInputError
from .._status import Status, status_text
from .._traces import cached_call, cached_compile, cpu_options
from ..coupled import PeakWindow, SimulationResult, StepGrid, default_time_step, jitted_linearisation
from ..coupled import linearisation_placeholder, run_en14363_setup, step_count
from ..integrate import ScanRungeKutta
from ..internal import prefix_placeholder, quiet_steps, shared_production_run
from ..metrics import EN14363Evaluation
from ..scenario import scenario_problems
from ..scenario import (
    MODES,
    SYNTHETIC,
    InputCache,
    ScenarioSetup,
    SensitivityOptions,
    complete_row,
    scenario_inputs,
    scenario_setup,
)
from ._columns import en14363_columns, gradient_columns, peaks_columns, result_columns, window_columns
from ._config import as_config
from ._plan import CHUNK_PROGRAMS, default_mode, scenario_group, schedule_misfit, shared_batches
from ._programs import _run_batch, _run_sequential, _shard, _stack, _summary

#: the groups whose earthquake-free carry a `PrefixCache` keeps for the group's next shared batch
MAX_CACHED_PREFIXES = 16


@dataclasses.dataclass(frozen=True, kw_only=True)
class CampaignInputs(ScenarioSetup):
    """What a campaign holds fixed: a scenario's set-up (`vbi_jax.scenario.ScenarioSetup`: base system,
    records, motion grid), the step `dt` (s) and step count `n_steps`, the fixed end time `t_end_fixed` (s;
    None: each scenario's passage), the gradient columns' `sensitivity` options (None: none), the `[safety]`
    evaluation `en14363` (None: its defaults) and its sliding mean's ring buffer `en14363_size` (samples: the
    slowest scenario's window), how chunks run (`mode`, the `[campaign]` mode; None: `default_mode` of the
    backend) and over which part of a run each vehicle's peaks count (`peak_window`, `[run] peak_window` and
    `settling_distance`). Built by `prepare`; another step is `dataclasses.replace(inputs, dt=..., ...)`."""

    dt: float
    n_steps: int
    t_end_fixed: float | None = None
    sensitivity: SensitivityOptions | None = None
    en14363: EN14363Evaluation | None = None
    en14363_size: int = 1
    mode: str | None = None
    peak_window: PeakWindow = PeakWindow()


class PrefixCache:
    """The earthquake-free runs that a process continues from one shared-schedule batch of a group to the next.

    A group's batch (`"shared"` mode) starts from the group's earthquake-free carry at its earliest arrival;
    the carry it reaches there is kept here (by group, step, step count, end time and ring-buffer size) for
    the group's next batch in this process: chunks come in arrival order, so each process integrates its
    groups' earthquake-free runs once, not once a chunk. A carry past a batch's start is ignored inside the
    run. Owned by whoever runs the chunks (a worker process, `run_worker_chunk`; the in-process executor of
    `run_campaign`); up to `max_groups` groups, the oldest dropped first. It also keeps the placeholder carry
    a group's first batch starts from, one per shape of (system, linearisation, standard set-up)
    (`vbi_jax.internal.prefix_placeholder`: tracing it costs a field's trace).

    Arguments:
        max_groups: the groups whose carry is kept.
    """

    def __init__(self, max_groups: int = MAX_CACHED_PREFIXES):
        self.max_groups = int(max_groups)
        self.carries: dict = {}  # key -> the group's earthquake-free carry (NumPy), oldest first
        self.placeholders: dict = {}  # shape -> placeholder carry

    def carry(self, key: tuple):
        """The carry kept for a group.

        Arguments:
            key: the group's key (its `scenario_group`, step, step count, end time and ring-buffer size).

        Returns:
            The carry (a `RunCarry` of NumPy arrays), or None.
        """
        return self.carries.get(key)

    def keep(self, key: tuple, carry) -> None:
        """Keep a group's carry as the newest, dropping the oldest groups beyond `max_groups`.

        Arguments:
            key: the group's key (as `carry`).
            carry: its earthquake-free carry (NumPy arrays).
        """
        self.carries.pop(key, None)
        while len(self.carries) >= self.max_groups:
            self.carries.pop(next(iter(self.carries)))
        self.carries[key] = carry

    def placeholder(self, shape: tuple, build):
        """The placeholder carry of a shape, built the first time it is asked for.

        Arguments:
            shape: the tree structure and leaf shapes of (system, linearisation, standard set-up).
            build: a function of no arguments that gives the placeholder.

        Returns:
            The placeholder carry.
        """
        if shape not in self.placeholders:
            self.placeholders[shape] = build()
        return self.placeholders[shape]


class ChunkSimulation(eqx.Module):
    """The simulated rows of a chunk (NumPy arrays with a leading axis over the rows): their `result` (a
    `vbi_jax.coupled.SimulationResult` without final states: peaks, status bits, contact losses, EN 14363
    peaks), and of shared-schedule batches the `schedule_offset` (m: the largest distance between a row's
    wheelsets and the positions its rail was evaluated at) and `run_again` (1 for a row run again on the exact
    path, 0 for one whose shared result stands); both NaN for rows only run on the exact path."""

    result: SimulationResult
    schedule_offset: np.ndarray
    run_again: np.ndarray


def _simulation(res, n: int, schedule_offset=None, run_again=None) -> ChunkSimulation:
    """A `ChunkSimulation` of the first `n` rows of a batch program's `SimulationResult` `res` (leading axis
    over the scenarios, no final states); offsets and run-again flags NaN unless given."""
    return ChunkSimulation(
        result=jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], res),
        schedule_offset=np.full(n, np.nan) if schedule_offset is None else schedule_offset,
        run_again=np.full(n, np.nan) if run_again is None else run_again,
    )


def en14363_evaluation(cfg=None) -> EN14363Evaluation:
    """The EN 14363-style evaluation of a campaign.

    Arguments:
        cfg: a `CampaignConfig` (or its tables), or None.

    Returns:
        The `vbi_jax.metrics.EN14363Evaluation` of its `[safety]` section (the defaults for None or without
        one).
    """
    return EN14363Evaluation() if cfg is None else as_config(cfg).evaluation()


def prepare(cfg, scenarios: pd.DataFrame) -> CampaignInputs:
    """The set-up shared by every chunk of a campaign (NumPy, once).

    Arguments:
        cfg: the `CampaignConfig` (or its tables).
        scenarios: its scenario table (the slowest speed fixes the step and the step count; the records
            named are checked).

    Returns:
        The `CampaignInputs`: the scenarios' set-up (`vbi_jax.scenario.scenario_setup`: base system,
        records), the step (`[run] dt`, else the production default at the slowest speed), the step count
        to the slowest scenario's end (or `[run] t_end`), the `[safety]` evaluation with one ring-buffer
        size for the campaign, the `[sensitivity]` options and the `[campaign]` mode.
    """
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
    n_steps = step_count(float(slow.start_time()), t_end, dt)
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
        peak_window=PeakWindow(cfg.run.peak_window, float(cfg.run.settling_distance)),
    )


def run_chunk(
    rows: pd.DataFrame,
    inputs: CampaignInputs,
    *,
    drift_tolerance: float = 1e-5,
    caches: InputCache | None = None,
    batch: int | None = None,
    mode: str | None = None,
    share_prefix: bool = True,
    prefixes: PrefixCache | None = None,
    defer_reruns: bool = False,
) -> pd.DataFrame:
    """Run one chunk of scenarios and give its results rows.

    Rows with input problems are not simulated: their `status` carries `Status.INPUT` and the reason.

    Arguments:
        rows: the chunk's scenarios (a slice of the scenario table, in the campaign's order).
        inputs: the campaign's set-up (`prepare`).
        drift_tolerance: the constraint residual |g_N| (m) above which a run is flagged `Status.DRIFT`.
        caches: tracks and records reused between chunks (`vbi_jax.scenario.InputCache`; None: a fresh one).
        batch: pad the chunk to this many scenarios (the compiled shape).
        mode: `"sequential"` (the exact path, one scenario after the other in one program), `"vmap"` (the
            exact path, one vmapped batch; the accelerators' default) or `"shared"` (the CPU default: each
            group's scenarios in shared-schedule batches; the rest, and the scenarios the schedule does not
            fit, `SCHEDULE_TOLERANCE_M` or constraint drift, on the exact path one after the other). None:
            `inputs.mode` (the configuration's `[campaign] mode`), else `default_mode` of the backend.
        share_prefix: consecutive scenarios of one `scenario_group` continue one earthquake-free run up to
            each one's arrival (`quiet_steps`) instead of integrating it again (sequential: the same results
            to rounding; shared: each batch starts at its earliest arrival).
        prefixes: the earthquake-free carries of shared batches kept from earlier chunks in this process
            (`PrefixCache`; None: a fresh one).
        defer_reruns: `"shared"` mode: leave the rows the schedule does not fit with their shared results
            (`schedule_run_again` 1) for the caller to run again on the exact path (`run_chunk` of those rows
            in `"sequential"` mode, the program the chunk would run them on), so that another worker can
            take them; their offsets and flags are the chunk's.

    Returns:
        The rows with their results columns (`RESULT_COLUMNS`, and the gradient columns of a
        `[sensitivity]` section), `status` and `status_text`, one per scenario, in the same order.
    """
    caches = caches if caches is not None else InputCache()
    prefixes = prefixes if prefixes is not None else PrefixCache()
    mode = mode or inputs.mode or default_mode(jax.default_backend())
    if mode not in MODES:
        raise VbiInputError(f"expected mode in {MODES}, got {mode!r}", field="mode")
    problems = _row_problems(rows, inputs)
    good = [i for i, p in enumerate(problems) if not p]
    n = inputs.system.n_vehicles
    out = rows.reset_index(drop=True).copy()
    cols = result_columns(n)
    res = {c: np.full(len(rows), np.nan) for c in cols}
    status = np.full(len(rows), int(Status.INPUT), dtype=np.int64)
    text = [f"input: {p}" if p else "" for p in problems]
    if good:
        sub = rows.iloc[good]
        pairs = [scenario_inputs(r, inputs, caches) for _, r in sub.iterrows()]
        systems, motions = [p.system for p in pairs], [p.motion for p in pairs]
        sim = _simulate_rows(
            sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix, prefixes, defer_reruns
        )
        res["schedule_offset_m"][good] = sim.schedule_offset
        res["schedule_run_again"][good] = sim.run_again
        rowsres = peaks_columns(sim.result.peaks, n)
        rowsres.update(en14363_columns(sim.result.en14363, n))
        rowsres.update(window_columns(systems, inputs.peak_window, inputs.t_end_fixed))
        if inputs.sensitivity:
            pad = [motions[-1]] * (max(batch or 0, len(motions)) - len(motions))  # the campaign's compiled shape
            rowsres.update(
                gradient_columns(systems + [systems[-1]] * len(pad), _stack(motions + pad), inputs, len(good))
            )
            for c in rowsres:
                res.setdefault(c, np.full(len(rows), np.nan))
        for c, v in rowsres.items():
            res[c][good] = v
        lt = sim.result.contact_loss_time
        res["contact_loss_time_s"][good] = lt
        lvt = np.asarray(sim.result.contact_loss_vehicle_time, dtype=float).reshape(len(good), n)
        lv = np.argmin(lvt, axis=1)  # the first to lose contact (the lowest number at a tie, as in the run)
        res["contact_loss_vehicle"][good] = np.where(np.isfinite(lt), lv + 1, np.nan)
        for i in range(n):
            res[f"contact_loss_time_s_v{i + 1}"][good] = np.where(np.isfinite(lvt[:, i]), lvt[:, i], np.nan)
        st = sim.result.status
        if inputs.sensitivity:
            grads = np.column_stack([rowsres[c] for c in rowsres if c.startswith("d_")])
            st = st | np.where(np.all(np.isfinite(grads), axis=1), 0, int(Status.GRADIENT))
        for j, i in enumerate(good):
            status[i] = int(st[j])
            text[i] = (
                status_text(int(st[j]))
                if not st[j] & Status.GRADIENT
                else "; ".join(
                    x for x in (status_text(int(st[j]) & ~int(Status.GRADIENT)), Status.GRADIENT.message) if x != "ok"
                )
            )
    names = list(cols) + [c for c in res if c not in cols]
    new = pd.DataFrame({**{c: res[c] for c in names}, "status": status, "status_text": text}, index=out.index)
    # one concatenation (a column at a time fragments the frame); result columns replace any of the input's
    return pd.concat([out.drop(columns=[c for c in new.columns if c in out.columns]), new], axis=1)


def _row_problems(rows: pd.DataFrame, inputs: CampaignInputs) -> list[str]:
    """Per row, why it cannot run ("" if it can): `scenario_problems`, or its record's reading error."""
    problems = scenario_problems(rows, records=set(inputs.records) | {SYNTHETIC})
    bad = inputs.bad_records or {}
    return [p or bad.get(str(r), "") for p, r in zip(problems, rows["record"])]


def compile_chunk_program(
    rows: pd.DataFrame,
    inputs: CampaignInputs,
    program: str,
    *,
    drift_tolerance: float = 1e-5,
    caches: InputCache | None = None,
    batch: int | None = None,
    mode: str | None = None,
    share_prefix: bool = True,
    prefixes: PrefixCache | None = None,
) -> bool:
    """Compile one of the programs that `run_chunk` runs for `rows`, without running it.

    With JAX's persistent compilation cache set, the program is written there, so that every process of
    the campaign loads it instead of compiling it again: the same arguments as `run_chunk` build the same
    program (the campaign's shapes are fixed: chunks padded to `batch`).

    Arguments:
        rows: a chunk's scenarios.
        inputs: the campaign's set-up (`prepare`).
        program: one of `CHUNK_PROGRAMS[mode]`: `"shared"` (the shared-schedule batch of the first group
            large enough for one) or `"exact"` (the exact path: in `"shared"` mode the sequential one that
            the rows the schedule does not fit run again on).
        drift_tolerance, caches, batch, mode, share_prefix, prefixes: as `run_chunk`.

    Returns:
        Whether `rows` run that program (False: no row can run, or no group large enough for a shared
        batch); then nothing was compiled.
    """
    caches = caches if caches is not None else InputCache()
    prefixes = prefixes if prefixes is not None else PrefixCache()
    mode = mode or inputs.mode or default_mode(jax.default_backend())
    if program not in CHUNK_PROGRAMS.get(mode, ()):
        raise VbiInputError(f"expected program in {CHUNK_PROGRAMS.get(mode)}, got {program!r}", field="program")
    good = [i for i, p in enumerate(_row_problems(rows, inputs)) if not p]
    if not good:
        return False
    sub = rows.iloc[good]
    pairs = [scenario_inputs(r, inputs, caches) for _, r in sub.iterrows()]
    systems, motions = [p.system for p in pairs], [p.motion for p in pairs]
    if program == "shared":
        plan = shared_batches(sub, batch)
        if not plan.batches:
            return False
        part = list(plan.batches[0])
        system, members = systems[part[0]], [motions[i] for i in part]
        # from the linearisation's shapes: another task computes it meanwhile (the steady-curving check's)
        lin = linearisation_placeholder(system)
        args, kwargs, _ = _shared_call(
            sub.iloc[part], system, members, inputs, drift_tolerance, plan.size, share_prefix, prefixes, lin
        )
        cached_compile("shared_production_run", shared_production_run, *args, compiler_options=cpu_options(), **kwargs)
        return True
    exact_mode = "sequential" if mode == "shared" else mode
    run, args = _exact_call(sub, systems, motions, inputs, drift_tolerance, batch, exact_mode, share_prefix)
    if run is _run_sequential:
        cached_compile("run_sequential", run, *args, compiler_options=cpu_options())
    else:
        run.lower(*args).compile()
    return True


def _simulate_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix, prefixes, defer=False):
    """The `ChunkSimulation` of rows `sub` (their systems and motions). `"shared"`: the `shared_batches` of
    the rows in shared-schedule batches of the campaign's size; the rows of groups too small for a batch,
    and those the schedule does not fit (`schedule_misfit`, unless `defer`), on the exact path (sequential)."""
    if mode != "shared":
        return _exact_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix)
    plan = shared_batches(sub, batch)
    out = None
    offset = np.full(len(sub), np.nan)
    again = np.full(len(sub), np.nan)
    exact = list(plan.exact)
    for part in plan.batches:
        part = list(part)
        r = _shared_rows(
            sub.iloc[part],
            systems[part[0]],
            [motions[i] for i in part],
            inputs,
            drift_tolerance,
            plan.size,
            share_prefix,
            prefixes,
        )
        out = _scatter(out, part, r, len(sub))
        offset[part] = r.schedule_offset
        again[part] = r.run_again
        if not defer:
            exact += [i for i, b_ in zip(part, r.run_again) if b_]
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
    return dataclasses.replace(out, schedule_offset=offset, run_again=again)


def _scatter(out, idx, r, n):
    """Put the rows `idx` of a result `r` into the full result `out` (allocated like `r` for `n`)."""
    if out is None:
        out = jax.tree_util.tree_map(lambda x: np.zeros((n,) + np.shape(x)[1:], np.asarray(x).dtype), r)
    idx = np.asarray(idx)

    def put(o, x):
        o[idx] = x
        return o

    return jax.tree_util.tree_map(put, out, r)


def _exact_rows(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix) -> ChunkSimulation:
    """The exact production path over rows `sub` (their systems and motions): one vmapped batch (`"vmap"`)
    or one scenario after the other with shared earthquake-free runs (otherwise), padded to `batch`."""
    program, args = _exact_call(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix)
    if program is _run_sequential:  # one device: its trace kept across processes (vmapped batches may be sharded)
        return _simulation(cached_call("run_sequential", program, *args, compiler_options=cpu_options()), len(sub))
    return _simulation(program(*args), len(sub))


def _exact_call(sub, systems, motions, inputs, drift_tolerance, batch, mode, share_prefix):
    """The program of `_exact_rows` and its arguments: (`_run_batch` or `_run_sequential`, args)."""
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
    S, M = _shard(_stack(systems, "exact systems"), n_dev), _shard(_stack(motions), n_dev)
    D = _shard(_stack(stds), n_dev)
    L = _shard(_stack(_linearisations(sub, systems), "exact linearisations"), n_dev)
    if mode == "vmap":
        return _run_batch, (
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
            inputs.peak_window,
        )
    quiet, shared = _sharing(sub, t0s, inputs, pad, share_prefix)
    return _run_sequential, (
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
        inputs.peak_window,
    )


def _linearisations(sub: pd.DataFrame, systems) -> list:
    """The vehicle linearisation of each of `systems` (the rows `sub`, then copies of the last as padding):
    `jitted_linearisation`, the program that the shared-schedule batches and single runs use, once per
    `scenario_group` (identical systems), each call unbatched (jaxlib's CPU LAPACK kernels split a batched
    call over the intra-op thread pool, where two concurrent ones can wait for each other on a small
    machine)."""
    keys = [repr(scenario_group(complete_row(r))) for _, r in sub.iterrows()]
    keys += [keys[-1]] * (len(systems) - len(keys))
    done: dict = {}
    for k, system in zip(keys, systems):
        if k not in done:
            done[k] = jitted_linearisation(system)
    return [done[k] for k in keys]


def _shared_rows(sub, system, motions, inputs, drift_tolerance, batch, share_prefix, prefixes) -> ChunkSimulation:
    """One group's rows `sub` (sorted by arrival) as one shared-schedule batch padded to `batch` members
    (`vbi_jax.coupled.simulate_shared`), started from the group's earthquake-free run at the earliest arrival.
    That run continues the one an earlier batch of the group left in `prefixes` (a `PrefixCache`). The rows'
    `run_again`: whether the schedule does not fit them (`schedule_misfit`)."""
    args, kwargs, key = _shared_call(sub, system, motions, inputs, drift_tolerance, batch, share_prefix, prefixes)
    res, off, pre = cached_call(
        "shared_production_run", shared_production_run, *args, compiler_options=cpu_options(), **kwargs
    )
    prefixes.keep(key, jax.tree_util.tree_map(np.asarray, pre))
    offset = np.asarray(off)[: len(sub)]
    sim = _simulation(_summary(res), len(sub), schedule_offset=offset)
    return dataclasses.replace(sim, run_again=schedule_misfit(offset, sim.result.status).astype(float))


def _shared_call(sub, system, motions, inputs, drift_tolerance, batch, share_prefix, prefixes, linear=None):
    """The arguments of `_shared_rows`' `shared_production_run`: (args, kwargs, the group's `PrefixCache`
    key); `linear` the group's linearisation (None: `jitted_linearisation`)."""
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
    linear = jitted_linearisation(system) if linear is None else linear
    grid = StepGrid(jnp.asarray(t0), jnp.asarray(inputs.dt), jnp.asarray(inputs.n_steps))
    solver = ScanRungeKutta.rk4()
    watch = {
        "t_stop": jnp.asarray(t_stop),
        "drift_tolerance": jnp.asarray(drift_tolerance),
        "en14363": std,
        "window": inputs.peak_window,
    }
    key = (
        repr(scenario_group(complete_row(sub.iloc[0]))),
        float(inputs.dt),
        int(inputs.n_steps),
        float(t_stop),
        int(std.size) if std is not None else 0,
        inputs.peak_window,
    )
    # a carry past this batch's start is ignored inside the run, as the placeholder is
    prefix = prefixes.carry(key)
    if prefix is None:
        shape = (
            jax.tree_util.tree_structure((system, linear, std)),
            tuple(np.shape(x) for x in jax.tree_util.tree_leaves((system, linear, std))),
        )
        prefix = prefixes.placeholder(
            shape,
            lambda: prefix_placeholder(system, linear, grid, solver, **watch),
        )
    return (system, M, linear, grid, solver), {"k_start": jnp.asarray(k), "prefix": prefix, **watch}, key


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
