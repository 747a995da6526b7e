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


def test_the_command_line_compiles_at_llvm_o2_unless_told_otherwise():
    # in a fresh process (XLA not started yet) a verb adds MAIN_XLA_FLAGS; a level in XLA_FLAGS wins; once XLA
    # has started nothing changes (XLA_FLAGS would no longer apply)
    import subprocess
    import sys

    from vbi_jax.cli import MAIN_XLA_FLAGS

    assert MAIN_XLA_FLAGS == "--xla_backend_optimization_level=2"
    code = (
        "import os, sys\nfrom vbi_jax import cli\n"
        "rc = cli.main(['record', os.path.join(sys.argv[1], 'missing.AT2')])\n"
        "print(rc, os.environ.get('XLA_FLAGS', ''), sep='|')\n"
        "import jax.numpy as jnp\njnp.ones(1).block_until_ready()\nprint(cli.use_main_xla_flags())\n"
    )
    for given, want in (
        ("", "--xla_backend_optimization_level=2"),
        ("--xla_cpu_multi_thread_eigen=false", "--xla_cpu_multi_thread_eigen=false --xla_backend_optimization_level=2"),
        ("--xla_backend_optimization_level=0", "--xla_backend_optimization_level=0"),
    ):
        env = dict(os.environ, XLA_FLAGS=given, JAX_PLATFORMS="cpu")
        out = subprocess.run(
            [sys.executable, "-c", code, os.devnull], env=env, capture_output=True, text=True, timeout=120, check=True
        ).stdout.splitlines()
        assert out == [f"2|{want}", "None"], (given, out)
    # the campaign verb's process takes its workers' flags (part of the persistent cache's key: the programs a
    # cold campaign's workers compiled, its steady-curving check among them, are the ones it loads)
    from vbi_jax.campaign import WORKER_XLA_FLAGS

    code = "from vbi_jax import cli\nprint(cli.use_main_xla_flags('campaign'))\n"
    env = dict(os.environ, XLA_FLAGS="", JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == WORKER_XLA_FLAGS.split()


def test_a_started_pool_has_imported_the_campaign_and_a_pool_run_campaign_does_not_use_is_closed(tmp_path):
    import sys
    import time

    from vbi_jax._errors import VbiInputError
    from vbi_jax._pool import started_pool
    from vbi_jax.campaign import run_campaign

    pool = started_pool(2)
    # each worker's first task imported the code its chunks run, before any chunk was given
    assert pool.submit(_imported, "vbi_jax.campaign._workers").result(timeout=120)
    procs = list(pool._processes.values())
    assert len(procs) == 2 and all(p.is_alive() for p in procs)
    # a campaign refused before compute (no scenario can run) closes the pool it was given
    bad = {"campaign": {"name": "bad"}, "scenarios": {"table": [{"record": "no_such_record"}]}}
    with pytest.raises(VbiInputError):
        run_campaign(bad, tmp_path / "out", progress=False, workers=2, pool=pool)
    deadline = time.monotonic() + 10  # terminated, not left to finish their tasks
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(p.is_alive() for p in procs), sys.platform


def _imported(name: str) -> bool:
    import sys

    return name in sys.modules
