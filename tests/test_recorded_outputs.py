"""The coupled solver's outputs on the small test system, against recorded values (tests/data/recorded/*.json).

The recorded values pin the fixed-step loop, its observers and the vector field: peaks, statuses, contact
losses, the EN 14363 peaks and final states of a production run with and without an earthquake, a history,
a shared-schedule batch, an exact-vehicle run, the smooth (KS) measures and the adaptive reference path.
A restructuring of the solver keeps every value to 1e-10 of the largest value of its array (a reordering of the
arithmetic that XLA's fusion choices bring changes a run's final state by about 1e-12; the constraint
residuals g_N, round-off themselves, to 1e-10 of 10 um). The values were
computed by the code whose behaviour they pin; a change that means to change the numbers records them again
(`VBI_RECORD=1 python -m pytest tests/test_recorded_outputs.py`) and says why in its commit.

The cases count every vehicle's peaks over the whole run (`PeakWindow.whole_run()`); the `*_deck` cases pin
the default window, each vehicle's passage of the deck.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import jax
import numpy as np
import pytest

import vbi_jax  # noqa: F401  (float64)
from vbi_jax.coupled import PeakWindow, simulate, simulate_reference, simulate_shared
from vbi_jax.sensitivity import smooth_response, window_start
from helpers import small_bridge_motion, small_bridge_system

DATA = Path(__file__).parent / "data" / "recorded"
RTOL = 1e-10
#: the adaptive reference path's final state and step count: its step-size control (rtol = atol = 1e-6 of the
#: scaled state) turns the rounding of its compiled program into another sequence of steps, so they are pinned
#: to the controller's tolerance, not to round-off: on another x86-64 CPU (AVX2, no AVX-512), the code
#: unchanged, 323 steps instead of 318 and the final state within 1.25e-6 of its largest value (its peaks and
#: statuses bit for bit as recorded)
REFERENCE_FINAL_RTOL = 1e-5
REFERENCE_STEPS_RTOL = 0.05
#: the scale below which a constraint residual (m) is round-off: 1e-10 of it is 1e-15 m, a few units in the
#: last place of the wheel radius the gap is formed from (1.2e-16 m between two x86-64 CPUs, the code unchanged)
GAP_SCALE_M = 1e-5
RECORD = os.environ.get("VBI_RECORD", "0") == "1"
#: the whole run's window of the cases recorded before the deck window existed
RUN = PeakWindow.whole_run()


@pytest.fixture(scope="module")
def system():
    return small_bridge_system(n_vehicles=2, n_modes=6, approach_length=15.0)


@pytest.fixture(scope="module")
def motion():
    return small_bridge_motion(seed=2, duration=4.0, pga_horizontal=2.0).without_metadata().with_arrival(0.5)


def _arrays(tree) -> dict:
    """The array leaves of `tree` by their key path, as nested lists of floats (inf and nan kept as text)."""
    out = {}
    for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
        if leaf is None:
            continue
        out[jax.tree_util.keystr(path)] = np.asarray(leaf, dtype=float).tolist()
    return out


def _check(name: str, tree, final_rtol: float = RTOL, steps_rtol: float = RTOL) -> None:
    got = _arrays(tree)
    path = DATA / f"{name}.json"
    if RECORD:
        DATA.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(got, indent=0, sort_keys=True) + "\n")
        return
    want = json.loads(path.read_text())
    assert sorted(got) == sorted(want), f"{name}: leaves differ: {sorted(set(got) ^ set(want))}"
    for key in want:
        a, b = np.asarray(got[key], dtype=float), np.asarray(want[key], dtype=float)
        assert a.shape == b.shape, f"{name}{key}: shape {a.shape} against {b.shape}"
        same_inf = np.array_equal(np.isinf(a), np.isinf(b)) and np.array_equal(np.isnan(a), np.isnan(b))
        assert same_inf, f"{name}{key}: infinities or NaNs differ"
        fin = np.isfinite(b)
        if not fin.any():
            continue
        scale = max(float(np.max(np.abs(b[fin]))), GAP_SCALE_M if "gap" in key else 1e-300)
        err = float(np.max(np.abs(a[fin] - b[fin]))) / scale
        rtol = final_rtol if "final_state" in key else steps_rtol if "n_steps" in key else RTOL
        assert err <= rtol, f"{name}{key}: {err:.3g} of its largest value from the recorded output"


def _summary(res):
    return {
        "peaks": res.peaks,
        "status": res.status,
        "contact_loss": (res.contact_loss_time, res.contact_loss_vehicle, res.contact_loss_wheel),
        "contact_loss_vehicle_time": res.contact_loss_vehicle_time,
        "en14363": res.en14363,
        "final_state": res.final_state,
    }


def test_production_run_under_an_earthquake(system, motion):
    _check("production_earthquake", _summary(simulate(system, motion, peak_window=RUN)))


def test_production_run_without_an_earthquake(system):
    _check("production_quiet", _summary(simulate(system, None, en14363_evaluation=None, peak_window=RUN)))


def test_production_history(system, motion):
    res = simulate(system, motion, save_every=40, en14363_evaluation=None, peak_window=RUN)
    keep = ("time_s", "midspan_vertical_m", "midspan_radial_m", "car_acc_vertical", "wheel_load", "gap_m")
    _check("production_history", {k: res.history[k] for k in keep})


def test_shared_schedule_batch(system, motion):
    motions = jax.tree_util.tree_map(
        lambda *x: np.stack(x), motion, motion.with_arrival(-1.0), motion.with_arrival(2.0)
    )
    res, offset = simulate_shared(system, motions, peak_window=RUN)
    _check("shared_batch", {**_summary(res), "schedule_offset": offset})


def test_exact_vehicle_run(system, motion):
    t0 = float(system.start_time())
    res = simulate(system, motion, t_end=t0 + 1.5, vehicle_model="exact", en14363_evaluation=None, peak_window=RUN)
    _check("exact_vehicle", _summary(res))


def test_smooth_response(system, motion):
    n = 900
    res = smooth_response(system, motion, n_steps=n, k_start=window_start(system, n), window=RUN)
    _check("smooth_response", res)


def test_reference_path(system, motion):
    t0 = float(system.start_time())
    res = simulate_reference(system, motion, t_end=t0 + 0.4, save_dt=4e-3, en14363_evaluation=None, peak_window=RUN)
    _check(
        "reference_path",
        {**_summary(res), "n_steps": res.history["n_steps"]},
        REFERENCE_FINAL_RTOL,
        REFERENCE_STEPS_RTOL,
    )


def test_production_run_deck_window(system, motion):
    _check("production_earthquake_deck", _summary(simulate(system, motion)))


def test_production_run_without_an_earthquake_deck_window(system):
    _check("production_quiet_deck", _summary(simulate(system, None, en14363_evaluation=None)))


def test_shared_schedule_batch_deck_window(system, motion):
    motions = jax.tree_util.tree_map(
        lambda *x: np.stack(x), motion, motion.with_arrival(-1.0), motion.with_arrival(2.0)
    )
    res, offset = simulate_shared(system, motions)
    _check("shared_batch_deck", {**_summary(res), "schedule_offset": offset})


def test_smooth_response_deck_window(system, motion):
    n = 900
    res = smooth_response(system, motion, n_steps=n, k_start=window_start(system, n))
    _check("smooth_response_deck", res)
