"""The benchmark's own measures on a small model: the campaign program's memory does not grow with the step
count, and XLA's count of the field's arithmetic is close to the benchmark's estimate of the minimum."""

import pytest

import vbi_jax  # noqa: F401
from vbi_jax._verbs._bench import balanced_shares
from vbi_jax._verbs._bench_case import batch_memory, field_flops, minimum_flops, scipy_bdf
from helpers import small_bridge_system


@pytest.fixture(scope="module")
def small():
    return small_bridge_system(n_vehicles=1, n_modes=4, approach_length=15.0)


def test_batch_memory_is_independent_of_the_step_count(small):
    short, long = batch_memory(2, 40, small), batch_memory(2, 4000, small)
    assert long["temp_bytes"] == short["temp_bytes"]
    assert long["per_scenario_mib"] == pytest.approx(short["per_scenario_mib"], rel=1e-12)
    assert short["temp_bytes"] > 0


def test_field_arithmetic_is_near_the_minimum(small):
    # XLA counts every flop it will execute; the estimate counts what the equations need. The field may do
    # somewhat more (dense small products, the unused T projection), not several times more.
    xla = field_flops(small, None)
    est = minimum_flops(small.n_vehicles, small.n_modes)["total"]
    assert 0.7 * est < xla < 2.5 * est, (xla, est)


@pytest.mark.parametrize("n_chunks, workers", [(4, 2), (8, 2), (12, 3), (6, 3), (7, 2)])
def test_balanced_shares_give_every_worker_the_same_work(n_chunks, workers):
    # a timing campaign's chunks, sorted by arrival, cost about linearly less the later they lie
    shares = balanced_shares(n_chunks, workers)
    assert sorted(i for sh in shares for i in sh) == list(range(n_chunks))
    assert len(shares) == workers
    cost = [10.0 - 1.0 * j for j in range(n_chunks)]
    totals = [sum(cost[i] for i in sh) for sh in shares]
    if n_chunks % (2 * workers) == 0:
        assert max(totals) - min(totals) < 1e-12
    else:  # an odd pair or chunk left over: within one pair's cost
        assert max(totals) - min(totals) <= cost[0] + cost[-1] + 1e-12


def test_scipy_bdf_cost_read_at_growing_windows_of_one_run(small):
    # one BDF run, its cost read at each window's end: non-negative, growing with the window, the last the
    # whole run's; and BDF solves the production path's equations (final vehicle state close to RK4's)
    t = 0.08
    out = scipy_bdf(small, None, t, checkpoints=(0.02, 0.04), production_s_per_simulated_s=0.5)
    w = out["windows"]
    assert [x["window_s"] for x in w] == pytest.approx([0.02, 0.04, t])
    costs, steps = [x["bdf_s"] for x in w], [x["bdf_steps"] for x in w]
    assert all(c >= 0.0 for c in costs) and costs == sorted(costs)
    assert costs[-1] == out["bdf_s"] and steps[-1] == out["bdf_steps"] and steps == sorted(steps)
    assert out["bdf_status"] == 0 and out["bdf_jacobian_calls"] >= 1
    assert w[-1]["speedup_vs_scipy_bdf"] == pytest.approx(out["bdf_s"] / (t * 0.5))
    assert out["bdf_marginal_s_per_simulated_s"] == pytest.approx((costs[-1] - costs[1]) / (t / 2))
    assert out["final_state_relative_difference"] < 1e-3
