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
from vbi_jax.vehicle._bodies import body_heights, sprung_body_inertia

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
    cf = jax.vmap(lambda v: steady_state(params, TRACK, v)[1])(speeds)
    return cf.lateral, cf.wheel_load


@pytest.fixture(scope="module")
def forces():
    Q, P = _wheel_forces(PARAMS, jnp.asarray(SPEEDS_KMH) / 3.6)
    return np.asarray(Q), np.asarray(P)


@pytest.fixture(scope="module")
def rigid_forces():
    """The vehicle with its suspension 1000 times as stiff: a rigid vehicle to within 2 % of its load transfer
    (100 times: 4 %)."""
    stiff = eqx.tree_at(
        lambda p: (p.primary_stiffness, p.secondary_stiffness),
        PARAMS,
        (PARAMS.primary_stiffness * 1e3, PARAMS.secondary_stiffness * 1e3),
    )
    Q, P = _wheel_forces(stiff, jnp.asarray(SPEEDS_KMH) / 3.6)
    return np.asarray(Q), np.asarray(P)


def _mass_and_height():
    m = np.concatenate([np.asarray(sprung_body_inertia(PARAMS)[0]), [float(PARAMS.wheelset_mass)] * 4])
    return float(m.sum()), float((m * np.asarray(body_heights(PARAMS))).sum() / m.sum())


def test_the_table_has_one_row_per_speed_in_order(table):
    assert list(table.columns) == list(STEADY_COLUMNS)
    np.testing.assert_allclose(table["speed_kmh"], SPEEDS_KMH, rtol=0, atol=0)


def test_the_rails_lateral_force_is_the_quasi_static_unbalance(forces):
    Q, _ = forces
    mass, _ = _mass_and_height()
    for i, kmh in enumerate(SPEEDS_KMH[:4]):  # those that keep every wheel on its rail
        expected = mass * float(unbalanced_acceleration(TRACK, kmh / 3.6))  # towards the centre (+ left)
        assert abs(Q[i].sum() - expected) < 2e-4 * mass * GRAVITY, kmh
    assert abs(Q[0].sum()) < 1e-4 * mass * GRAVITY  # zero lateral unbalance at the balance speed


def test_at_the_balance_speed_the_cant_deficiency_is_zero_and_the_sides_carry_the_same(table, forces):
    _, P = forces
    assert abs(table["cant_deficiency_mm"].iloc[0]) < 1e-9
    left, right = P[0, 0::2].sum(), P[0, 1::2].sum()
    assert abs(right - left) < 2e-3 * (left + right)  # against a transfer of 14 % at 120 km/h
    assert not table["exceeds_limits"].iloc[0]


def test_the_load_transfer_off_balance_is_the_rigid_vehicles_closed_form(forces, rigid_forces):
    mass, h_cg = _mass_and_height()
    b = float(TRACK.half_gauge)
    for i, kmh in enumerate(SPEEDS_KMH[1:4], start=1):
        rigid = mass * float(unbalanced_acceleration(TRACK, kmh / 3.6)) * h_cg / b  # outer (right) minus inner
        _, P = rigid_forces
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
