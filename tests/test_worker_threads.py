"""Campaign worker processes on the CPU: each on a core of its own, with a one-thread XLA intra-op pool and
single-threaded OpenBLAS (`vbi_jax._jaxconfig.pin_to_one_cpu`, `single_threaded_blas`). Without these, two
workers on two cores spun against each other's threads (the paper's shared-schedule chunk 2x-20x slower
beside a second worker than alone)."""

import ctypes
import os

import pytest

from vbi_jax._jaxconfig import _OPENBLAS_SETTERS, _loaded_openblas, single_threaded_blas
from vbi_jax.campaign import worker_pool

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="needs Linux CPU affinity")


def _openblas_threads() -> dict:
    out = {}
    for path in _loaded_openblas():
        lib = ctypes.CDLL(path)
        for name in _OPENBLAS_SETTERS:
            getter = getattr(lib, name.replace("set_num_threads", "get_num_threads"), None)
            if getter is not None:
                out[os.path.basename(path)] = int(getter())
                break
    return out


def _probe():
    import time

    import jax.numpy as jnp

    x = jnp.ones((300, 300))
    (x @ x).block_until_ready()
    time.sleep(1.0)  # busy a while, so that the other task goes to the other worker
    names = []
    for tid in os.listdir("/proc/self/task"):
        try:
            names.append(open(f"/proc/self/task/{tid}/comm").read().strip())
            allowed = open(f"/proc/self/task/{tid}/status").read().split("Cpus_allowed_list:")[1].split()[0]
        except (OSError, IndexError):
            continue
        names[-1] = (names[-1], allowed)
    return sorted(os.sched_getaffinity(0)), names, _openblas_threads(), os.getpid()


def test_each_worker_has_one_core_one_xla_thread_and_one_blas_thread():
    cpus = sorted(os.sched_getaffinity(0))
    with worker_pool(2) as pool:
        # two at once, so that both workers start
        futs = [pool.submit(_probe) for _ in range(2)]
        got = [f.result() for f in futs]
    assert got[0][3] != got[1][3]  # two workers
    for affinity, threads, blas, _ in got:
        assert len(affinity) == 1 and affinity[0] in cpus
        # every thread of the worker on that core (threads started at import included)
        assert {a for _, a in threads} == {str(affinity[0])}, threads
        assert sum(1 for n, _ in threads if n == "tf_XLAEigen") == 1, threads
        assert blas and set(blas.values()) == {1}, blas
    if len(cpus) >= 2:  # the two workers on two different cores
        assert got[0][0] != got[1][0]


def test_single_threaded_blas_in_this_process_is_reversible():
    before = _openblas_threads()
    assert before, "no OpenBLAS loaded: NumPy and SciPy wheels bundle one"
    try:
        assert single_threaded_blas()
        assert set(_openblas_threads().values()) == {1}
    finally:  # give this test process its threads back
        single_threaded_blas(max(before.values()))
