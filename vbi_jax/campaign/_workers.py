"""Campaign chunks in worker processes: the pool of spawned processes with single-threaded XLA on the CPU
(`worker_pool`, `WORKER_XLA_FLAGS`), their start-up (each pinned to a core of its own), and what a worker runs
for a chunk (`run_worker_chunk`, also what a Dask worker runs) or to build the campaign's programs ahead of
the chunks (`compile_worker_program`, `load_worker_programs`), with the worker's set-up (the parent's `prepare`, sent
pickled, or its own) cached between its tasks.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing as mp
import os
import pickle
import signal
import threading
import time

import jax
import pandas as pd

from .._jaxconfig import merge_xla_flags, pin_to_one_cpu
from ..scenario import InputCache
from ._chunks import CampaignInputs, PrefixCache, compile_chunk_program, prepare, run_chunk
from ._config import as_config

#: XLA flags of a worker process: no Eigen intra-op threads (one process per core instead, each pinned to
#: its core: `pin_to_one_cpu`, which is what sizes XLA's own pool; the pool's batched LAPACK calls can also
#: wait for each other on small machines), and LLVM's -O2 for the generated code instead of XLA's default
#: -O3: the paper's production run 1.06x faster, shared-schedule batches 1.07x, the same results to 2e-11
#: (one program compiled both ways in one process, `benchmarks/xla_options.py`)
WORKER_XLA_FLAGS = "--xla_cpu_multi_thread_eigen=false --xla_backend_optimization_level=2"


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


def _worker_inputs(cfg, rows, dt, n_steps, en14363_size, prepared) -> tuple[_WorkerSetup, CampaignInputs]:
    """This process's set-up of a configuration (built once: the parent's `prepared` inputs unpickled, else
    `prepare` of `rows`) and its inputs at the campaign's step."""
    key = _configuration_key(cfg)
    setup = _WORKER_SETUPS.get(key)
    if setup is None:
        inputs = pickle.loads(prepared) if prepared is not None else prepare(cfg, rows)
        setup = _WORKER_SETUPS[key] = _WorkerSetup(inputs, InputCache(), PrefixCache(), {})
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
        program: the program (`vbi_jax.campaign._chunks.CHUNK_PROGRAMS`).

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
        programs: the programs (`vbi_jax.campaign._chunks.CHUNK_PROGRAMS` of the mode).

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


def worker_ready() -> int:
    """A worker's first task: its XLA client started (the pool's processes start up while the parent sets
    the campaign up). Returns the process id."""
    jax.block_until_ready(jax.numpy.zeros(1))
    return os.getpid()


def worker_xla_flags(existing: str = "") -> str:
    """The XLA flags of a worker process.

    Arguments:
        existing: XLA_FLAGS as set (a token that is not a `--flag` is dropped with a warning:
            `vbi_jax._jaxconfig.merge_xla_flags`).

    Returns:
        `existing` with the flags of `WORKER_XLA_FLAGS` added where not set (a flag the user set is kept).
    """
    return merge_xla_flags(existing, WORKER_XLA_FLAGS)


def _start_worker(env: dict, cache_dir: str | None, parent: int | None = None, slots=None):
    """A worker process's start-up (the pool's initializer): its environment (XLA_FLAGS, set before its first
    computation creates its XLA client, which reads it), Ctrl-C left to the parent, an exit when the parent
    is gone, the parent's persistent compilation cache, and on a CPU a core of its own."""
    os.environ.update(env)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle (it stops the workers)
    if parent is not None:  # a worker whose parent was killed (SIGKILL: no clean shutdown) exits

        def watch():
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="vbi-jax-parent-watch").start()
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    if slots is not None:  # a CPU worker: a core of its own (`pin_to_one_cpu`), the next in turn
        with slots.get_lock():
            slot = slots.value
            slots.value += 1
        pin_to_one_cpu(slot)


def default_workers() -> int:
    """The worker processes of a campaign by default.

    Returns:
        On a CPU the cores this process may use; 1 on an accelerator (its batches are vmapped).
    """
    if jax.default_backend() != "cpu":
        return 1
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:
        return max(os.cpu_count() or 1, 1)


def worker_pool(n: int, pin: bool = True) -> cf.ProcessPoolExecutor:
    """A pool of spawned processes that run campaign chunks (`run_worker_chunk`).

    On the CPU each worker runs with single-threaded XLA (`worker_xla_flags`), on a core of its own with one
    BLAS thread (`pin`: `vbi_jax._jaxconfig.pin_to_one_cpu`, in turn over the cores this process may use);
    accelerators keep their defaults. Every worker shares this process's persistent compilation cache.

    Arguments:
        n: the number of worker processes.
        pin: pin each CPU worker to a core of its own; False leaves the threads as XLA and OpenBLAS make
            them, which on a small machine makes the workers spin against each other.

    Returns:
        The `concurrent.futures.ProcessPoolExecutor` (a context manager).
    """
    cpu = jax.default_backend() == "cpu"
    env = {"XLA_FLAGS": worker_xla_flags(os.environ.get("XLA_FLAGS", ""))} if cpu else {}
    ctx = mp.get_context("spawn")
    # set by the initializer, before the worker's first computation creates its XLA client (which reads it)
    return cf.ProcessPoolExecutor(
        max_workers=int(n),
        mp_context=ctx,
        initializer=_start_worker,
        initargs=(env, jax.config.jax_compilation_cache_dir, os.getpid(), ctx.Value("i", 0) if cpu and pin else None),
    )
