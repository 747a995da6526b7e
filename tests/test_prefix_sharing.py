"""The campaign's CPU execution model against full runs: scenarios one after the other with the
earthquake-free run shared up to each arrival (same peaks, flags and contact-loss times, to rounding), the
step count that is earthquake-free, the order scenarios are chunked in, and spawned single-threaded
worker processes (the same table as in-process)."""

import math

import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from helpers import tiny_campaign_toml

from vbi_jax.internal import quiet_steps
from vbi_jax.campaign import (
    load_config,
    order_for_sharing,
    prepare,
    run_campaign,
    run_chunk,
    run_worker_chunk,
    scenario_group,
    WORKER_XLA_FLAGS,
    worker_xla_flags,
)
from vbi_jax.scenario import scenario_motion, scenario_system
from vbi_jax.ground import ground_acceleration

TINY = tiny_campaign_toml("prefix", batch=7, mode="sequential")

# arrival times (s, t = 0 the first axle on the deck; the run starts at -0.3 s): long before the run starts
# (the record is over by then), shaking at the start (-0.5 s: no earthquake-free step, the next scenario
# must not continue it), during the settling run, at the entry, on the deck, just before the end and after
# it; the one during the settling run hard enough (2 g) to lose contact
ARRIVALS = [-5.0, -0.2, 0.0, 0.2, -0.5, 0.55, 3.0]
PGA = [0.2, 2.0, 0.2, 0.1, 0.3, 0.3, 0.3]


def _table():
    return pd.DataFrame(
        {
            "scenario_id": np.arange(7),
            "record": "synthetic",
            "seed": np.arange(7) + 3,
            "pga_g": PGA,
            "arrival_time_s": ARRIVALS,
            "speed_kmh": 120.0,
        }
    )


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("prefix")
    (d / "campaign.toml").write_text(TINY)
    _table().to_csv(d / "scenarios.csv", index=False)
    cfg = load_config(d / "campaign.toml")
    return d, cfg, prepare(cfg, _table())


@pytest.fixture(scope="module")
def both(setup):
    _, _, inputs = setup
    rows = order_for_sharing(_table())
    shared = run_chunk(rows, inputs, batch=7, mode="sequential", share_prefix=True)
    full = run_chunk(rows, inputs, batch=7, mode="sequential", share_prefix=False)  # every run from its start
    return rows, shared, full


def test_full_runs_equal_simulate(setup, both):
    from vbi_jax.coupled import simulate

    _, _, inputs = setup
    rows, _, full = both
    for i in (1, 3):  # shaking from the start; arriving on the deck
        r = rows.iloc[i]
        res = simulate(
            scenario_system(r, inputs), scenario_motion(r, inputs), t_end=0.6, dt=inputs.dt, en14363_evaluation=None
        )
        np.testing.assert_allclose(full.loc[i, "derailment_v1"], float(jnp.max(res.peaks.derailment)), rtol=1e-9)
        np.testing.assert_allclose(full.loc[i, "car_acc_lateral_v1"], float(res.peaks.car_acc_lateral[0]), rtol=1e-9)


def test_quiet_steps_are_exactly_earthquake_free():
    rng = np.random.default_rng(3)
    for _ in range(200):
        t0, dt = -rng.uniform(0.1, 3.0), rng.uniform(1e-3, 1e-2)
        arrival = rng.uniform(-4.0, 4.0)
        if rng.random() < 0.2:  # on the step grid: the tie goes to the earthquake
            arrival = t0 + dt * int(rng.integers(0, 300))
        k = quiet_steps(t0, dt, arrival, 10_000)
        assert 0 <= k <= 10_000
        # every RK stage of the first k steps and the field at their end lie before the arrival ...
        assert k == 0 or t0 + k * dt < arrival
        # ... and the next step's end does not (k is the largest such count)
        assert t0 + (k + 1) * dt >= arrival - 1e-6 * dt or k == 0
    assert quiet_steps(0.0, 0.01, math.inf, 50) == 50 and quiet_steps(0.0, 0.01, -1.0, 50) == 0


def test_motion_is_zero_over_the_quiet_steps(setup):
    _, _, inputs = setup
    row = _table().iloc[3]
    motion = scenario_motion(row, inputs)
    t0 = -10.0 / (120.0 / 3.6)
    k = quiet_steps(t0, inputs.dt, float(row["arrival_time_s"]), inputs.n_steps)
    ts = t0 + inputs.dt * np.concatenate([np.arange(k) + f for f in (0.0, 0.5, 1.0)])
    a = np.asarray(jnp.stack([ground_acceleration(motion, t) for t in ts]))
    assert k > 0 and np.all(a == 0.0)
    # the next step reaches the arrival (the synthetic record starts from zero: look one step further)
    assert t0 + (k + 1) * inputs.dt >= float(row["arrival_time_s"]) - 1e-9
    assert np.any(np.asarray(ground_acceleration(motion, t0 + (k + 2) * inputs.dt)) != 0.0)


def test_shared_prefix_equals_full_runs(both):
    rows, shared, full = both
    assert list(shared["scenario_id"]) == list(rows["scenario_id"])
    cols = [c for c in full.columns if full[c].dtype.kind == "f" and c not in rows.columns]
    assert len(cols) > 20
    a, b = shared[cols].to_numpy(float), full[cols].to_numpy(float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    both_finite = np.isfinite(a) & np.isfinite(b)
    scale = np.maximum(np.max(np.where(both_finite, np.abs(b), 0.0), axis=0), 1e-30)
    err = np.max(np.abs(np.subtract(a, b, out=np.zeros_like(a), where=both_finite)) / scale)
    assert err < 1e-9, err
    assert np.array_equal(np.isinf(a), np.isinf(b))
    assert list(shared["status"]) == list(full["status"])
    np.testing.assert_array_equal(shared["contact_loss_time_s"].to_numpy(), full["contact_loss_time_s"].to_numpy())


def test_the_2g_scenario_shaken_longest_loses_contact_and_the_others_do_not(both):
    rows, shared, _ = both
    hard = ((rows["pga_g"] > 1.0) & (rows["arrival_time_s"] < 0.0)).to_numpy()
    assert hard.sum() == 1
    lost = shared[hard].iloc[0]
    assert lost["status"] & 8 and lost["arrival_time_s"] < lost["contact_loss_time_s"] <= 0.6
    assert lost["min_wheel_load_kN"] < 0.0
    assert (shared[~hard]["status"] == 0).all()


def test_scenarios_are_chunked_by_group_and_arrival():
    df = pd.DataFrame(
        {
            "scenario_id": np.arange(6),
            "record": "synthetic",
            "arrival_time_s": [3.0, 1.0, 2.0, 0.0, 5.0, -1.0],
            "speed_kmh": [120.0, 100.0, 120.0, 100.0, 120.0, 100.0],
            "irregularity_seed": 0,
        }
    )
    out = order_for_sharing(df)
    assert sorted(out["scenario_id"]) == list(range(6))
    # groups in the order of their first row, arrival times ascending within a group
    assert list(out["scenario_id"]) == [2, 0, 4, 5, 3, 1]
    assert scenario_group(df.iloc[0]) == scenario_group(df.iloc[2]) != scenario_group(df.iloc[1])


def test_worker_flags():
    assert worker_xla_flags("") == WORKER_XLA_FLAGS
    # the user's own setting of a flag is kept
    got = worker_xla_flags("--xla_cpu_multi_thread_eigen=true --foo=1 --xla_backend_optimization_level=0")
    assert got.split() == ["--xla_cpu_multi_thread_eigen=true", "--foo=1", "--xla_backend_optimization_level=0"]
    # a token that is not a --flag is dropped: XLA would ignore every flag after it
    with pytest.warns(UserWarning, match="intra_op_parallelism_threads"):
        got = worker_xla_flags("intra_op_parallelism_threads=1 --xla_dump_to=d")
    assert got.split() == [
        "--xla_dump_to=d",
        "--xla_cpu_multi_thread_eigen=false",
        "--xla_backend_optimization_level=2",
    ]


def test_a_worker_prepares_once_and_runs_each_chunk_at_its_campaign_step(setup, monkeypatch):
    # `run_worker_chunk` on one configuration: one set-up, one record and prefix cache over its chunks, and
    # each chunk at the step it is given, without changing the cached inputs
    import vbi_jax.campaign._workers as workers

    _, cfg, inputs = setup
    prepared, seen = [], []
    monkeypatch.setattr(workers, "_WORKER_SETUPS", {})
    monkeypatch.setattr(workers, "prepare", lambda c, rows: prepared.append(len(rows)) or inputs)
    monkeypatch.setattr(workers, "run_chunk", lambda rows, inp, **kw: seen.append((inp, kw)) or rows)
    rows = _table()
    for dt, n_steps, size in ((0.005, 120, 1), (0.004, 150, 3), (0.005, 120, 1)):
        assert run_worker_chunk(rows, cfg, dt, n_steps, 1e-5, 7, size, "shared", False) is rows
    assert prepared == [7]
    assert [(i.dt, i.n_steps, i.en14363_size) for i, _ in seen] == [(0.005, 120, 1), (0.004, 150, 3), (0.005, 120, 1)]
    assert seen[0][0] is seen[2][0] and (inputs.dt, inputs.n_steps) != (0.004, 150)
    assert seen[0][0].system is inputs.system
    kw = [k for _, k in seen]
    assert all(k["prefixes"] is kw[0]["prefixes"] and k["caches"] is kw[0]["caches"] for k in kw)
    assert [(k["batch"], k["mode"], k["share_prefix"], k["drift_tolerance"]) for k in kw] == [
        (7, "shared", False, 1e-5)
    ] * 3


def test_every_flag_of_the_session_reaches_xla(tmp_path):
    # XLA's parser ignores every flag after a token that is not a --flag: with this session's XLA_FLAGS
    # (the workers', and the test compile flags of conftest.py) and a dump directory last, XLA must dump
    import os
    import subprocess
    import sys

    assert all(p.startswith("--") for p in os.environ["XLA_FLAGS"].split()), os.environ["XLA_FLAGS"]
    env = dict(
        os.environ, XLA_FLAGS=os.environ["XLA_FLAGS"] + f" --xla_dump_to={tmp_path / 'dump'}", JAX_PLATFORMS="cpu"
    )
    subprocess.run(
        [sys.executable, "-c", "import jax; jax.jit(lambda x: 2 * x)(1.0)"], env=env, check=True, timeout=120
    )
    assert any((tmp_path / "dump").iterdir())


def test_worker_processes_give_the_in_process_table(setup, both, tmp_path):
    # two chunks of the compiled shape above, one per worker: the workers' single-threaded XLA flags are the
    # test session's (conftest), so they load the program compiled here from the persistent cache
    d, _, inputs = setup
    rows, shared, _ = both
    more = rows.assign(scenario_id=rows["scenario_id"] + 7, seed=rows["seed"] + 20)
    table = pd.concat([rows, more], ignore_index=True)
    (tmp_path / "campaign.toml").write_text(TINY)
    table.to_csv(tmp_path / "scenarios.csv", index=False)
    expected = pd.concat([shared, run_chunk(order_for_sharing(more), inputs, batch=7, mode="sequential")])
    expected = expected.set_index("scenario_id")
    pooled = run_campaign(
        load_config(tmp_path / "campaign.toml"), tmp_path / "pooled", progress=False, workers=2, mode="sequential"
    )
    got = pooled.set_index("scenario_id").loc[expected.index]
    cols = [c for c in shared.columns if c.startswith(("derailment_v", "offload_v", "car_acc_", "midspan_"))]
    np.testing.assert_allclose(got[cols].to_numpy(float), expected[cols].to_numpy(float), rtol=1e-9)
    assert list(got["status"]) == list(expected["status"])
    assert (tmp_path / "pooled" / "timing.jsonl").read_text().count("\n") == 2
