"""Campaign chunks in worker processes: what a worker runs for a chunk (`run_worker_chunk`, also what a Dask
worker runs) or to build the campaign's programs ahead of the chunks (`compile_worker_program`,
`load_worker_programs`), with the worker's set-up (the parent's `prepare`, sent pickled, or its own) cached
between its tasks. The pool itself (`worker_pool`, `WORKER_XLA_FLAGS`, each worker pinned to a core of its
own) is `vbi_jax._pool`'s, re-exported here.
"""

from __future__ import annotations

import dataclasses
import pickle
import time

import pandas as pd

from .._pool import WORKER_XLA_FLAGS, default_workers, worker_pool, worker_ready, worker_xla_flags
from ..scenario import InputCache, steady_curving
from ._chunks import CampaignInputs, PrefixCache, compile_chunk_program, prepare, run_chunk
from ._config import as_config

__all__ = [
    "WORKER_XLA_FLAGS",
    "compile_worker_program",
    "default_workers",
    "load_worker_programs",
    "run_worker_chunk",
    "steady_curving_table",
    "worker_pool",
    "worker_ready",
    "worker_xla_flags",
]


@dataclasses.dataclass
class _WorkerSetup:
    """A worker process's set-up of one campaign configuration: `prepare`'s inputs (the parent's, or the
    worker's own of its first task's rows), the tracks and records read (`InputCache`), the earthquake-free
    carries of its groups (`PrefixCache`), and the inputs at each campaign step it was asked for (dt,
    n_steps, en14363_size)."""

    prepared: CampaignInputs
    records: InputCache
    prefixes: PrefixCache
    steps: dict[tuple[float, int, int], CampaignInputs]


#: per worker process: the configuration's key -> its set-up
_WORKER_SETUPS: dict[str, _WorkerSetup] = {}


def _configuration_key(cfg) -> str:
    """What identifies a configuration across processes: its parsed sections and its tables."""
    return repr(cfg) + repr(sorted(cfg.tables.items()))


def _worker_setup(cfg, rows, prepared) -> _WorkerSetup:
    """This process's set-up of a configuration, built once: the parent's `prepared` inputs unpickled, else
    `prepare` of `rows`."""
    key = _configuration_key(cfg)
    setup = _WORKER_SETUPS.get(key)
    if setup is None:
        inputs = pickle.loads(prepared) if prepared is not None else prepare(cfg, rows)
        setup = _WORKER_SETUPS[key] = _WorkerSetup(inputs, InputCache(), PrefixCache(), {})
    return setup


def _worker_inputs(cfg, rows, dt, n_steps, en14363_size, prepared) -> tuple[_WorkerSetup, CampaignInputs]:
    """This process's set-up of a configuration (`_worker_setup`) and its inputs at the campaign's step."""
    setup = _worker_setup(cfg, rows, prepared)
    step = (float(dt), int(n_steps), int(en14363_size))
    inputs = setup.steps.get(step)
    if inputs is None:
        inputs = setup.steps[step] = dataclasses.replace(
            setup.prepared, dt=dt, n_steps=n_steps, en14363_size=en14363_size
        )
    return setup, inputs


def run_worker_chunk(
    rows: pd.DataFrame,
    cfg,
    dt: float,
    n_steps: int,
    drift_tolerance: float,
    batch: int | None,
    en14363_size: int = 1,
    mode: str | None = None,
    share_prefix: bool = True,
    prepared: bytes | None = None,
    defer_reruns: bool = False,
) -> pd.DataFrame:
    """A campaign chunk in a worker process (of `worker_pool`, or a Dask worker).

    The worker sets the configuration up once (the parent's `prepared` inputs, else `prepare` of the
    chunk's rows; cached per process with its `InputCache` and `PrefixCache`) and runs the chunk at the
    campaign's step (`dataclasses.replace` of the set-up; cached per configuration, dt, n_steps and
    en14363_size). A Dask cluster's workers are its own processes, not pinned here: on a CPU give them one
    thread each (`--nthreads 1`, one worker per core) and `OPENBLAS_NUM_THREADS=1` (see `worker_pool` for
    why).

    Arguments:
        rows: the chunk's scenarios.
        cfg: the `CampaignConfig` (or its tables).
        dt: the campaign's step (s).
        n_steps: its step count.
        drift_tolerance: as `run_chunk` (m).
        batch: as `run_chunk`.
        en14363_size: the ring buffer of the standard's sliding mean (samples).
        mode: as `run_chunk`.
        share_prefix: as `run_chunk`.
        prepared: the campaign's `prepare` (its `CampaignInputs`) pickled by the parent: the worker does not
            build the bridge's FE model, modes and records again (None: it does, from `cfg`).
        defer_reruns: as `run_chunk`.

    Returns:
        The chunk's results rows (`run_chunk`).
    """
    cfg = as_config(cfg)
    setup, inputs = _worker_inputs(cfg, rows, dt, n_steps, en14363_size, prepared)
    return run_chunk(
        rows,
        inputs,
        drift_tolerance=drift_tolerance,
        caches=setup.records,
        batch=batch,
        mode=mode,
        share_prefix=share_prefix,
        prefixes=setup.prefixes,
        defer_reruns=defer_reruns,
    )


def compile_worker_program(
    rows: pd.DataFrame,
    cfg,
    dt: float,
    n_steps: int,
    drift_tolerance: float,
    batch: int | None,
    en14363_size: int = 1,
    mode: str | None = None,
    share_prefix: bool = True,
    prepared: bytes | None = None,
    *,
    program: str,
) -> float:
    """Compile one of a campaign's programs in a worker process, into the persistent compilation cache
    (`compile_chunk_program`), with the worker's set-up as `run_worker_chunk` builds it.

    Arguments:
        rows, cfg, dt, n_steps, drift_tolerance, batch, en14363_size, mode, share_prefix, prepared: as
            `run_worker_chunk` (a chunk whose rows run the program).
        program: the program (`vbi_jax.campaign._plan.CHUNK_PROGRAMS`).

    Returns:
        The seconds it took (set-up included).
    """
    tic = time.perf_counter()
    cfg = as_config(cfg)
    setup, inputs = _worker_inputs(cfg, rows, dt, n_steps, en14363_size, prepared)
    compile_chunk_program(
        rows,
        inputs,
        program,
        drift_tolerance=drift_tolerance,
        caches=setup.records,
        batch=batch,
        mode=mode,
        share_prefix=share_prefix,
        prefixes=setup.prefixes,
    )
    return time.perf_counter() - tic


def steady_curving_table(cfg, prepared: bytes, speeds_kmh) -> pd.DataFrame:
    """The campaign's steady-curving check computed in a worker process (`vbi_jax.scenario.steady_curving` of
    the set-up's base system): on a cold cache a worker compiles it beside the run programs, so that the parent
    compiles nothing while they compile (on 2 cores a third compiling process slowed the one the chunks wait
    for).

    Arguments:
        cfg: the `CampaignConfig` (or its tables).
        prepared: the parent's `prepare`, pickled (as `run_worker_chunk`'s).
        speeds_kmh: the campaign's distinct speeds (km/h).

    Returns:
        `steady_curving`'s table, one row per speed.
    """
    return steady_curving(_worker_setup(as_config(cfg), None, prepared).prepared.system, speeds_kmh)


def load_worker_programs(
    rows: pd.DataFrame,
    cfg,
    dt: float,
    n_steps: int,
    drift_tolerance: float,
    batch: int | None,
    en14363_size: int = 1,
    mode: str | None = None,
    share_prefix: bool = True,
    prepared: bytes | None = None,
    *,
    programs: tuple[str, ...],
) -> float:
    """Build the programs a worker's chunks run ahead of them: each traced, then compiled or loaded from the
    persistent compilation cache (`compile_worker_program`), so that its chunks call them at once. A worker
    that has built them returns at once.

    Arguments:
        rows, cfg, dt, n_steps, drift_tolerance, batch, en14363_size, mode, share_prefix, prepared: as
            `run_worker_chunk` (a chunk whose rows run the programs).
        programs: the programs (`vbi_jax.campaign._plan.ahead_programs`).

    Returns:
        The seconds it took (set-up included).
    """
    tic = time.perf_counter()
    args = (rows, cfg, dt, n_steps, drift_tolerance, batch, en14363_size, mode, share_prefix, prepared)
    key = (_configuration_key(as_config(cfg)), float(dt), int(n_steps), int(en14363_size), batch, mode, programs)
    if key not in _WORKER_PROGRAMS:
        for p in programs:
            compile_worker_program(*args, program=p)
        _WORKER_PROGRAMS.add(key)
    return time.perf_counter() - tic


#: per worker process: the programs `load_worker_programs` built (their configuration, step and mode)
_WORKER_PROGRAMS: set = set()
