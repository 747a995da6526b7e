"""The profile contact model (S1002 wheels on 60E1 rails at 1:40, `with_profile_contact`) on the coupled bridge
path: the production field's precomputed vehicle algebra against W_N formed densely and against the exact
vehicle's field, the acceleration-level constraint on a moving deck, member 0 of a shared-schedule batch
against the production field, the reference path against the production run, the coupled run on a deck
that does not move against the embankment run of the same vehicle on the same track (a second method), and
forward-mode gradients of a short coupled run against central differences."""

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vbi_jax.bridge import assemble_bridge, modal_reduction
from vbi_jax.coupled import (
    HISTORY_SIGNALS,
    CoupledState,
    build_coupled_system,
    coupled_accelerations,
    initial_state,
    jitted_linearisation,
    linearisation_placeholder,
    rail_modes,
    shared_accelerations,
    simulate,
    simulate_reference,
    history_differences,
)
from vbi_jax.coupled._field import exact_vehicle_accelerations
from vbi_jax.coupled import PeakWindow
from vbi_jax.sensitivity import apply_parameters, parameter_value, smooth_response, window_start
from vbi_jax.vehicle import (
    RailInput,
    Train,
    VehicleParameters,
    contact_constraint,
    dofs,
    profile_contact_parts,
    simulate_embankment,
    with_profile_contact,
)

from helpers import SMALL_BRIDGE, small_bridge_motion, small_bridge_system

APPROACH = 15.0  # m of embankment before the deck
#: largest |production - reference| over the reference's peak |value| per signal (`history_differences`)
REFERENCE_TOLERANCE = {name: 1e-3 for name in HISTORY_SIGNALS} | {"lateral_force": 4e-3, "car_acc_lateral": 5e-3}


#: per leaf of the field's value (q_V'', q_B'', P, Q, Fx, gap, car-body accelerations) the least scale its
#: differences are relative to: 1 m/s^2, 1 kN, 1 nm, 1 mm/s^2 (a vehicle in steady curving on the embankment
#: has accelerations of round-off size)
FIELD_SCALES = (1.0, 1.0, 1e3, 1e3, 1e3, 1e-9, 1e-3, 1e-3)


def _field_error(a, b):
    """The largest difference of two field values over each leaf's largest value or its `FIELD_SCALES`."""
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return max(
        float(jnp.max(jnp.abs(x - y)) / max(float(jnp.max(jnp.abs(y))), s)) for x, y, s in zip(la, lb, FIELD_SCALES)
    )


def _max_rel(a, b):
    """Per leaf, the largest |a - b| over the largest |b|; the worst leaf."""
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    return max(float(jnp.max(jnp.abs(x - y)) / jnp.maximum(jnp.max(jnp.abs(y)), 1e-300)) for x, y in zip(la, lb))


@pytest.fixture(scope="module")
def vehicle():
    """The reference vehicle with S1002 / 60E1 at 1:40, on a table of 40 um steps to 12 mm of shift."""
    return with_profile_contact(VehicleParameters(), max_shift=0.012, shift_step=4e-5)


@pytest.fixture(scope="module")
def case(vehicle):
    system = small_bridge_system(n_vehicles=1, n_modes=6, approach_length=APPROACH, vehicle=vehicle)
    linear = jitted_linearisation(system)
    motion = small_bridge_motion(seed=2, duration=4.0, pga_horizontal=2.0).without_metadata()
    return system, linear, motion


def _displaced_rails(rng):
    rails = RailInput.smooth()
    return eqx.tree_at(
        lambda r: (r.lateral, r.irregularity_lateral, r.irregularity_vertical),
        rails,
        (
            jnp.asarray(rng.normal(size=8) * 2e-3),
            jnp.asarray(rng.normal(size=(8, 3)) * 1e-2),
            jnp.asarray(rng.normal(size=(8, 3)) * 1e-2),
        ),
    )


def test_precomputed_products_equal_the_dense_contact_jacobians(case):
    # W0 of the profile model is its W_N at the centred pose: the algebra's products with M^-1 and the
    # increments against W_N formed densely, at states displaced by millimetres and mrad (the wheelsets across
    # the tread and onto the gauge corner), on rails displaced and irregular
    system, linear, _ = case
    params, tr, alg = system.train.vehicle, system.track, linear.algebra
    rng = np.random.default_rng(5)
    Mi = linear.mass_inverse
    for _ in range(3):
        rails = _displaced_rails(rng)
        q = linear.q_ref.at[dofs.WHEELSET_ROWS].add(jnp.asarray(rng.normal(size=20) * 3e-3))
        qd = jnp.asarray(rng.normal(size=38) * 1e-2)
        W = contact_constraint(params, tr, q, qd, rails, system.train.speed).W
        cols = profile_contact_parts(params, tr, q, qd, rails, system.train.speed)[0]
        np.testing.assert_array_equal(cols[:, 2], 1.0)  # the z and psi entries the algebra takes constant
        np.testing.assert_array_equal(cols[:, 4], 0.0)
        d = alg.increments(cols)
        rows, wheels = jnp.asarray(dofs.WHEEL_ROWS), jnp.arange(8)
        for j in (1, 3):  # the lateral and roll entries really vary from W0's
            assert float(jnp.max(jnp.abs((W - alg.w0)[rows[:, j], wheels]))) > 1e-3, j
        X = jnp.asarray(rng.normal(size=38))
        lam = jnp.asarray(rng.normal(size=8) * 1e4)
        atol = 1e-12 * float(jnp.abs(Mi).max())
        np.testing.assert_allclose(alg.schur_blocks(d), W.T @ Mi @ W, rtol=1e-10, atol=atol)
        np.testing.assert_allclose(alg.transpose_product(X, d), W.T @ X, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(alg.mass_weighted(lam, d), Mi @ W @ lam, rtol=1e-10, atol=1e-12)


def test_the_linearisation_placeholder_has_the_profile_linearisations_structure(case):
    # the shared batch's program is compiled from the placeholder's shapes while another worker computes the
    # linearisation: with the profile model's algebra too, the same structure, shapes and dtypes
    system, linear, _ = case
    held = linearisation_placeholder(system)
    assert jax.tree_util.tree_structure(linear) == jax.tree_util.tree_structure(held)
    pairs = list(zip(jax.tree_util.tree_leaves(linear), jax.tree_util.tree_leaves(held)))
    assert len(pairs) > 10
    for a, b in pairs:
        assert jax.typeof(a) == jax.typeof(b) and a.weak_type == b.weak_type


def test_production_field_equals_the_exact_vehicles_at_steady_curving(case):
    # at the linearisation point (every vehicle in its steady curving state, at rest in its frames) the linear
    # body forces and the constant mass matrix are the exact ones, so that with the same first pass of the
    # normal-force solve (the exact field's saturates the creep at the nominal wheel load) the two fields differ
    # only by the algebra and its rounding: the deck displaced and moving, the rails irregular (the wheels off
    # their constraint), the wheels before and on the deck, no ground motion (the linearised seismic loads
    # differ from the exact ones by some 1e-4 m/s^2 with either contact model). Measured: 2e-11 at most over
    # the leaves (accelerations, wheel forces, gaps; `FIELD_SCALES`)
    system, linear, _ = case
    y0 = initial_state(system, linear)
    nominal = eqx.tree_at(
        lambda v: v.wheel_load_ref, linear, system.train.vehicle.nominal_wheel_load + 0.0 * linear.wheel_load_ref
    )
    m = system.n_modes
    both = jax.jit(
        lambda t, st: (
            coupled_accelerations(system, t, st, None, nominal),
            exact_vehicle_accelerations(system, t, st, None),
        )
    )
    for i, t in enumerate((-0.3, 0.4, 1.2)):
        k = jax.random.split(jax.random.PRNGKey(i), 2)
        st = CoupledState(
            jnp.broadcast_to(linear.q_ref, y0.qv.shape),
            0.0 * y0.qv_dot,
            2e-3 * jax.random.normal(k[0], (m,)),
            2e-2 * jax.random.normal(k[1], (m,)),
        )
        production, exact = both(t, st)
        assert _field_error(production, exact) < 1e-9, t
        assert float(jnp.max(jnp.abs(production[2].gap))) > 1e-6  # the wheels off their constraint: a real test
    # away from it the difference is the linearisation's, of second order in the displacement
    k = jax.random.split(jax.random.PRNGKey(7), 2)
    shape = y0.qv.shape
    errors = []
    for scale in (1e-3, 5e-4):
        st = eqx.tree_at(
            lambda s: (s.qv, s.qv_dot),
            y0,
            (y0.qv + scale * jax.random.normal(k[0], shape), 10.0 * scale * jax.random.normal(k[1], shape)),
        )
        production, exact = both(0.4, st)  # (no ground motion: see above)
        errors.append(float(jnp.max(jnp.abs(production[0] - exact[0]))))
    assert 3.0 < errors[0] / errors[1] < 5.0, errors


def test_the_constraint_holds_at_acceleration_level_on_a_moving_deck(case):
    # the gap's second derivative along the field's own accelerations, by forward mode through the gap the
    # field evaluates (the rails under the wheels, the deck's displacement there and the profile pose
    # included): g'' + 2 a g' + a^2 g = 0 (Baumgarte) to rounding, so that the deck's part of the contact
    # Jacobian is the gradient of the profile model's gap. Measured: 2e-13 m/s^2 against terms of 10-20 m/s^2
    system, linear, _ = case
    y0 = initial_state(system, linear)
    m, a = system.n_modes, system.baumgarte

    def gap_derivatives(t, y):
        qvdd, qbdd, _ = coupled_accelerations(system, t, y, None, linear)

        def gap(tau):
            st = CoupledState(
                y.qv + tau * y.qv_dot + 0.5 * tau**2 * qvdd,
                y.qv_dot + tau * qvdd,
                y.qb + tau * y.qb_dot + 0.5 * tau**2 * qbdd,
                y.qb_dot + tau * qbdd,
            )
            return coupled_accelerations(system, t + tau, st, None, linear)[2].gap

        (g, rate), (_, acc) = jax.jvp(lambda s: jax.jvp(gap, (s,), (1.0,)), (0.0,), (1.0,))
        return g, rate, acc

    derivatives = jax.jit(gap_derivatives)
    for i, t in enumerate((0.4, 1.2)):  # the wheels on the deck
        k = jax.random.split(jax.random.PRNGKey(i), 4)
        st = CoupledState(
            y0.qv + 1e-3 * jax.random.normal(k[0], y0.qv.shape),
            1e-2 * jax.random.normal(k[1], y0.qv.shape),
            2e-3 * jax.random.normal(k[2], (m,)),
            2e-2 * jax.random.normal(k[3], (m,)),
        )
        g, rate, acc = derivatives(t, st)
        assert float(jnp.max(jnp.abs(acc))) > 1.0 and float(jnp.max(jnp.abs(a * a * g))) > 1.0
        assert float(jnp.max(jnp.abs(acc + 2.0 * a * rate + a * a * g))) < 1e-10, t
    # the two rails' lateral modal vectors are equal (the rigid deck section), so that the profile model's track
    # centre line moves with each rail
    wheelsets = jnp.linspace(-5.0, float(system.track_deck_length) + 5.0, 4 * 40).reshape(40, 4)
    Y = rail_modes(system, jnp.repeat(wheelsets, 2, axis=1)).Y  # (40, 8, m): both wheels of a wheelset alike
    np.testing.assert_allclose(Y[:, 0::2], Y[:, 1::2], rtol=0.0, atol=1e-12 * float(jnp.max(jnp.abs(Y))))


def test_member_0_of_a_shared_batch_is_the_production_field(case):
    system, linear, motion = case
    t = 0.6
    y0 = initial_state(system, linear)
    m = system.n_modes
    k = jax.random.split(jax.random.PRNGKey(3), 4)
    y = CoupledState(
        y0.qv + 1e-3 * jax.random.normal(k[0], y0.qv.shape),
        1e-2 * jax.random.normal(k[1], y0.qv.shape),
        2e-3 * jax.random.normal(k[2], (m,)),
        2e-2 * jax.random.normal(k[3], (m,)),
    )
    # members 2 cm ahead and 3 cm behind, their decks moved too, under scaled motions
    shift = jnp.zeros_like(y.qv).at[:, dofs.WHEELSET_X].set(1.0)
    ys = [
        y,
        eqx.tree_at(lambda s: (s.qv, s.qb), y, (y.qv + 0.02 * shift, 1.1 * y.qb)),
        eqx.tree_at(lambda s: (s.qv, s.qb), y, (y.qv - 0.03 * shift, 0.8 * y.qb)),
    ]
    motions = [eqx.tree_at(lambda g: g.acc, motion, f * motion.acc) for f in (1.0, 0.7, 1.3)]

    def stack(trees):
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *trees)

    batch = jax.jit(lambda Y, M: shared_accelerations(system, t, Y, M, linear, y.qv[:, dofs.WHEELSET_X]))(
        stack(ys), stack(motions)
    )
    production = jax.jit(lambda st, mo: coupled_accelerations(system, t, st, mo, linear))
    errors = [_max_rel(jax.tree_util.tree_map(lambda v: v[i], batch), production(ys[i], motions[i])) for i in range(3)]
    # member 0: the production field to the refined solve's convergence (measured 2e-11, the first pass's two
    # refinement steps, `PROFILE_FIRST_PASS_REFINEMENT_STEPS`); the others their decks seen from the shared
    # positions, Taylor-corrected (measured 4e-6)
    assert errors[0] < 5e-10, errors
    assert max(errors[1:]) < 2e-5, errors


def test_reference_path_agrees_with_production(case):
    # the production run (RK4 at 5 ms) against the adaptive reference path (Tsit5, PID on the scaled state,
    # rtol = atol = 1e-6) on the same equations, from steady curving at the settling run's start (-0.45 s) to
    # 0.2 s under the ground motion, the first axle 6.7 m onto the deck: the histories at every 5 ms step,
    # each signal's largest difference over its reference peak within `REFERENCE_TOLERANCE` (measured: lateral
    # force 2.0e-3, lateral car-body acceleration 3.1e-3, the others 2.7e-4 or less; the knife edge's
    # 1.3e-3 and 1.75e-3, tests/test_coupled_model.py: the lateral response in flange contact is the one RK4 at
    # 5 ms resolves least well)
    system, linear, motion = case
    prod = simulate(system, motion, t_end=0.2, save_every=1, en14363_evaluation=None)
    ref = simulate_reference(
        system, motion, t_end=0.2, rtol=1e-6, atol=1e-6, save_dt=5e-3, solver=dfx.Tsit5(), en14363_evaluation=None
    )
    assert int(ref.status) == 0 and int(prod.status) == 0
    err = history_differences(prod, ref)
    for name, e in err.items():
        assert e <= REFERENCE_TOLERANCE[name], (name, err)


def test_coupled_run_on_a_still_deck_is_the_embankment_run(vehicle):
    # a second method: the bridge's mode shapes zeroed, so that the deck neither moves the rails nor takes the
    # reactions; the coupled production run (linearised vehicle, 5 ms steps) from its settling run's start
    # against the embankment run (the exact vehicle) of the same vehicle on the same curve and tabulated
    # irregularity over the same 1.45 s, the irregularity fading in over 5 m
    modal = modal_reduction(assemble_bridge(SMALL_BRIDGE), n_modes=4)
    modal = eqx.tree_at(lambda m: m.deck_modes, modal, 0.0 * modal.deck_modes)
    system = build_coupled_system(
        SMALL_BRIDGE, modal=modal, n_vehicles=1, vehicle=vehicle, approach_length=APPROACH, taper_length=5.0
    )
    dt = 5e-3
    res = simulate(system, None, t_end=1.0, dt=dt, save_every=1, en14363_evaluation=None)
    assert int(res.status) == 0
    train = Train.make(vehicle, n_vehicles=1, speed=float(system.train.speed), front_axle_arc_length=-APPROACH)
    t0 = float(system.start_time())
    emb = simulate_embankment(
        train,
        system.track,
        duration=1.0 - t0,
        dt=dt,
        save_every=1,
        heading_reference_s=float(system.heading_reference_s),
        baumgarte=float(system.baumgarte),
        irregularity_ramp=0.0,  # the coupled system's tabulated irregularity fades in itself
        en14363_evaluation=None,
    )
    ts = np.asarray(res.history["time_s"])
    np.testing.assert_allclose(emb["t"][1:] + t0, ts, atol=1e-9)
    P, Q = np.asarray(res.history["wheel_load"])[:, 0], np.asarray(res.history["lateral_force"])[:, 0]
    Pe, Qe = emb["P"][1:, 0], emb["Q"][1:, 0]
    assert np.ptp(Pe, axis=0).max() > 1e4 and np.ptp(Qe, axis=0).max() > 1e4  # the wheels really loaded and unloaded
    # measured: 51 N on P, 15 N on Q (7e-4 of the static wheel load; the linearised vehicle against the exact)
    assert np.max(np.abs(P - Pe)) < 150.0
    assert np.max(np.abs(Q - Qe)) < 60.0


def test_forward_gradients_of_a_short_run_match_central_differences(vehicle):
    # the smooth measures (KS aggregates, every vehicle over the whole run) of 0.9 s of the production run (180
    # RK4 steps from the settling run's start to the first axle 15 m onto the deck) under an earthquake, by
    # forward mode against central differences of the same function, with respect to the speed and the
    # secondary suspension's damping
    system = small_bridge_system(n_vehicles=1, n_modes=4, approach_length=APPROACH, vehicle=vehicle)
    motion = small_bridge_motion(seed=2, duration=4.0, pga_horizontal=1.5)
    names = ("speed_kmh", "secondary_damping_scale")
    theta = jnp.asarray([parameter_value(name, system) for name in names])
    n_steps, end = 180, 15.0
    k_start = window_start(system, n_steps, end)

    def response(th):
        at = apply_parameters(system, names, th, system)
        return smooth_response(at, motion, n_steps=n_steps, k_start=k_start, end=end, window=PeakWindow.whole_run())

    value = jax.jit(response)
    # one tangent after the other (on the CPU, as `sensitivities` takes them)
    tangent = jax.jit(lambda th, v: jax.jvp(lambda x: response(x).ks, (th,), (v,))[1])
    base = value(theta)
    assert int(base.status) == 0
    for j in range(len(names)):
        e = jnp.zeros(len(names)).at[j].set(1.0)
        h = 1e-6 * float(theta[j])
        grad = np.asarray(tangent(theta, e))
        fd = (np.asarray(value(theta + h * e).ks) - np.asarray(value(theta - h * e).ks)) / (2.0 * h)
        assert np.all(np.isfinite(grad))
        # where the measure is sensitive to the parameter (a relative change moves it by more than 1e-3 of
        # itself) within 1e-5 relative (measured: 1.1e-6 at most); elsewhere both at rounding
        sens = np.abs(grad * float(theta[j]) / np.asarray(base.ks))
        strong = sens > 1e-3
        assert strong.sum() >= 2, (names[j], sens)
        np.testing.assert_allclose(grad[strong], fd[strong], rtol=1e-5)
        weak = ~strong
        assert np.all(np.abs(grad[weak] - fd[weak]) * float(theta[j]) / np.abs(np.asarray(base.ks))[weak] < 1e-6)
