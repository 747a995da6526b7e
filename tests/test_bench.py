"""The benchmark's own measures on a small model: the campaign program's memory does not grow with the step
count, and XLA's count of the field's arithmetic is close to the benchmark's estimate of the minimum."""

import pytest

import vbi_jax  # noqa: F401
from vbi_jax._bench import batch_memory, field_flops, minimum_flops
from vbi_jax.bridge import BridgeSpec
from vbi_jax.coupled import build_coupled_system


@pytest.fixture(scope="module")
def small():
    spec = BridgeSpec(max_deck_element=6.0, pier_elements=4)
    return build_coupled_system(spec, n_vehicles=1, n_modes=4, approach_length=15.0)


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
