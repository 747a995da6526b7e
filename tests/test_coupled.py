"""The coupled train-bridge solver on small cases: the embankment-deck transition, failure reporting, bad
input, batching. (Its checks against independent references are verification cases: see test_verify.py.)"""

import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax import Status, status_text
from vbi_jax.coupled import build_coupled_system, simulate
from helpers import SMALL_BRIDGE, small_bridge_system

# The quasi-static crossing (weight, static FE deflection, constraint) and the production path against an
# adaptive integrator are registered verification cases ("coupled-static", "coupled-paths"): they run in
# tests/test_verify.py through the same machinery as `vbi-jax verify`.


@pytest.fixture(scope="module")
def curved_small():
    return small_bridge_system(n_vehicles=2, n_modes=6, irregularity=True, approach_length=15.0)


def test_embankment_to_deck_transition_is_smooth(curved_small):
    # the first wheelset enters the deck at t = 0: its normal force has no jump beyond the step-to-step
    # variation of the surrounding run
    system = curved_small
    res = simulate(system, t_end=0.5, save_every=1, en14363_evaluation=None)  # peaks and history only
    t = np.asarray(res.history["time_s"])
    P = np.asarray(res.history["wheel_load"])[:, 0, 0]
    dP = np.abs(np.diff(P))
    at = int(np.argmin(np.abs(t)))
    window = dP[max(at - 100, 0) : at + 100]
    assert dP[at - 2 : at + 2].max() <= 2.0 * np.percentile(window, 99)


def test_failure_is_reported_not_raised(curved_small):
    # a step far above the stability limit: non-finite state, flagged in the status
    res = simulate(curved_small, t_end=0.2, dt=0.05, en14363_evaluation=None)
    assert int(res.status) & Status.NONFINITE
    assert "non-finite" in status_text(res.status)


def test_bad_inputs():
    with pytest.raises(vbi_jax.VbiInputError, match="speed"):
        build_coupled_system(SMALL_BRIDGE, n_modes=2, speed=-1.0)
