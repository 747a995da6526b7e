"""The pool of spawned worker processes that runs a campaign's chunks: single-threaded XLA on the CPU
(`WORKER_XLA_FLAGS`), each worker pinned to a core of its own, the parent's persistent compilation cache.

A light module (JAX and the standard library only), so that the command line can start the pool before it
imports the campaign's code: the workers import it (`worker_ready`) while the parent still imports and
sets the campaign up.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import multiprocessing as mp
import os
import signal
import threading
import time

import jax

from ._jaxconfig import merge_xla_flags, pin_to_one_cpu, use_compilation_cache

#: XLA flags of a worker process: no Eigen intra-op threads (one process per core instead, each pinned to
#: its core: `pin_to_one_cpu`, which is what sizes XLA's own pool; the pool's batched LAPACK calls can also
#: wait for each other on small machines), and LLVM's -O2 for the generated code instead of XLA's default
#: -O3: the paper's production run 1.06x faster, shared-schedule batches 1.07x, the same results to 2e-11
#: (one program compiled both ways in one process, `benchmarks/xla_options.py`)
WORKER_XLA_FLAGS = "--xla_cpu_multi_thread_eigen=false --xla_backend_optimization_level=2"


def worker_ready() -> int:
    """A worker's first task: the campaign's code imported and its XLA client started (the pool's processes
    start up while the parent sets the campaign up). Returns the process id."""
    importlib.import_module("vbi_jax.campaign._workers")  # what its chunks run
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
        use_compilation_cache(cache_dir)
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


def started_pool(n: int) -> cf.ProcessPoolExecutor:
    """`worker_pool(n)` with each worker's first task (`worker_ready`) submitted: its processes start at once.

    Arguments:
        n: the number of worker processes.

    Returns:
        The pool.
    """
    pool = worker_pool(n)
    for _ in range(int(n)):
        pool.submit(worker_ready)
    return pool


def close_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Stop `pool`'s processes and shut it down without waiting (a pool that was not used, a refusal, Ctrl-C;
    one already shut down is left as it is). The processes are taken first: `shutdown` drops its list."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
