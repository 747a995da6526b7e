"""float64 everywhere (set before any array is created), and the threads of a CPU campaign worker."""

import ctypes
import os
import warnings

import jax
from jax._src import xla_bridge

jax.config.update("jax_enable_x64", True)


def backends_initialised() -> bool:
    """Whether XLA's clients exist in this process (from then on XLA_FLAGS and the CPU affinity that sizes
    the CPU client's pool no longer apply)."""
    return getattr(xla_bridge, "backends_are_initialized", lambda: bool(getattr(xla_bridge, "_backends", {})))()


def use_compilation_cache(path: str) -> None:
    """JAX's persistent compilation cache at `path` for every program, however quick its compilation: a
    campaign's set-up runs about sixty small eager programs (the rail table's, the system's), compiled
    again in every process otherwise (set-up of the paper's case 2.2 s against 3.0 s, warm)."""
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def merge_xla_flags(existing: str, flags: str) -> str:
    """`existing` XLA_FLAGS with each of `flags` added where `existing` does not set that flag already
    (the user's own setting wins). A token of `existing` that is not a `--flag` is dropped with a warning:
    XLA's parser silently ignores it and every flag after it (so `--xla_cpu_multi_thread_eigen=false
    intra_op_parallelism_threads=1 --xla_dump_to=d`, a common recipe, never dumps)."""
    parts = []
    for p in existing.split():
        if p.startswith("--"):
            parts.append(p)
        else:
            warnings.warn(
                f"XLA_FLAGS: dropped {p!r}, which is not a --flag (XLA would ignore it and every flag after it)",
                stacklevel=3,
            )
    for f in flags.split():
        if f.split("=")[0] not in {p.split("=")[0] for p in parts}:
            parts.append(f)
    return " ".join(parts)


def pin_to_one_cpu(index: int) -> int | None:
    """Run this process, every thread of it, on one CPU from now on: the `index`-th (modulo their count) of
    the CPUs it may run on; and its OpenBLAS on one thread (`single_threaded_blas`). Returns that CPU (None
    where the platform cannot pin, or XLA's client already exists). Call it before the first computation.

    Why: XLA sizes its CPU client's intra-op pool from the CPUs the process may run on when the client is
    created, and no XLA flag turns it off (`--xla_cpu_multi_thread_eigen=false` does not): a process on two
    cores runs its program on two threads, and two campaign workers on two cores ran four or more busy
    threads that waited for each other (measured here: two `simulate` runs side by side 3.4-3.8 s each,
    2.26-2.36 s pinned, as one alone). Pinned, each worker has one core and a one-thread pool; the task
    affinity is how JAX's maintainers say to limit its threads (jax-ml/jax#1539)."""
    if backends_initialised() or not hasattr(os, "sched_setaffinity"):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[int(index) % len(cpus)]
    single_threaded_blas()
    os.sched_setaffinity(0, {cpu})
    # every thread: jaxlib starts some at import, and a thread's affinity is its own (new ones inherit it)
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = []
    for tid in tids:
        try:
            os.sched_setaffinity(tid, {cpu})
        except OSError:  # a thread that ended meanwhile
            pass
    return cpu


#: the thread-count setters of the OpenBLAS builds that NumPy and SciPy wheels bundle (symbol prefixes vary)
_OPENBLAS_SETTERS = (
    "scipy_openblas_set_num_threads",
    "scipy_openblas_set_num_threads64_",
    "openblas_set_num_threads",
    "openblas_set_num_threads64_",
)


def single_threaded_blas(threads: int = 1) -> list[str]:
    """Run every OpenBLAS loaded in this process (SciPy's is loaded first) on one thread (or `threads`);
    returns the libraries set.

    Why: jaxlib's CPU LAPACK kernels (the Cholesky factorisation and triangular solves of the contact's
    Schur complement) call SciPy's OpenBLAS, whose own thread pool splits a solve with many right-hand
    sides and busy-waits for its pieces. Beside a second busy process (a campaign worker on each core, or
    XLA's own pool thread on the same core) those waits spin against the thread they wait for: measured
    here, a two-worker pool ran a shared-schedule chunk of the paper's case 2x-20x slower than one worker
    alone (native stacks in `exec_blas_async_wait` under `lapack_dtrsm_ffi`). One process per core wants
    one BLAS thread. `OPENBLAS_NUM_THREADS=1` does the same when set before the libraries load."""
    # loads SciPy's OpenBLAS, which jaxlib's kernels call, so that it is mapped when looked up below; here, not
    # at the top: this module (every subpackage, the command line's XLA flags) does not import SciPy
    import scipy.linalg.cython_lapack  # noqa: F401

    paths = _loaded_openblas()
    if not paths:  # not Linux: the environment variable is the way there
        return []
    done = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _OPENBLAS_SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(int(threads)))
                done.append(path)
                break
    return done


def _loaded_openblas() -> list[str]:
    """The OpenBLAS libraries mapped into this process (Linux: /proc/self/maps; elsewhere none)."""
    paths = set()
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                parts = line.split(maxsplit=5)
                path = parts[5].strip() if len(parts) == 6 else ""
                if "openblas" in os.path.basename(path).lower() and os.path.isfile(path):
                    paths.add(path)
    except OSError:
        return []
    return sorted(paths)
