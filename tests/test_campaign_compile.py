"""A campaign in a pool of worker processes on a persistent compilation cache: each program written to the
cache once (one key per program), the results of a cold and a warm pool equal to the chunks run in this
process; and a pool's rows run again as tasks of their own."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from helpers import tiny_campaign_toml

from vbi_jax._traces import TRACE_FOLDER
from vbi_jax.campaign import load_config, run_campaign
from vbi_jax.campaign._programs import _stack


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("compile")
    (d / "campaign.toml").write_text(tiny_campaign_toml("compile", batch=4, mode="shared"))
    # two groups of the shared mode (120 km/h: shared batches; one row at 100 km/h: the exact path)
    pd.DataFrame(
        {
            "scenario_id": np.arange(9),
            "record": "synthetic",
            "seed": np.arange(9),
            "pga_g": 0.1,
            "arrival_time_s": np.linspace(-0.5, 0.3, 9),
            "speed_kmh": [120.0] * 8 + [100.0],
        }
    ).to_csv(d / "scenarios.csv", index=False)
    return d


@pytest.fixture(scope="module")
def pool_cache_dir(tmp_path_factory):
    """The pool tests' persistent compilation cache: the first test compiles into it (cold), the next loads
    from it (the rows run again are the subject there, not the compile)."""
    return tmp_path_factory.mktemp("pool") / "cache"


@pytest.fixture
def pool_cache(pool_cache_dir):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(pool_cache_dir))
    yield pool_cache_dir
    jax.config.update("jax_compilation_cache_dir", old)


@pytest.fixture
def cache_dir(tmp_path):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "cache"))
    yield tmp_path / "cache"
    jax.config.update("jax_compilation_cache_dir", old)


def _peaks(df):
    return df.sort_values("scenario_id")[["derailment_v1", "offload_v1", "car_acc_lateral_v1"]].to_numpy(float)


#: the traces a shared-mode campaign keeps (`vbi_jax._traces`): its two programs, the linearisation (which the
#: steady-curving check reads too) and its shapes (what the shared batch's program is compiled from) and the
#: earthquake-free carry's shape
_PROGRAM_TRACES = [
    "prefix_start",
    "run_sequential",
    "shared_production_run",
    "vehicle_linearisation",
    "vehicle_linearisation_shape",
]


def _traces_kept(cache_dir) -> list[str]:
    return sorted(p.name.rsplit("-", 1)[0] for p in (cache_dir / TRACE_FOLDER).glob("*.pkl"))


def test_a_pool_writes_each_program_once_and_a_warm_pool_gives_the_in_process_results(tiny, pool_cache):
    cache_dir = pool_cache
    assert not cache_dir.exists() or not any(cache_dir.iterdir())  # cold: the first test of the module to use it
    cfg = load_config(tiny / "campaign.toml")
    cold = run_campaign(cfg, tiny / "cold", progress=False, workers=2)  # the compile phase writes the programs
    # the shared batch and the exact path: each under one key (the workers' programs are the same)
    entries = sorted(p.name.rsplit("-", 2)[0] for p in cache_dir.iterdir() if p.name.endswith("-cache"))
    assert entries.count("jit_shared_production_run") == 1
    assert entries.count("jit_run_sequential") == 1
    # their traces kept beside the cache (`vbi_jax._traces`): the programs, the linearisation and the
    # prefix's shape, each once
    assert _traces_kept(cache_dir) == _PROGRAM_TRACES
    warm = run_campaign(cfg, tiny / "warm", progress=False, workers=2)  # every worker loads them first
    entries = sorted(p.name.rsplit("-", 2)[0] for p in cache_dir.iterdir() if p.name.endswith("-cache"))
    assert entries.count("jit_shared_production_run") == 1 and entries.count("jit_run_sequential") == 1
    assert _traces_kept(cache_dir) == _PROGRAM_TRACES  # loaded, not traced again
    here = run_campaign(cfg, tiny / "here", progress=False, workers=1)
    np.testing.assert_allclose(_peaks(cold), _peaks(here), rtol=1e-9)
    np.testing.assert_allclose(_peaks(warm), _peaks(here), rtol=1e-9)
    assert cold.attrs["throughput"]["workers"] == 2 and cold.attrs["throughput"]["n_scenarios"] == 9


def test_a_pool_runs_its_rows_again_as_tasks_of_their_own(tiny, pool_cache):
    # a drift tolerance no run meets: every row of the shared batches runs again on the exact path, in the
    # pool as tasks of their own (split over the workers), in this process inside its chunk (the tolerance is
    # an argument of the programs, which the previous test compiled: loaded here)
    cfg = load_config(tiny / "campaign.toml")
    pooled = run_campaign(cfg, tiny / "again_pooled", progress=False, workers=2, drift_tolerance=1e-12)
    here = run_campaign(cfg, tiny / "again_here", progress=False, workers=1, drift_tolerance=1e-12)
    a, b = pooled.sort_values("scenario_id"), here.sort_values("scenario_id")
    assert len(a) == 9
    np.testing.assert_allclose(_peaks(a), _peaks(b), rtol=1e-9)
    assert (a["status"].to_numpy() == b["status"].to_numpy()).all()
    shared = a["speed_kmh"].to_numpy() == 120.0  # the rows of the shared batches
    assert np.all(a["schedule_run_again"].to_numpy()[shared] == 1.0)
    np.testing.assert_array_equal(a["schedule_offset_m"].to_numpy(), b["schedule_offset_m"].to_numpy())
    # without the row at 100 km/h no chunk leaves rows to the exact path: the workers do not build it ahead,
    # the first chunk's reruns build it (one task), then the others run: the same rows, the same results
    d = tiny / "shared_only"
    d.mkdir()
    (d / "campaign.toml").write_text((tiny / "campaign.toml").read_text())
    pd.read_csv(tiny / "scenarios.csv").iloc[:8].to_csv(d / "scenarios.csv", index=False)
    lazy = run_campaign(load_config(d / "campaign.toml"), d / "out", progress=False, workers=2, drift_tolerance=1e-12)
    c = lazy.sort_values("scenario_id")
    assert len(c) == 8 and np.all(c["schedule_run_again"].to_numpy() == 1.0)
    np.testing.assert_allclose(_peaks(c), _peaks(b.iloc[:8]), rtol=1e-9)
    assert (c["status"].to_numpy() == b["status"].to_numpy()[:8]).all()


class _FakeFuture:
    def result(self):
        return 0.0


class _FakePool:
    """What `_PoolExecutor` submits, recorded (nothing runs)."""

    def __init__(self):
        self.tasks = []

    def submit(self, fn, *args, **kwargs):
        self.tasks.append((fn.__name__, kwargs))
        return _FakeFuture()


def _sharing_rows(speeds):
    return pd.DataFrame({"scenario_id": np.arange(len(speeds)), "record": "synthetic", "speed_kmh": speeds})


def test_the_programs_are_built_once_per_worker_on_a_warm_cache_and_once_each_on_a_cold_one(cache_dir):
    from vbi_jax.campaign import _run

    class Settings:
        programs_key = "a-key-no-campaign-has"
        resolved_mode = "shared"
        batch = 4

        cfg, prepared = None, b""

        def worker_args(self, rows):
            return (rows,)

    shared_only, with_small_group = _sharing_rows([120.0] * 8), _sharing_rows([120.0] * 8 + [100.0])
    cold = _run._PoolExecutor(3)
    cold.pool = _FakePool()
    cold.start_programs(Settings(), shared_only, speeds_kmh=[120.0])
    cold.start_programs(Settings(), shared_only, speeds_kmh=[120.0])  # once: a second call submits nothing
    # the program the chunks wait for, then the steady-curving check (the next idle worker's, so that the
    # parent compiles nothing meanwhile); no exact path: no chunk leaves rows to it (the rows a schedule
    # does not fit build it when they run again)
    assert [(n, k.get("program")) for n, k in cold.pool.tasks] == [
        ("compile_worker_program", "shared"),
        ("steady_curving_table", None),
    ]
    assert cold.compiling and cold.steady_table() == 0.0  # the worker's table (here the fake's result)
    assert cold.programs == ("shared",)
    # a group too small for a shared batch (one row at 100 km/h) runs on the exact path: built ahead too
    small = _run._PoolExecutor(3)
    small.pool = _FakePool()
    small.start_programs(Settings(), with_small_group, speeds_kmh=[100.0, 120.0])
    assert [(n, k.get("program")) for n, k in small.pool.tasks] == [
        ("compile_worker_program", "shared"),
        ("steady_curving_table", None),
        ("compile_worker_program", "exact"),
    ]

    class WarmSettings(Settings):
        programs_key = "warm-key"

    cache_dir.mkdir(parents=True, exist_ok=True)
    _run.record_time(f"campaign-programs:{WarmSettings.programs_key}", 1.0)  # a compile phase finished
    warm = _run._PoolExecutor(3)
    warm.pool = _FakePool()
    warm.start_programs(WarmSettings(), shared_only, speeds_kmh=[120.0])
    assert [(n, k["programs"]) for n, k in warm.pool.tasks] == [("load_worker_programs", ("shared",))] * 3
    assert not warm.compiling and warm.steady_table() is None  # the parent loads the check's program itself


def test_the_programs_key_follows_the_package_source(tmp_path):
    # changed code traces other programs: a campaign after an edit or an upgrade compiles them once again
    from vbi_jax._traces import source_fingerprint

    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    first = source_fingerprint(tmp_path / "pkg")
    source_fingerprint.cache_clear()
    assert source_fingerprint(tmp_path / "pkg") == first  # the same files, the same digest
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 3\n")
    source_fingerprint.cache_clear()
    assert source_fingerprint(tmp_path / "pkg") != first
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    (tmp_path / "pkg" / "notes.txt").write_text("not a source")
    source_fingerprint.cache_clear()
    assert source_fingerprint(tmp_path / "pkg") == first  # only the Python sources count


def test_a_chunks_reruns_go_before_the_next_chunk_and_are_merged_into_it():
    import concurrent.futures as cf

    from vbi_jax.campaign import _run

    def table(rows, again):
        return pd.DataFrame(
            {
                "scenario_id": rows["scenario_id"].to_numpy(),
                "derailment_v1": np.where(again, -1.0, 0.5),  # -1: a shared result to be replaced
                "schedule_offset_m": 0.3,
                "schedule_run_again": again.astype(float),
                "status": 0,
            }
        )

    class Pool:
        def __init__(self):
            self.tasks = []

        def submit(self, fn, rows, mode=None, defer_reruns=False):
            self.tasks.append((list(rows["scenario_id"]), mode))
            again = rows["scenario_id"].to_numpy() % 3 == 0 if defer_reruns else np.zeros(len(rows), bool)
            out = table(rows, again)
            if mode == "sequential":  # the exact path: its own result, no shared batch
                out["derailment_v1"] = rows["scenario_id"].to_numpy() / 10.0
                out["schedule_offset_m"] = np.nan
                out["schedule_run_again"] = np.nan
            fut = cf.Future()
            fut.set_result(out)
            return fut

    class Settings:
        resolved_mode = "shared"

        class inputs:
            sensitivity = None

        def worker_args(self, rows, mode=None):
            return (rows, mode)

    ex = _run._PoolExecutor(2)
    ex.pool, ex.settings = Pool(), Settings()
    ex.programs = ("shared", "exact")  # the exact path built ahead
    rows = pd.DataFrame({"scenario_id": np.arange(12)})
    chunks = [(i, rows.iloc[4 * i : 4 * i + 4]) for i in range(3)]
    got = {i: df for i, df, _ in ex._run_chunks(chunks)}
    # two chunks in flight; chunk 0's reruns (rows 0 and 3, a part each over the 2 workers), then chunk 1's
    # (row 6), before chunk 2
    assert ex.pool.tasks == [
        ([0, 1, 2, 3], None),
        ([4, 5, 6, 7], None),
        ([0], "sequential"),
        ([3], "sequential"),
        ([6], "sequential"),
        ([8, 9, 10, 11], None),
        ([9], "sequential"),
    ]
    assert sorted(got) == [0, 1, 2]
    # not built ahead: the first reruns are one task, which builds it; the next chunk goes on meanwhile,
    # the other reruns wait for it
    lazy = _run._PoolExecutor(2)
    lazy.pool, lazy.settings = Pool(), Settings()
    lazy.programs = ("shared",)
    again = {i: df for i, df, _ in lazy._run_chunks(chunks)}
    assert lazy.pool.tasks == [
        ([0, 1, 2, 3], None),
        ([4, 5, 6, 7], None),
        ([0, 3], "sequential"),
        ([8, 9, 10, 11], None),
        ([6], "sequential"),
        ([9], "sequential"),
    ]
    for i in range(3):
        pd.testing.assert_frame_equal(again[i], got[i])
    merged = got[0]
    np.testing.assert_array_equal(merged["derailment_v1"], [0.0, 0.5, 0.5, 0.3])  # the exact results in
    np.testing.assert_array_equal(merged["schedule_offset_m"], [0.3] * 4)  # the shared batch's offsets kept
    np.testing.assert_array_equal(merged["schedule_run_again"], [1.0, 0.0, 0.0, 1.0])


def test_an_exact_call_stacks_a_groups_repeated_arrays_once():
    # a group's system is one rail table and one set of modes in every row (`scenario_system` replaces the
    # speed only): a slot's next call takes their stack again while they are the same arrays
    big, small = jnp.arange(5000.0), jnp.arange(3.0)
    rows = [{"big": big, "small": small, "speed": jnp.asarray(v)} for v in (30.0, 31.0, 32.0)]
    plain = _stack(rows)
    first = _stack(rows, "test")
    for k in plain:
        np.testing.assert_array_equal(first[k], plain[k])
        assert first[k].dtype == plain[k].dtype and first[k].weak_type == plain[k].weak_type
    again = _stack(rows[::-1], "test")
    assert again["big"] is first["big"]  # the same array in every row: stacked once
    assert again["small"] is not first["small"]  # below REPEATED_LEAF_SIZE: stacked each time
    np.testing.assert_array_equal(again["speed"], [32.0, 31.0, 30.0])
    other = jnp.arange(5000.0) + 0.0  # another array of equal values: its own stack
    assert _stack([{"big": other, "small": small, "speed": jnp.asarray(1.0)}] * 3, "test")["big"] is not first["big"]
    assert _stack(rows, "test")["big"] is not first["big"]  # only the slot's last call's stacks are kept


def test_the_linearisation_placeholder_has_the_linearisations_types_and_commitment():
    # the shared batch's program is compiled from it while another worker computes the linearisation: an
    # argument of another type, weak type or commitment would lower to another module (another cache entry)
    from helpers import small_bridge_system

    from vbi_jax.coupled import jitted_linearisation, linearisation_placeholder

    system = small_bridge_system(n_vehicles=1, n_modes=4, approach_length=5.0)
    real, held = jitted_linearisation(system), linearisation_placeholder(system)
    assert jax.tree_util.tree_structure(real) == jax.tree_util.tree_structure(held)
    pairs = list(zip(jax.tree_util.tree_leaves(real), jax.tree_util.tree_leaves(held)))
    assert len(pairs) > 10
    for a, b in pairs:
        assert jax.typeof(a) == jax.typeof(b) and a.weak_type == b.weak_type
        assert a.committed == b.committed and a.sharding == b.sharding
        assert not np.any(np.asarray(b))
    assert np.any(np.asarray(real.q_ref))


def test_one_linearisation_program_for_every_bridge_train_length_and_irregularity():
    # the linearisation depends on the vehicle, the speed and the track's curve and cant (steady curving on
    # smooth rails): systems that differ in their bridge's modes, their train's length and their irregularity
    # sample run one program, whose result equals the linearisation traced inline on the irregular track
    from helpers import small_bridge_system

    from vbi_jax._traces import _PROGRAMS
    from vbi_jax.coupled import jitted_linearisation
    from vbi_jax.coupled._system import linearisation_of

    systems = [
        small_bridge_system(n_vehicles=1, n_modes=4, approach_length=5.0),
        small_bridge_system(n_vehicles=2, n_modes=6, approach_length=15.0),
        small_bridge_system(n_vehicles=1, n_modes=4, approach_length=10.0, irregularity=False),
    ]
    assert len({jax.tree_util.tree_leaves(s.modal)[0].shape for s in systems}) == 2  # the systems differ
    assert systems[0].track.irregularity is not None  # the inline reference below sees its irregular rails
    before = {k for k in _PROGRAMS if k}
    lins = [jitted_linearisation(s) for s in systems]
    assert len({k for k in _PROGRAMS if k} - before) <= 1  # one program (none where an earlier test built it)
    for system, lin in zip(systems, lins):
        inline = jax.jit(linearisation_of)(system.train.vehicle, system.track, system.train.speed)
        for a, b in zip(jax.tree_util.tree_leaves(lin), jax.tree_util.tree_leaves(inline)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-12 * np.abs(b).max())
    # the linearisation does depend on what it is given: another speed, another state
    other = jitted_linearisation(eqx.tree_at(lambda s: s.train.speed, systems[0], systems[0].train.speed + 5.0))
    assert not np.allclose(np.asarray(other.q_ref), np.asarray(lins[0].q_ref))
