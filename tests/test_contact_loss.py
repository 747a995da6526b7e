"""Loss of wheel-rail contact triggered on purpose: a vertical ground acceleration step of 10 g downwards.

Closed form: at the step the suspension is still at its static deflection (and the deck near the abutment,
where the train is, moves with the ground), so each wheelset loses its m_w a at once: the normal forces of
its two wheels drop by m_w a / cos(cant) together (the contact normals lean with the cant), m_w the
wheelset mass, a the step. With a = 10 g, m_w a / 2 exceeds every wheel's static load, so every wheel loses
contact at the first sample after the step; the run reports that time (within one step), the first wheel in
the train's order (vehicle 1, wheel 1), and the statistics count the scenario as exceeding every wheel-load
limit."""

import numpy as np
import pandas as pd
import pytest

from vbi_jax._constants import GRAVITY
from vbi_jax.campaign import counted_results, exceedance_table
from vbi_jax.coupled import simulate
from vbi_jax.ground import GroundMotion
from helpers import small_bridge_system

STEP = 10.0 * GRAVITY  # m/s^2, downwards
DT = 5e-3


@pytest.fixture(scope="module")
def lifted():
    system = small_bridge_system(n_vehicles=1, n_modes=4, approach_length=10.0, irregularity=False)
    t_arrival = 0.1 - 1e-7  # just before the sample at 0.1 s: it sees the whole step, the state not yet moved
    acc = np.zeros((3, 200))
    acc[2] = -STEP
    motion = GroundMotion(acc, 0.005, t_start=t_arrival)
    res = simulate(system, motion, t_end=t_arrival + 0.03, dt=DT, save_every=1, en14363_evaluation=None)
    return system, t_arrival, res


def test_contact_loss_time_vehicle_and_wheel_against_the_closed_form(lifted):
    system, t_arrival, res = lifted
    t = np.asarray(res.history["time_s"])
    P = np.asarray(res.history["wheel_load"])[:, 0, :]  # (samples, 8) of the one vehicle
    after = int(np.searchsorted(t, t_arrival))
    before = after - 1
    assert t[after] - t_arrival < 1e-6
    m_w = float(system.train.vehicle.wheelset_mass)
    cant = float(system.track.cant)
    # each wheelset's two normal forces drop by m_w a / cos(cant) at the step (measured within 6e-4)
    drop = (P[after] - P[before]).reshape(4, 2).sum(axis=1)
    np.testing.assert_allclose(drop, -m_w * STEP / np.cos(cant), rtol=2e-3)
    assert np.all(P[before] > 0.0) and np.all(0.5 * m_w * STEP > P[before])
    assert np.all(P[after] <= 0.0)
    # the loss: at the first sample after the step, within one step of the closed form's time t_arrival
    t_loss = float(res.contact_loss_time)
    assert t_arrival <= t_loss <= t_arrival + DT
    assert (int(res.contact_loss_vehicle), int(res.contact_loss_wheel)) == (0, 0)  # the first in order
    assert float(np.asarray(res.contact_loss_vehicle_time)[0]) == pytest.approx(t_loss, abs=1e-12)
    assert int(res.status) & 8


def test_a_lost_contact_counts_as_exceeding(lifted):
    system, t_arrival, res = lifted
    pk = res.peaks
    row = {
        "scenario_id": 0,
        "status": int(res.status),
        "status_text": "loss of wheel-rail contact",
        "derailment_v1": float(np.max(pk.derailment)),
        "offload_v1": float(np.max(pk.offload)),
        "contact_loss_time_s": float(res.contact_loss_time),
        "contact_loss_vehicle": 1,
        "contact_loss_time_s_v1": float(np.asarray(res.contact_loss_vehicle_time)[0]),
    }
    # and a run that went non-finite after the loss: its peaks are NaN, it still counts
    nan_row = dict(row, scenario_id=1, status=int(res.status) | 1, derailment_v1=np.nan, offload_v1=np.nan)
    quiet = dict(
        row,
        scenario_id=2,
        status=0,
        derailment_v1=0.1,
        offload_v1=0.1,
        contact_loss_time_s=np.nan,
        contact_loss_vehicle=np.nan,
        contact_loss_time_s_v1=np.nan,
    )
    df = pd.DataFrame([row, nan_row, quiet])
    table = exceedance_table(df).set_index(["metric", "vehicle"])
    for metric in ("derailment", "offload"):
        assert table.loc[(metric, "train"), ["n", "k"]].tolist() == [3, 2]
        assert table.loc[(metric, 1), ["n", "k"]].tolist() == [3, 2]
    _, info = counted_results(df)
    assert (info["n_failed"], info["n_contact_loss"]) == (0, 2)


def test_critical_wheel_histories_are_the_peaks(lifted, tmp_path):
    # the demo's figure shows the Q/P and offload histories of the wheels that reached the peaks: with a
    # history at every step, their maxima are the in-loop peaks (a second evaluation of the same forces)
    from vbi_jax.studies import critical_wheels, wheel_name
    from vbi_jax.studies._coupled import _history_frame, _plot_histories, wheel_column

    system, t_arrival, _ = lifted
    acc = np.zeros((3, 200))
    acc[1], acc[2] = 0.5 * GRAVITY, -0.3 * GRAVITY  # mild: contact kept (same shapes: the same program)
    res = simulate(
        system,
        GroundMotion(acc, 0.005, t_start=t_arrival),
        t_end=t_arrival + 0.03,
        dt=DT,
        save_every=1,
        en14363_evaluation=None,
    )
    assert int(res.status) == 0
    crit = critical_wheels(res)
    hist = _history_frame(res, system)
    for key in ("derailment", "offload"):
        v, k = crit[key]
        col = f"{key}_{wheel_column(v, k)}"
        peaks = np.asarray(getattr(res.peaks, key))
        assert peaks[v - 1, k - 1] == peaks.max()
        np.testing.assert_allclose(hist[col].max(), peaks.max(), rtol=1e-12)
    assert wheel_name(1, 4) == "vehicle 1, wheelset 2, right wheel"
    assert wheel_column(1, 4) == "vehicle1_wheelset2_right" and wheel_column(3, 7) == "vehicle3_wheelset4_left"
    # one numbering: every history column that names a vehicle or a wheel names it as wheel_name does
    assert not [c for c in hist.columns if "car" in c.replace("carbody", "") or "wheel" in c and "wheelset" not in c]
    _plot_histories(hist, tmp_path / "h.png", "test", last=True)
    assert (tmp_path / "h.png").stat().st_size > 10_000
