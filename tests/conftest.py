"""Session set-up: one persistent XLA compilation cache for the test run (per pytest-xdist worker) and the
subprocesses it starts (command-line tests, the kill-and-resume test, campaign worker processes), so a
program compiled once is not compiled again; single-threaded XLA and BLAS on a core per xdist worker, as in
the campaign's workers."""

import os
import sys
import tempfile
from pathlib import Path

# the package's jaxtyping array annotations checked during the tests (`shape_check.check_shapes`, at trace
# time under jit / vmap); VBI_TEST_SHAPE_CHECK=0 turns it off. The hook must be in place before vbi_jax is
# first imported (just below).
if os.environ.get("VBI_TEST_SHAPE_CHECK", "1") != "0":
    if "vbi_jax" in sys.modules:
        raise RuntimeError("vbi_jax was imported before tests/conftest.py: its annotations cannot be checked")
    from jaxtyping import install_import_hook

    install_import_hook("vbi_jax", "shape_check.check_shapes")

# one persistent compilation cache for the test run, shared by the pytest-xdist workers and the processes
# they start (the controller sets it up before it starts the workers, which inherit its environment): a
# program that two test files compile is compiled once. JAX writes an entry in place, so a process reading
# an entry while another writes it would read it half-written; that needs two processes to reach the same
# program within the milliseconds of the write, and the suite has not met it.
_CACHE = Path(os.environ.get("VBI_TEST_XLA_CACHE", Path(tempfile.gettempdir()) / "vbi-jax-test-xla-cache"))
_CACHE.mkdir(parents=True, exist_ok=True)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
os.environ.setdefault("VBI_JAX_CACHE", str(_CACHE))

# XLA without intra-op threads, as the campaign's worker processes run (and with the same flags, so that
# the workers a test starts find the programs compiled here in the persistent cache, whose key includes them)
from vbi_jax.campaign import worker_xla_flags  # noqa: E402

# the tests' cost is XLA:CPU compilation, most of it code generation: without LLVM's optimisation of the
# generated code (1.5x), with XLA's elemental emitters instead of its MLIR fusion emitters and without LLVM's
# expensive passes (1.5x more on the files that compile coupled and vehicle runs: `tests/test_verify.py`
# 194.6 -> 131.4 s, the vehicle-dynamics and coupled-model files 476.6 -> 323.9 s, each pair run side by
# side; nothing on the gradient and shared-schedule files) a test compiles faster and runs its (small)
# models a little slower; the results agree to the tests' tolerances (a coupled run's program to 1e-15).
# VBI_TEST_XLA_OPT=1 compiles as the campaign's workers do (`WORKER_XLA_FLAGS`, as `vbi-jax bench`).
_TEST_COMPILE_FLAGS = {
    "xla_backend_optimization_level": "0",
    "xla_cpu_use_fusion_emitters": "false",
    "xla_llvm_disable_expensive_passes": "true",
}
# (set before the workers' flags, whose -O2 they replace; a flag already in XLA_FLAGS is kept)
os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "")
if os.environ.get("VBI_TEST_XLA_OPT", "0") != "1":
    for _flag, _value in _TEST_COMPILE_FLAGS.items():
        if _flag not in os.environ["XLA_FLAGS"]:
            os.environ["XLA_FLAGS"] += f" --{_flag}={_value}"
os.environ["XLA_FLAGS"] = worker_xla_flags(os.environ["XLA_FLAGS"])

# each pytest-xdist worker on a core of its own, with one XLA pool thread and one BLAS thread, as the
# campaign's workers run. Not for speed (the same suite time either way) but for equal results: XLA:CPU
# compiles a program for its client's thread count (it splits large loops into parallel tasks), which the
# persistent cache's key leaves out, so a program compiled in a two-thread test process and one compiled in
# a pinned worker can round differently (3e-11 seen between two in-process runs of one chunk, the program
# of one of them loaded from the cache that the campaign workers of an earlier test wrote).
# A session without xdist is pinned to the first CPU alike (`pytest_configure`: not the xdist controller,
# whose workers would inherit its CPU): unpinned on two cores with `--xla_cpu_multi_thread_eigen=false`, the
# explicit reference run of `tests/test_coupled_model.py` hung in XLA:CPU's executor (every thread waiting,
# reproduced outside pytest; pinned it never did). VBI_TEST_PIN=0 leaves them unpinned.
_PIN = os.environ.get("VBI_TEST_PIN", "1") != "0"
if _PIN and os.environ.get("PYTEST_XDIST_WORKER", "").startswith("gw"):
    from vbi_jax._jaxconfig import pin_to_one_cpu  # noqa: E402

    pin_to_one_cpu(int(os.environ["PYTEST_XDIST_WORKER"][2:]))

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

import pytest  # noqa: E402

# Tests whose programs the persistent cache must not serve: XLA:CPU segfaults deserialising the exact
# vehicle's 76 x 76 state matrix (`vehicle._train._jit_jac`) when an earlier test of the same process wrote
# it with other leaf types (seen twice in the full suite, never with the test alone).
_NO_PERSISTENT_CACHE = ("test_wheelset_on_rigid_frame_critical_speed_against_eigen_analysis",)


@pytest.fixture(autouse=True)
def _persistent_cache_off_where_it_crashes(request):
    if request.node.name not in _NO_PERSISTENT_CACHE:
        yield
        return
    from jax._src import compilation_cache  # the cache decides once per process whether it is used: reset

    jax.config.update("jax_enable_compilation_cache", False)
    compilation_cache.reset_cache()
    try:
        yield
    finally:
        jax.config.update("jax_enable_compilation_cache", True)
        compilation_cache.reset_cache()


def _mapped_regions() -> int:
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Every compiled program holds memory mappings of its code, and a process has at most
    vm.max_map_count (65530) of them: a long test session that kept every program crashed in XLA
    (SIGSEGV at about 65k mappings). Drop the in-memory caches when the count grows large; programs needed
    again come back from the persistent cache."""
    yield
    if _mapped_regions() > 30_000:
        import gc

        from vbi_jax import _traces

        jax.clear_caches()
        _traces.clear()
        gc.collect()


# The heaviest files first, longest first (the longest-processing-time rule; measured with `--durations`:
# each file's tests in seconds on this 2-core machine, set-up and compilation included), so that
# pytest-xdist (`--dist loadfile`: a file to one process) does not end on one long file while the other
# process idles; the rest keep their order, and every file keeps its own.
_HEAVY_FIRST = (
    "test_campaign_run.py",
    "test_sensitivity_reverse.py",
    "test_vehicle_dynamics.py",
    "test_verify.py",
    "test_shared_schedule.py",
    "test_coupled_model.py",
    "test_sensitivity.py",
    "test_prefix_sharing.py",
    "00b_train_on_embankment.ipynb",
    "test_bench.py",
    "test_lean_field.py",
    "01_coupled_analysis.ipynb",
    "02_timing_campaign.ipynb",
    "test_vehicle_statics.py",
    "03_sensitivities.ipynb",
    "test_coupled.py",
    "test_safety_standard.py",
    "test_contact_loss.py",
)


def pytest_configure(config):
    # pytest-xdist re-sorts the files by their number of tests (most first) unless told not to, which sent
    # the one-test files of 1-4 minutes (the reverse-mode test, the notebooks) to the end of the run: keep
    # the order above
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False
    xdist = getattr(config.option, "numprocesses", None) or getattr(config.option, "dist", "no") != "no"
    if _PIN and "PYTEST_XDIST_WORKER" not in os.environ and not xdist:
        from vbi_jax._jaxconfig import pin_to_one_cpu

        pin_to_one_cpu(0)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(_HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
