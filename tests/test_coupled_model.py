"""The production model of the coupled runs against its exact counterparts: the rail table against the FE
interpolant of the mode shapes, the linearised vehicle against the exact trajectory-frame kinematics, the
production run's histories against the adaptive reference path's, and the contact constraint's residual over a run
under ground shaking (the
rail kinks that made it drift are gone)."""

import math

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax import GRAVITY
from vbi_jax.bridge import BridgeSpec, TrackSpec
from vbi_jax.coupled import (
    VehicleModel,
    HISTORY_SIGNALS,
    CoupledState,
    build_coupled_system,
    coupled_accelerations,
    history_differences,
    initial_state,
    jitted_linearisation,
    rail_modes,
    rail_modes_exact,
    simulate,
)
from vbi_jax.ground import synthetic_ground_motion
from helpers import small_bridge_system

COMPONENTS = ("Y", "N", "T", "dY", "dN", "d2Y", "d2N")


@pytest.fixture(scope="module")
def curved():
    return small_bridge_system(n_vehicles=2, n_modes=6, approach_length=15.0)


def _on_deck(system, n=400):
    L = float(system.track_deck_length)
    return jnp.linspace(1e-6, L - 1e-6, 8 * n).reshape(n, 8)


def test_rail_table_is_the_fe_interpolant_without_twist():
    # a straight, uncanted deck with the rail on the deck axis: the twist does not move the rail, so the table
    # must be the FE interpolant itself (the degree-5 fit is exact to round-off)
    spec = BridgeSpec(
        radius=math.inf,
        max_deck_element=6.0,
        pier_elements=4,
        track=TrackSpec(cant=0.0, outward_offset=0.0, rail_height=0.0, contact_distance=1e-9),
    )
    system = build_coupled_system(spec, n_vehicles=1, n_modes=8, irregularity=False, rail_transition_length=0.0)
    sig = _on_deck(system)
    a, b = rail_modes(system, sig), rail_modes_exact(system, sig)
    for name in COMPONENTS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert np.max(np.abs(x - y)) <= 1e-8 * np.max(np.abs(y)) + 1e-15, name


def test_rail_table_close_to_fe_interpolant_on_the_curve(curved):
    # with the rails offset from the deck axis, only the twist's interpolation differs (spline vs linear)
    sig = _on_deck(curved)
    a, b = rail_modes(curved, sig), rail_modes_exact(curved, sig)
    for name in ("Y", "N"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        err = np.max(np.abs(x - y), axis=(0, 1)) / np.max(np.abs(y), axis=(0, 1))
        assert np.all(err < 0.02), (name, err)
    np.testing.assert_allclose(np.asarray(a.T), np.asarray(b.T), atol=1e-9 * float(jnp.max(jnp.abs(b.T))))


def test_rail_is_c2_at_the_deck_ends_and_zero_beyond_the_transition(curved):
    L = float(curved.track_deck_length)
    lt = 3.0  # the default transition length
    for s0 in (0.0, L):
        eps = 1e-7
        r = rail_modes(curved, jnp.array([[s0 - eps] * 8, [s0 + eps] * 8]))
        for name in ("Y", "N", "dY", "dN", "d2Y", "d2N"):
            v = np.asarray(getattr(r, name))
            scale = np.max(np.abs(np.asarray(getattr(rail_modes_exact(curved, _on_deck(curved, 50)), name))))
            assert np.max(np.abs(v[0] - v[1])) <= 1e-5 * scale, (s0, name)
    c = float(curved.deck_scale)  # the transition length is along the deck axis
    far = rail_modes(curved, jnp.array([[(-lt - 1e-6) / c] * 8, [L + (lt + 1e-6) / c] * 8]))
    for name in COMPONENTS:
        assert float(jnp.max(jnp.abs(getattr(far, name)))) == 0.0


def test_rail_projections_equal_the_rail_vectors(curved):
    # the field's rail evaluation (one gather, derivative vectors only as projections) against the seven
    # vectors of `rail_modes`, on and off the deck and across the element and transition ends
    from vbi_jax.coupled._rail import rail_table_contact
    from vbi_jax.vehicle._dynamics import SIDE_SIGN

    L = float(curved.track_deck_length)
    sig = jnp.linspace(-8.0, L + 8.0, 8 * 97).reshape(97, 8)
    rng = np.random.default_rng(3)
    Q = jnp.asarray(rng.standard_normal((curved.n_modes, 2)))
    rail = jnp.asarray((SIDE_SIGN < 0).astype(np.int32))
    vals, proj = rail_table_contact(curved.rail_table, sig * curved.deck_scale, rail, curved.deck_scale, Q)
    r = rail_modes(curved, sig)
    for c, name in enumerate("YNT"):
        np.testing.assert_allclose(np.asarray(vals[:, :, c]), np.asarray(getattr(r, name)), rtol=0, atol=1e-12)
    for d, names in enumerate((("Y", "N"), ("dY", "dN"), ("d2Y", "d2N"))):
        for c, name in enumerate(names):
            ref = np.einsum("nkm,mj->nkj", np.asarray(getattr(r, name)), np.asarray(Q))
            np.testing.assert_allclose(np.asarray(proj[:, :, d, c]), ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))


def test_linearised_vehicle_matches_exact_kinematics(curved):
    # at a state perturbed from steady curving by mm / mrad and cm/s, under ground shaking, the linearised
    # model's accelerations and normal forces agree with the exact model's
    system = curved
    y0 = initial_state(system)
    key = jax.random.PRNGKey(3)
    k1, k2 = jax.random.split(key)
    st = CoupledState(
        y0.qv + 1e-3 * jax.random.normal(k1, y0.qv.shape),
        1e-2 * jax.random.normal(k2, y0.qv.shape),
        y0.qb + 1e-3,
        y0.qb_dot - 1e-3,
    )
    motion = synthetic_ground_motion(seed=2, duration=4.0).without_metadata()
    lin = jitted_linearisation(system)
    f = jax.jit(coupled_accelerations)
    for t in (0.3, 1.2):
        a = f(system, t, st, motion, lin)
        b = f(system, t, st, motion, None)
        for x, y in ((a[0], b[0]), (a[1], b[1]), (a[2].P, b[2].P)):
            assert float(jnp.max(jnp.abs(x - y))) <= 2e-3 * float(jnp.max(jnp.abs(y)))


@pytest.fixture(scope="module")
def shaken(curved):
    """(motion, result): the production run of `curved` (RK4, dt = 5 ms, linearised vehicle) under 0.15 g of
    synthetic shaking to t = 3 s, with every step in its history; one compilation for the constraint residual
    and the reference-path tests."""
    motion = synthetic_ground_motion(seed=4, duration=4.0, pga_horizontal=0.15 * GRAVITY).without_metadata()
    return motion, simulate(curved, motion, t_end=3.0, dt=5e-3, save_every=1, en14363_evaluation=None)


def test_constraint_residual_bound_under_shaking(shaken):
    # the residual gap of every wheel over a run with 0.15 g shaking stays below 3 micrometres (coarse 6 m deck
    # elements; 0.9 um on the reference bridge's 1.5 m elements)
    _, res = shaken
    assert int(res.status) == 0
    assert float(res.peaks.max_gap) < 3e-6
    assert float(np.max(np.abs(np.asarray(res.history["gap_m"])))) < 3e-6


#: largest |production - reference| over the reference's peak |value|, per signal (measured, same equations on
#: both sides: lateral_force 1.32e-3, car_acc_lateral 1.75e-3, wheel_load 2.3e-4, qb 1.7e-4, the others < 1e-4)
HISTORY_TOLERANCE = {name: 1e-3 for name in HISTORY_SIGNALS} | {"lateral_force": 2e-3, "car_acc_lateral": 2.5e-3}


def test_reference_path_agrees_with_production(curved, shaken):
    """The production run (RK4 at 5 ms) against the adaptive implicit reference path (Kvaerno5, PID on the
    scaled state, rtol = atol = 1e-6) on the same equations (the linearised vehicle), both from steady
    curving at the start of the settling run (-0.45 s) to 0.2 s under 0.15 g of shaking, the leading
    wheelsets in flange contact (120 km/h, R = 750 m): the histories at every 5 ms step, each signal's
    largest difference over its reference peak magnitude within `HISTORY_TOLERANCE`: 1e-3, except the
    lateral wheel-rail force and the lateral car-body acceleration, measured 1.32e-3 and 1.75e-3 (the
    others 0.8e-4 to 2.3e-4): the lateral response in flange contact is the one RK4 at 5 ms resolves least
    well. (The exact vehicle model on the reference side costs more than 15 minutes of compilation and
    integration here even with 2 vehicles over 0.65 s: not in the test suite.)"""
    from vbi_jax.coupled import simulate_reference
    from vbi_jax.vehicle import dofs

    motion, prod = shaken
    ref = simulate_reference(curved, motion, t_end=0.2, rtol=1e-6, atol=1e-6, save_dt=5e-3, en14363_evaluation=None)
    assert int(ref.status) == 0
    assert np.asarray(ref.history["time_s"]).size == 130
    err = history_differences(prod, ref)
    for name, e in err.items():
        assert e <= HISTORY_TOLERANCE[name], (name, err)
    # the leading wheelsets run in the flange in steady curving
    y_lead = np.asarray(initial_state(curved).qv[:, dofs.wheelset_dof(0, "y")])
    assert np.all(np.abs(y_lead) > float(curved.train.vehicle.contact.flange_clearance) + 1e-3)


#: largest |production - exact-vehicle reference| over the reference's peak |value| over 1 s of 0.15 g shaking
#: (measured: lateral_force 7.3e-3, car_acc_lateral 3.5e-3, car_acc_vertical 1.15e-3, wheel_load 8.3e-4, the
#: deck and modal signals 1.1e-5 or less; the production path with the exact vehicle at the same RK4 step:
#: 2.3e-3, 5.8e-4, 1.0e-5, 5.0e-4 and 4.8e-6: the excess over those is the vehicle's linearisation)
EXACT_VEHICLE_TOLERANCE = {name: 1e-3 for name in HISTORY_SIGNALS} | {
    "lateral_force": 1e-2,
    "car_acc_lateral": 5e-3,
    "car_acc_vertical": 2e-3,
    "midspan_vertical_m": 1e-4,
    "midspan_radial_m": 1e-4,
    "qb": 1e-4,
}


def test_production_against_the_exact_vehicle_reference(curved, shaken):
    """The production run (the linearised vehicle, RK4 at 5 ms) against the reference path with the exact
    nonlinear trajectory-frame vehicle model (diffrax's explicit `Tsit5` at rtol = atol = 1e-8 on the scaled
    state: the implicit Kvaerno5 would compile the exact model's Jacobian for many minutes), both from
    steady curving at the start of the settling run (-0.45 s) to 1 s, under 0.15 g of shaking from t = 0 and
    in flange contact: the histories at every 5 ms step, each signal's largest difference over its
    reference peak within `EXACT_VEHICLE_TOLERANCE`. A 1e-3 bound holds for the wheel loads and the
    deck, not for the lateral wheel-rail force (7.3e-3) nor the car bodies' accelerations (3.5e-3 lateral,
    1.15e-3 vertical): the linearisation about steady curving costs that much on the lateral response
    under shaking."""
    from vbi_jax.coupled import simulate_reference

    motion, prod = shaken
    ref = simulate_reference(
        curved,
        motion,
        t_end=1.0,
        rtol=1e-8,
        atol=1e-8,
        save_dt=5e-3,
        solver=dfx.Tsit5(),
        vehicle_model=VehicleModel.EXACT,
        en14363_evaluation=None,
    )
    assert int(ref.status) == 0
    assert np.asarray(ref.history["time_s"]).size == 290
    err = history_differences(prod, ref)
    for name, e in err.items():
        assert e <= EXACT_VEHICLE_TOLERANCE[name], (name, err)
    # not trivially equal: the linearisation shows in the lateral response
    assert err["lateral_force"] > 1e-3


def test_history_differences_need_the_same_time_grid():
    from types import SimpleNamespace

    from vbi_jax import VbiInputError

    ref = SimpleNamespace(history={"time_s": np.array([0.1, 0.2]), "qb": np.array([1.0, -2.0])})
    run = SimpleNamespace(history={"time_s": np.array([0.1, 0.2, 0.3]), "qb": np.array([1.0, -1.5, 9.0])})
    assert history_differences(run, ref, ("qb",)) == {"qb": 0.25}
    run.history["time_s"] = np.array([0.1, 0.25, 0.3])
    with pytest.raises(VbiInputError, match="save times"):
        history_differences(run, ref, ("qb",))


def test_reference_solver_is_checked():
    from vbi_jax import VbiInputError
    from vbi_jax.coupled import simulate_reference

    with pytest.raises(VbiInputError, match="solver"):
        simulate_reference(None, solver="euler")


def test_with_irregularity_seed_equals_a_fresh_build(curved):
    # resampling the irregularity of a built system gives the same tabulated track as building it anew
    from vbi_jax.coupled import with_irregularity_seed

    fresh = small_bridge_system(
        n_vehicles=2, n_modes=None, approach_length=15.0, modal=curved.modal, irregularity_seed=7
    )
    again = with_irregularity_seed(curved, 7)
    a, b = fresh.track.irregularity, again.track.irregularity
    assert float(a.s0) == float(b.s0) and a.coefficients.shape == b.coefficients.shape
    np.testing.assert_array_equal(np.asarray(a.coefficients), np.asarray(b.coefficients))
