"""The steady-curving check before compute (`vbi_jax.scenario.steady_curving`) against the quasi-static balance
of a vehicle on a canted curve: the rails' net lateral force m (V^2/R cos(cant) - g sin(cant)) (zero at the
balance speed), equal left and right wheel loads at the balance speed, the load transfer of a rigid vehicle
(its suspension 1000 times as stiff) from the closed form m (V^2/R cos - g sin) h_cg / b and the suspended
one's sign and size; and the reference bridge's curve flagged at 250 km/h, not at 120 km/h."""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vbi_jax import GRAVITY
from vbi_jax.bridge import BridgeSpec
from vbi_jax.scenario import (
    STEADY_COLUMNS,
    bridge_track,
    cant_deficiency,
    steady_curving,
    steady_curving_text,
    unsafe_speeds,
)
from vbi_jax.track import Track, balance_speed, unbalanced_acceleration
from vbi_jax.vehicle import Train, VehicleParameters, steady_state
from vbi_jax.vehicle._bodies import body_heights, body_offsets, poses, sprung_body_inertia
from vbi_jax.vehicle._kinematics import relative_frame

PARAMS = VehicleParameters()
SPEC = BridgeSpec()
# the reference bridge's line 1 as `build_coupled_system` lays it: radius R + e, the reference cant
TRACK = Track.curve(
    SPEC.radius + SPEC.track.outward_offset, SPEC.track.cant, half_gauge=SPEC.track.contact_distance / 2
)
BALANCE_KMH = float(balance_speed(TRACK)) * 3.6
SPEEDS_KMH = (BALANCE_KMH, 60.0, 120.0, 160.0, 250.0)


@pytest.fixture(scope="module")
def table():
    return steady_curving(Train.make(PARAMS, n_vehicles=2), SPEEDS_KMH, track=TRACK)


@eqx.filter_jit
def _wheel_forces(params, speeds):
    q, cf = jax.vmap(lambda v: steady_state(params, TRACK, v))(speeds)
    return cf.lateral, cf.wheel_load, q


@pytest.fixture(scope="module")
def forces():
    Q, P, _ = _wheel_forces(PARAMS, jnp.asarray(SPEEDS_KMH) / 3.6)
    return np.asarray(Q), np.asarray(P)


@pytest.fixture(scope="module")
def states():
    return np.asarray(_wheel_forces(PARAMS, jnp.asarray(SPEEDS_KMH) / 3.6)[2])


@pytest.fixture(scope="module")
def rigid_forces():
    """The vehicle with its suspension 1000 times as stiff: a rigid vehicle to within 2 % of its load transfer
    (100 times: 4 %)."""
    stiff = eqx.tree_at(
        lambda p: (p.primary_stiffness, p.secondary_stiffness),
        PARAMS,
        (PARAMS.primary_stiffness * 1e3, PARAMS.secondary_stiffness * 1e3),
    )
    Q, P, q = _wheel_forces(stiff, jnp.asarray(SPEEDS_KMH) / 3.6)
    return np.asarray(Q), np.asarray(P), np.asarray(q)


def _masses():
    return np.concatenate([np.asarray(sprung_body_inertia(PARAMS)[0]), [float(PARAMS.wheelset_mass)] * 4])


def _mass_and_height():
    m = _masses()
    return float(m.sum()), float((m * np.asarray(body_heights(PARAMS))).sum() / m.sum())


def _weight_shift(q, P, kmh):
    """The load the rails' wheel loads P (8,) move from the inner (left) to the outer (right) rail, N, by the
    weight's lateral shift alone: with the lateral positions Y in the car body's frame (the curve's versines
    included) of every body's centre of gravity and of each wheelset's track centre line, the moment balance
    about the car's tangent sum_k P_k (Y_w + sigma_k b) = sum_i m_i g_n Y_i (the weight's component normal to
    the track plane, with the centripetal one) + the wheelsets' gyroscopic moment M_g gives right - left =
    (sum_k P_k Y_w - sum_i m_i g_n Y_i + M_g) / b.
    The rails carry the wheel loads where they are (the knife edge), so the vehicle's weight over its
    wheelsets, which roll off centre in the curve (their rolling-radius offset), loads one rail more."""
    v, c, cant = kmh / 3.6, float(TRACK.curvature), float(TRACK.cant)
    gn = GRAVITY * math.cos(cant) + v * v * c * math.sin(cant)
    ps, d, h = np.asarray(poses(jnp.asarray(q))), np.asarray(body_offsets(PARAMS)), np.asarray(body_heights(PARAMS))

    def lateral(i, y, hz):  # the lateral position in the car body's frame of (y, hz) in body i's track frame
        R, p = relative_frame(TRACK, d[i] + ps[i, 0])
        return float((p + R @ jnp.array([0.0, y, hz]))[1])

    weight = sum(_masses()[i] * gn * lateral(i, ps[i, 1], h[i] + ps[i, 2]) for i in range(7))
    rails = sum(P[k] * lateral(3 + k // 2, 0.0, 0.0) for k in range(8))
    r0 = float(PARAMS.wheel_radius)
    gyro = 4 * float(PARAMS.wheelset_inertia[1]) * (v / r0) * (v * c * math.cos(cant))  # the spinning wheelsets turned
    return (rails - weight + gyro) / float(TRACK.half_gauge)


def test_the_table_has_one_row_per_speed_in_order(table):
    assert list(table.columns) == list(STEADY_COLUMNS)
    np.testing.assert_allclose(table["speed_kmh"], SPEEDS_KMH, rtol=0, atol=0)


def test_the_tables_steady_state_is_the_exact_models(table, forces):
    # the table reads the runs' linearisation (Newton's method on the exact forces, outside a linear inner
    # solve) and the exact model's Newton solve gives the same wheel forces: at every speed, 250 km/h (a wheel
    # off its rail) included
    Q, P = forces
    P0 = float(PARAMS.nominal_wheel_load)
    np.testing.assert_allclose(table["min_wheel_load_N"], P.min(axis=1), rtol=0, atol=1e-8 * P0)
    np.testing.assert_allclose(table["offload_factor"], ((P0 - P) / P0).max(axis=1), rtol=0, atol=1e-9)
    safe = P.min(axis=1) > 0
    np.testing.assert_allclose(table["derailment_factor"][safe], (np.abs(Q) / P).max(axis=1)[safe], rtol=1e-9)


def test_the_rails_lateral_force_is_the_quasi_static_unbalance(forces):
    Q, _ = forces
    mass, _ = _mass_and_height()
    for i, kmh in enumerate(SPEEDS_KMH[:4]):  # those that keep every wheel on its rail
        expected = mass * float(unbalanced_acceleration(TRACK, kmh / 3.6))  # towards the centre (+ left)
        assert abs(Q[i].sum() - expected) < 2e-4 * mass * GRAVITY, kmh
    assert abs(Q[0].sum()) < 1e-4 * mass * GRAVITY  # zero lateral unbalance at the balance speed


def test_at_the_balance_speed_the_cant_deficiency_is_zero_and_the_sides_carry_the_weights_shift(table, forces, states):
    _, P = forces
    assert abs(table["cant_deficiency_mm"].iloc[0]) < 1e-9
    left, right = P[0, 0::2].sum(), P[0, 1::2].sum()
    # no lateral unbalance: only the weight's lateral shift (the wheelsets and the bogies on them sit outwards,
    # by their rolling-radius offset in the curve) and the wheelsets' gyroscopic moment move load between them
    shift = _weight_shift(states[0], P[0], BALANCE_KMH)
    assert abs(shift) > 4e-3 * (left + right)
    assert abs(right - left - shift) < 2e-3 * (left + right)  # against a transfer of 14 % at 120 km/h
    assert not table["exceeds_limits"].iloc[0]


def test_the_load_transfer_off_balance_is_the_rigid_vehicles_closed_form(forces, rigid_forces):
    mass, h_cg = _mass_and_height()
    b = float(TRACK.half_gauge)
    for i, kmh in enumerate(SPEEDS_KMH[1:4], start=1):
        _, P, q = rigid_forces
        # outer (right) minus inner: the unbalanced acceleration at the centre of gravity's height and the
        # weight through the vehicle's lateral shift (it moves with its wheelsets)
        rigid = mass * float(unbalanced_acceleration(TRACK, kmh / 3.6)) * h_cg / b + _weight_shift(q[i], P[i], kmh)
        np.testing.assert_allclose(P[i, 1::2].sum() - P[i, 0::2].sum(), rigid, rtol=0.03, err_msg=str(kmh))
        # the suspended car body shifts and rolls outwards: the same sign, more than the rigid vehicle's
        # (1.6 times at 60-160 km/h), not twice as much
        _, P = forces
        transfer = P[i, 1::2].sum() - P[i, 0::2].sum()
        assert 1.2 < transfer / rigid < 2.0, (kmh, transfer / rigid)


def test_the_cant_deficiency_is_the_closed_form():
    v = 250 / 3.6
    R, cant, b = SPEC.radius + SPEC.track.outward_offset, SPEC.track.cant, SPEC.track.contact_distance / 2
    expected = 2 * b * (math.sin(math.atan(v * v / (GRAVITY * R))) - math.sin(cant))
    np.testing.assert_allclose(cant_deficiency(TRACK, v), expected, rtol=1e-12)
    assert cant_deficiency(TRACK, 60 / 3.6) < 0  # cant excess below the balance speed


def test_the_reference_curve_is_unsafe_at_250_kmh_and_safe_at_120(table):
    track = bridge_track(SPEC)  # the reference bridge's line 1, as the coupled system lays it
    for name in ("curvature", "cant", "half_gauge"):
        assert float(getattr(track, name)) == float(getattr(TRACK, name))
    np.testing.assert_allclose(
        steady_curving(SPEC, SPEEDS_KMH)[list(STEADY_COLUMNS[1:5])], table[list(STEADY_COLUMNS[1:5])], rtol=1e-12
    )
    row = table.set_index("speed_kmh")
    assert bool(row.loc[250.0, "contact_loss"]) and bool(row.loc[250.0, "exceeds_limits"])
    assert row.loc[250.0, "min_wheel_load_N"] < 0
    assert 600 < row.loc[250.0, "cant_deficiency_mm"] < 700
    assert not bool(row.loc[120.0, "exceeds_limits"]) and not bool(row.loc[120.0, "contact_loss"])
    assert row.loc[120.0, "derailment_factor"] < 0.5 and row.loc[120.0, "offload_factor"] < 0.3
    unsafe = unsafe_speeds(table)
    assert list(unsafe["speed_kmh"]) == [250.0]
    text = steady_curving_text(unsafe.iloc[0])
    assert text.startswith("250 km/h: cant deficiency 6") and "a wheel loses contact" in text
    assert "limit 0.8" in text and "limit 0.6" in text


def test_bad_speeds_are_refused():
    from vbi_jax import VbiInputError

    with pytest.raises(VbiInputError, match="got -250 km/h"):
        steady_curving(PARAMS, [120.0, -250.0], track=TRACK)
    with pytest.raises(VbiInputError, match="track"):
        steady_curving(PARAMS, [120.0])
