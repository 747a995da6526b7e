"""Running a campaign into its folder (`run_campaign`): scenarios validated before any compute, the chunks run
by one of three executors (this process, a pool of worker processes, a Dask cluster), each finished chunk
written atomically to the `CampaignStore` as it arrives (a rerun resumes), with the progress shown, each
chunk's wall time appended to DIR/timing.jsonl and the call's throughput (wall clock from its start) written
to DIR/throughput.json.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import pickle
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from .._errors import VbiInputError
from .._progress import Stage, last_time, record_time
from .._traces import source_fingerprint
from ..scenario import MODES, SYNTHETIC, InputCache, write_case_record
from ._chunks import CampaignInputs, PrefixCache, prepare, run_chunk
from ._config import CampaignConfig, as_config
from ._grow import grow_campaign
from ._passage import passage_window_text
from ._plan import available_records, campaign_scenarios, check_arrivals, default_batch, default_mode
from ._plan import CHUNK_PROGRAMS, ahead_programs, check_scenario_speeds, order_for_sharing, scenario_speeds
from ..scenario import scenario_problems
from ._store import CampaignStore
from ._throughput import CampaignBar, CampaignClock, write_throughput
from .._pool import close_pool, started_pool
from ._workers import compile_worker_program, load_worker_programs, run_worker_chunk, steady_curving_table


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
    pool: cf.ProcessPoolExecutor | None = None,
    started: float | None = None,
) -> pd.DataFrame:
    """Run (or resume) a campaign into a folder.

    The scenarios are validated before any compute, stored and chunked in the order of `order_for_sharing`
    (grouped by system, by arrival time within a group); each chunk is written (atomically) under
    `out/results/` as it finishes, and finished chunks are skipped; a chunk with a scenario refused for its
    inputs (an unreadable record, say) is run again, so a rerun after the inputs are fixed computes it. A rerun
    with a larger `[scenarios] n` of a Monte Carlo sample keeps the finished scenarios and runs only the new
    ones.

    Arguments:
        cfg: the `CampaignConfig` (or its tables).
        out: the campaign's folder.
        batch: scenarios per chunk (default `[campaign] batch`, else the stored campaign's, else
            `default_batch`).
        scheduler: a Dask distributed scheduler address: each Dask worker runs whole chunks.
        progress: show the passage window (`passage_window_text`), the set-up, the first chunk (compilation)
            and a progress bar whose clock runs from the call's start (`CampaignBar`).
        drift_tolerance: as `run_chunk` (m).
        max_chunks: stop after that many new chunks (for tests and partial runs).
        workers: 1 runs the chunks in this process; more, in that many spawned worker processes
            (`worker_pool`), each with single-threaded XLA (`worker_xla_flags`: on a CPU one such process per
            core beats XLA's intra-op threads and wide batches) and this process's persistent compilation
            cache. The workers start while this process sets the campaign up and take its set-up (pickled);
            on a persistent cache each program is compiled once, by one worker (`_PoolExecutor`).
        mode, share_prefix: as `run_chunk` (default: shared-schedule batches on CPUs, vmapped batches on
            accelerators).
        pool: a `started_pool(workers)` the caller started (the command line starts it before it imports
            the campaign's code, so that the workers import it meanwhile): used where this call would start a
            pool of that size, closed when it returns.
        started: where the throughput's clock starts (`time.perf_counter()` s; None: this call's start). The
            command line gives its own start, so that the wall time it reports includes its imports.

    Returns:
        The results table (the finished chunks, sorted by scenario_id). When this call computed chunks, its
        throughput (`CampaignClock.record`: wall time from the call's start, the time before the first
        result, scenarios a minute) is in the table's `attrs["throughput"]` and in `out/throughput.json`
        (a call with nothing left to compute leaves the file as it was).
    """
    try:
        return _run_campaign(
            cfg,
            out,
            batch=batch,
            scheduler=scheduler,
            progress=progress,
            drift_tolerance=drift_tolerance,
            max_chunks=max_chunks,
            workers=workers,
            mode=mode,
            share_prefix=share_prefix,
            given=pool,
            started=started,
        )
    finally:
        if pool is not None:  # the caller's pool: closed (at once where it was not used)
            close_pool(pool)


def _run_campaign(
    cfg, out, *, batch, scheduler, progress, drift_tolerance, max_chunks, workers, mode, share_prefix, given, started
) -> pd.DataFrame:
    """`run_campaign`'s body; `given` is its `pool`."""
    started = time.perf_counter() if started is None else float(started)
    workers = int(workers)
    if workers < 1:
        raise VbiInputError(f"expected workers >= 1, got {workers}", field="workers")
    if mode is not None and mode not in MODES:
        raise VbiInputError(f"expected mode in {MODES}, got {mode!r}", field="mode")
    cfg = as_config(cfg)
    scen = order_for_sharing(campaign_scenarios(cfg))
    store = CampaignStore(out)
    batch = _chunk_size(cfg, store, batch, mode, len(scen), workers)
    # validate before compute: unknown record names and bad values are reported per row; a campaign in
    # which no row can run is an error
    probs = scenario_problems(scen, records=set(available_records(cfg)) | {SYNTHETIC})
    if len(scen) and all(p for p in probs):
        raise VbiInputError(f"no scenario can run; first problem: {probs.iloc[0]}", field="scenarios")
    shape = _shape_key(cfg, batch, mode, workers if not scheduler else 0)
    setup = Stage("set-up: bridge FE model, modes, train and track", key=f"campaign-setup:{shape[0]}", enabled=progress)

    # a new campaign is set up (system, records, step) before its folder is written: a set-up error
    # leaves nothing behind that a corrected run would refuse as "a different campaign"
    with contextlib.ExitStack() as stack:
        pool = None
        # a pool's workers start up (spawn, imports, XLA) while this process sets the campaign up
        inputs = settings = None
        if not store.config_path.is_file():
            pool = _early_pool(stack, workers, scheduler, -(-len(scen) // batch), max_chunks, given)
            with setup:
                inputs = prepare(cfg, scen)
            if pool is not None:  # the workers build the programs while the checks run here
                settings = _ChunkSettings.of(cfg, inputs, drift_tolerance, batch, mode, share_prefix, shape[1])
                pool.start_programs(settings, scen, speeds_kmh=scenario_speeds(scen))
            check_arrivals(cfg, scen, inputs)
            check_scenario_speeds(cfg, scen, inputs, table=None if pool is None else pool.steady_table())
        public = cfg.public()
        scen = grow_campaign(store, public, scen, batch)  # only n of a nested sample grew: the new rows appended
        store.initialise(public, scen, batch)
        write_case_record(out, cfg, None if inputs is None else inputs.system)  # DIR/model.json: the case it runs
        pending = store.pending()
        refused = [i for i in pending if store.chunk_path(i).is_file()]
        if refused and progress:  # rows refused for their inputs: computed again, the inputs may have been fixed
            print(f"{len(refused)} chunk(s) with scenarios refused for their inputs run again", file=sys.stderr)
        if max_chunks is not None:
            pending = pending[:max_chunks]
        if not pending:
            return store.results()
        if inputs is None:
            pool = _early_pool(stack, workers, scheduler, len(pending), None, given)
            with setup:
                inputs = prepare(cfg, scen)
        if progress:
            print(passage_window_text(inputs, scen["speed_kmh"]), file=sys.stderr, flush=True)
        if settings is None:
            settings = _ChunkSettings.of(cfg, inputs, drift_tolerance, batch, mode, share_prefix, shape[1])
        resolved = settings.resolved_mode
        if scheduler:
            executor = stack.enter_context(_DaskExecutor(settings, scheduler))
        elif pool is not None:
            executor = pool.use(settings)
        else:
            executor = _InProcessExecutor(settings)
        n_todo = sum(len(store.chunk(i)) for i in pending)
        clock = CampaignClock(getattr(executor, "n", 1), resolved, start=started)
        first = f"first chunk: compiling the run program, then {len(store.chunk(pending[0]))} scenarios"
        if isinstance(executor, _PoolExecutor) and executor.compiles_first():
            first = (
                "compiling the run programs and the vehicle linearisation, each once, in parallel over the "
                f"workers, then the first chunk of {len(store.chunk(pending[0]))} scenarios"
            )
        shown = _Progress(progress, clock, n_todo, f"campaign-first-chunk:{shape[1]}", first)
        record = None
        try:
            with shown:
                for i, df, wall in executor.finished((i, store.chunk(i)) for i in pending):
                    store.write_chunk(i, df)
                    if wall is not None:
                        _log_timing(out, i, len(df), wall)
                    clock.chunk_done(len(df))
                    shown.update()
        finally:  # an interrupted call records what it computed
            if clock.finished:
                record = clock.record()
                write_throughput(out, record)
    results = store.results()
    results.attrs["throughput"] = record
    return results


def _early_pool(stack, workers: int, scheduler, n_chunks: int, max_chunks, given=None) -> _PoolExecutor | None:
    """The worker pool of a campaign that runs in worker processes (None otherwise), started now (its
    processes start up while this process sets the campaign up) and closed by `stack`: `given` (a
    `worker_pool` the caller started) where it has that many workers."""
    n = min(workers, n_chunks, max_chunks if max_chunks is not None else n_chunks)
    if scheduler or workers <= 1 or n < 1:
        return None
    return stack.enter_context(_PoolExecutor(n, given if given is not None and _pool_size(given) == n else None))


def _pool_size(pool: cf.ProcessPoolExecutor) -> int:
    return int(getattr(pool, "_max_workers", 0))


def _chunk_size(cfg: CampaignConfig, store: CampaignStore, batch, mode, n_scenarios: int, workers: int) -> int:
    """The campaign's chunk size: `batch`, else `[campaign] batch`, else the stored campaign's (a campaign
    that is resumed or grown keeps its chunks), else `default_batch` of its mode."""
    batch = batch or cfg.campaign.batch
    if batch is None:
        if store.config_path.is_file():
            batch = store.chunk_size
        else:
            batch = default_batch(
                mode or cfg.campaign.mode or default_mode(jax.default_backend()), n_scenarios, workers
            )
    batch = int(batch)
    if batch < 1:
        raise VbiInputError(f"expected --batch >= 1, got {batch}", field="batch")
    return batch


# ------------------------------------------------------------------------------------------ executors


@dataclasses.dataclass
class _ChunkSettings:
    """How every chunk of a campaign runs: its configuration and set-up, and `run_chunk`'s options."""

    cfg: CampaignConfig
    inputs: CampaignInputs
    drift_tolerance: float
    batch: int
    mode: str | None
    share_prefix: bool
    resolved_mode: str = "shared"  # the mode the chunks run in (`mode`, else the configuration's or default)
    programs_key: str = ""  # what identifies the chunks' programs on this machine (`_programs_key`)

    @classmethod
    def of(cls, cfg, inputs, drift_tolerance, batch, mode, share_prefix, shape_key: str) -> _ChunkSettings:
        """The settings of a campaign's chunks, their mode resolved (`mode`, else the configuration's, else
        `default_mode`) and their programs' key (`_programs_key` of `shape_key`, `_shape_key`'s second)."""
        resolved = mode or cfg.campaign.mode or default_mode(jax.default_backend())
        settings = cls(cfg, inputs, drift_tolerance, batch, mode, share_prefix, resolved)
        settings.programs_key = _programs_key(shape_key, inputs)
        return settings

    @functools.cached_property
    def prepared(self) -> bytes:
        """The set-up (`inputs`) pickled once for the worker processes (they do not build it again)."""
        return pickle.dumps(self.inputs)

    def worker_args(self, rows: pd.DataFrame, mode: str | None = None) -> tuple:
        """The arguments of `run_worker_chunk` (and `compile_worker_program`) for the chunk `rows` (in `mode`,
        else the campaign's)."""
        inp = self.inputs
        return (
            rows,
            self.cfg,
            inp.dt,
            inp.n_steps,
            self.drift_tolerance,
            self.batch,
            inp.en14363_size,
            mode or self.mode,
            self.share_prefix,
            self.prepared,
        )


class _InProcessExecutor:
    """The chunks one after the other in this process, with one record cache (`InputCache`) and one prefix
    cache (`PrefixCache`) over all of them."""

    def __init__(self, settings: _ChunkSettings):
        self.settings = settings
        self.records = InputCache()
        self.prefixes = PrefixCache()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        return False

    def finished(self, chunks: Iterable[tuple[int, pd.DataFrame]]) -> Iterator[tuple[int, pd.DataFrame, float]]:
        """(chunk index, results, wall seconds) of each of `chunks` ((index, rows) pairs), as each finishes."""
        s = self.settings
        for i, rows in chunks:
            tic = time.perf_counter()
            df = run_chunk(
                rows,
                s.inputs,
                drift_tolerance=s.drift_tolerance,
                caches=self.records,
                batch=s.batch,
                mode=s.mode,
                share_prefix=s.share_prefix,
                prefixes=self.prefixes,
            )
            yield i, df, time.perf_counter() - tic


class _PoolExecutor:
    """The chunks in `n` worker processes (`worker_pool`, `run_worker_chunk`). The pool starts on entry
    (each worker's first task, `worker_ready`, starts its XLA client). Its workers build the programs the
    chunks run (`ahead_programs`) once given the settings (`start_programs`, called as soon as
    the campaign is set up, while this process still checks it): with a persistent compilation cache that
    has not been given them, each program is compiled once, by one worker, in parallel with the
    linearisation (`compile_worker_program`), and the chunks are submitted once the program is in the
    cache; otherwise every worker traces it (or loads it from the cache) ahead of its first chunk
    (`load_worker_programs`). The exact path of the rows run again is built by the first such task
    (`_run_chunks`). A chunk's wall time runs from its submission. An error or Ctrl-C here stops the
    workers at once (they ignore Ctrl-C)."""

    def __init__(self, n: int, pool: cf.ProcessPoolExecutor | None = None):
        self.n = int(n)
        self.settings = None
        self.pool = pool  # a started `worker_pool(n)`, else started on entry
        self.building: list[cf.Future] = []  # the tasks that build the programs (`start_programs`)
        self.compiling = False  # whether they compile into the persistent cache (the chunks wait for the first)
        self.steady: cf.Future | None = None  # the steady-curving check's table, computed by a worker
        self.started = 0.0
        self.programs: tuple[str, ...] = ()  # the programs built before the chunks (`ahead_programs`)

    def __enter__(self):
        if self.pool is None:
            self.pool = started_pool(self.n)
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:  # a refusal or Ctrl-C: the workers' tasks are of no use (finished chunks are kept)
            close_pool(self.pool)
        return self.pool.__exit__(exc_type, exc, tb)

    def use(self, settings: _ChunkSettings) -> _PoolExecutor:
        """Run chunks with these settings; returns the executor."""
        self.settings = settings
        return self

    def compiles_first(self) -> bool:
        """Whether the programs are compiled once before the chunks: a persistent compilation cache (the
        workers share it), more than one worker, and programs this cache has not been given yet (a compile
        phase that finished is noted with the stage times of `vbi_jax._progress`: a warm cache goes
        straight to the chunks)."""
        key = f"campaign-programs:{self.settings.programs_key}" if self.settings is not None else None
        return self.n > 1 and bool(jax.config.jax_compilation_cache_dir) and not (key and last_time(key))

    def start_programs(self, settings: _ChunkSettings, scenarios: pd.DataFrame, speeds_kmh=None) -> None:
        """Start building the programs of the chunks of `scenarios` (`ahead_programs`) in the workers (once):
        compiled once each into the persistent cache (`compiles_first`), else traced or loaded by every
        worker, for chunks like the first. When they compile, the steady-curving check at `speeds_kmh` (if
        given) is a worker's task too, the second (`steady_table`): on 2 cores the parent compiling it beside
        them slowed the program the chunks wait for."""
        self.settings = settings
        if self.building:
            return
        self.started = time.perf_counter()
        args = settings.worker_args(scenarios.iloc[: settings.batch])
        self.compiling = self.compiles_first()
        if self.compiling:
            # the program the chunks wait for first; the steady-curving check next (the parent waits for it
            # before it gives any chunk: on 2 cores the other worker's first task; it compiles the
            # linearisation the chunks load), then the exact path where it is built ahead (which rows of
            # every chunk a shared batch leaves to it is decided while they compile: 1.1 s for 10,000 rows)
            first = CHUNK_PROGRAMS[settings.resolved_mode][0]
            self.building = [self.pool.submit(compile_worker_program, *args, program=first)]
            if speeds_kmh is not None:
                self.steady = self.pool.submit(
                    steady_curving_table, settings.cfg, settings.prepared, np.asarray(speeds_kmh)
                )
        self.programs = ahead_programs(settings.resolved_mode, scenarios, settings.batch)
        if self.compiling:
            self.building += [self.pool.submit(compile_worker_program, *args, program=p) for p in self.programs[1:]]
        else:  # one task a worker: each idle worker takes one
            self.building = [
                self.pool.submit(load_worker_programs, *args, programs=self.programs) for _ in range(self.n)
            ]

    def steady_table(self) -> pd.DataFrame | None:
        """The steady-curving check's table computed by a worker (`start_programs`), or None (not asked of one:
        the caller computes it)."""
        return None if self.steady is None else self.steady.result()

    def finished(self, chunks: Iterable[tuple[int, pd.DataFrame]]) -> Iterator[tuple[int, pd.DataFrame, float]]:
        """(chunk index, results, wall seconds) of each of `chunks` ((index, rows) pairs), as each finishes."""
        chunks = list(chunks)
        if chunks:
            self.start_programs(self.settings, pd.concat([rows for _, rows in chunks]))
        if chunks and self.compiling:
            # the chunks start once the program they run is in the cache: a worker then loads it
            self.building[0].result()
        yield from self._run_chunks(chunks)
        for fut in self.building:
            fut.result()
        if self.building and self.compiling:
            record_time(f"campaign-programs:{self.settings.programs_key}", time.perf_counter() - self.started)
            self.compiling = False

    def defers_reruns(self) -> bool:
        """Whether the rows a shared schedule does not fit run again as tasks of their own (`run_chunk`'s
        `defer_reruns`): in `"shared"` mode with more than one worker, so that an idle worker takes them
        instead of waiting for the chunk that holds them (gradients are taken inline)."""
        s = self.settings
        return self.n > 1 and s.resolved_mode == "shared" and not s.inputs.sensitivity

    def _run_chunks(self, chunks: list[tuple[int, pd.DataFrame]]) -> Iterator[tuple[int, pd.DataFrame, float]]:
        """`finished`'s chunks, at most one task a worker in flight: the reruns of a finished chunk's rows
        (`defers_reruns`, split in contiguous parts over the workers) go before the next chunk, and the chunk
        is given once they are merged into it (`_merge_reruns`). Where the exact path was not built ahead
        (`ahead_programs`), a chunk's reruns are one task until it is built: the first builds it, the others
        wait for it and the chunks go on, so that the program is compiled once."""
        s, defer = self.settings, self.defers_reruns()
        queue, reruns = list(chunks), []
        inflight: dict[cf.Future, tuple[int, object]] = {}
        rows_of, held, tics = dict(chunks), {}, {}
        building = None  # the first rerun task, while it runs: it builds the exact path
        built = "exact" in self.programs
        while queue or reruns or inflight:
            while len(inflight) < self.n and (queue or (reruns and building is None)):
                if reruns and building is None:
                    i, part = reruns.pop(0)
                    args = s.worker_args(rows_of[i].iloc[part], mode="sequential")
                    fut = self.pool.submit(run_worker_chunk, *args)
                    inflight[fut] = (i, part)
                    building = None if built else fut
                else:
                    i, rows = queue.pop(0)
                    tics[i] = time.perf_counter()
                    inflight[self.pool.submit(run_worker_chunk, *s.worker_args(rows), defer_reruns=defer)] = (i, None)
            done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
            for fut in [f for f in inflight if f in done]:  # in the order submitted
                i, part = inflight.pop(fut)
                df = fut.result()
                if fut is building:
                    building, built = None, True
                if part is None:
                    again = _rows_to_run_again(df) if defer else []
                    if not len(again):
                        yield i, df, time.perf_counter() - tics[i]
                        continue
                    parts = np.array_split(again, min(self.n, len(again)) if built else 1)
                    held[i] = [df, len(parts)]
                    reruns += [(i, p) for p in parts]
                else:
                    held[i][0] = _merge_reruns(held[i][0], part, df)
                    held[i][1] -= 1
                    if held[i][1] == 0:
                        yield i, held.pop(i)[0], time.perf_counter() - tics[i]


#: the columns a row run again keeps from its shared batch: why it was run again
_SHARED_BATCH_COLUMNS = ("schedule_offset_m", "schedule_run_again")


def _rows_to_run_again(table: pd.DataFrame) -> np.ndarray:
    """The positions of a chunk's rows (`run_chunk` with `defer_reruns`) that its shared schedule does not fit."""
    return np.flatnonzero(table["schedule_run_again"].to_numpy() == 1)


def _merge_reruns(table: pd.DataFrame, part, rerun: pd.DataFrame) -> pd.DataFrame:
    """`table` with its rows at positions `part` replaced by their exact-path results `rerun` (`run_chunk`
    of those rows in `"sequential"` mode), their shared batch's columns (`_SHARED_BATCH_COLUMNS`) kept."""
    out = table.copy()
    idx = out.index[np.asarray(part)]
    for c in rerun.columns:
        if c not in _SHARED_BATCH_COLUMNS:
            out.loc[idx, c] = rerun[c].to_numpy()
    return out


class _DaskExecutor:
    """The chunks on a Dask distributed cluster (`run_worker_chunk` on its workers); their wall times are not
    logged (the cluster's own diagnostics have them)."""

    def __init__(self, settings: _ChunkSettings, scheduler: str):
        self.settings, self.scheduler = settings, scheduler
        self.client = None

    def __enter__(self):
        from distributed import Client  # an optional dependency (the `dask` extra)

        self.client = Client(self.scheduler)
        return self

    def __exit__(self, exc_type, exc, tb):
        self.client.close()
        return False

    def finished(self, chunks: Iterable[tuple[int, pd.DataFrame]]) -> Iterator[tuple[int, pd.DataFrame, None]]:
        """(chunk index, results, None) of each of `chunks` ((index, rows) pairs), as each finishes."""
        from distributed import as_completed  # an optional dependency (the `dask` extra)

        futs = {
            self.client.submit(run_worker_chunk, *self.settings.worker_args(rows), pure=False): i for i, rows in chunks
        }
        for fut in as_completed(futs):
            yield futs[fut], fut.result(), None


# ------------------------------------------------------------------------------------------ progress, timing


def _log_timing(out, chunk, n, wall):
    """Wall time per chunk (the first includes compilation), appended to DIR/timing.jsonl (not part of the
    results table, which must not depend on the machine)."""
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


def _programs_key(shape: str, inputs: CampaignInputs) -> str:
    """What identifies a campaign's programs in a persistent compilation cache: the first chunk's key of
    `_shape_key`, the run's step, step count and ring-buffer size, JAX's version, the XLA flags and the
    package's source (`source_fingerprint`: changed code traces other programs, which the cache lacks)."""
    what = (
        shape,
        inputs.dt,
        inputs.n_steps,
        inputs.en14363_size,
        jax.__version__,
        os.environ.get("XLA_FLAGS"),
        source_fingerprint(Path(__file__).resolve().parent.parent),
    )
    return hashlib.sha1(repr(what).encode()).hexdigest()[:12]


def _shape_key(cfg, batch, mode, workers) -> tuple[str, str]:
    """Keys of the set-up and of the first chunk (compilation) for the times kept by `Stage`: what sets
    their cost (the model; and its run's shapes and how chunks run)."""

    def h(x):
        return hashlib.sha1(repr(x).encode()).hexdigest()[:12]

    model = (cfg.model, cfg.ground)
    return h(model), h((model, cfg.run, cfg.sensitivity, cfg.safety, batch, mode or cfg.campaign.mode, workers))


class _Progress:
    """The campaign's progress: until the first chunk is back, a `Stage` ("compiling the run program and
    running the first chunk", with the time left from the last such wait on this machine); then the
    `CampaignBar` over the scenarios, its clock from the call's start (set-up and compilation included)."""

    def __init__(self, enabled: bool, clock: CampaignClock, total: int, key: str, first: str):
        self.enabled = enabled
        self.stage = Stage(first, key=key, enabled=enabled)
        self.bar = CampaignBar(clock, total, enabled=enabled)

    def __enter__(self):
        self.stage.__enter__()
        return self

    def update(self):
        """Show a finished chunk (the first ends the `Stage`)."""
        if self.stage is not None:
            self.stage.__exit__(None, None, None)
            self.stage = None
        self.bar.update()

    def __exit__(self, exc_type, exc, tb):
        if self.stage is not None:
            self.stage.__exit__(exc_type, exc, tb)
        self.bar.close()
        return False
