"""The production vector field (`coupled_accelerations` with the linearised vehicle): the rail in nodal space
against the fitted rail table, and the field with the vehicle's precomputed algebra against the field that
forms it at every call, at random states under a ground motion. The field's values over whole runs are pinned
by tests/test_recorded_outputs.py."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.coupled import CoupledState, coupled_accelerations, initial_state
from vbi_jax.coupled import jitted_linearisation
from helpers import small_bridge_motion, small_bridge_system

RTOL = 1e-9


def _max_rel(a, b):
    """Per leaf, the largest |a - b| over the largest |b|; the worst leaf."""
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    return max(float(jnp.max(jnp.abs(x - y)) / jnp.maximum(jnp.max(jnp.abs(y)), 1e-300)) for x, y in zip(la, lb))


@pytest.fixture(scope="module")
def case():
    system = small_bridge_system(n_vehicles=2, n_modes=6, approach_length=15.0)
    linear = jitted_linearisation(system)
    motion = small_bridge_motion(seed=2, duration=4.0, pga_horizontal=2.0).without_metadata()
    return system, linear, motion


def test_nodal_rail_equals_the_fitted_table(case):
    # the rail in nodal space against the fitted table's vectors and projections, on and off the deck and
    # across the element and transition ends
    from vbi_jax.coupled._rail import rail_nodal_contact, rail_table_contact
    from vbi_jax.vehicle import dofs

    system = case[0]
    L, c = float(system.track_deck_length), system.deck_scale
    sw = jnp.linspace(-8.0, L + 8.0, 4 * 251).reshape(251, 4)  # per wheelset
    sig = jnp.repeat(sw, 2, axis=1)
    Q = jnp.asarray(np.random.default_rng(3).standard_normal((system.n_modes, 2)))
    rail = jnp.asarray((np.asarray(dofs.SIDE_SIGN) < 0).astype(np.int32))
    vals, proj = rail_table_contact(system.rail_table, sig * c, rail, c, Q)
    rc = rail_nodal_contact(system.rail_table, sw * c, c, Q)
    v = jnp.einsum("nwscj,nwjm->nwscm", rc.value_weights, rc.rows).reshape(vals.shape)
    for k in range(3):  # per component (Y, N, T) and per derivative order and component
        assert float(jnp.max(jnp.abs(v[:, :, k] - vals[:, :, k]))) <= 1e-12 * float(jnp.max(jnp.abs(vals[:, :, k])))
        for cmp in range(2):
            a, b = rc.proj[:, :, k, cmp], proj[:, :, k, cmp]
            assert float(jnp.max(jnp.abs(a - b))) <= 1e-12 * float(jnp.max(jnp.abs(b))), (k, cmp)


def test_a_wheelsets_two_rails_have_equal_lateral_modal_vectors(case):
    # both rails lie in the canted track plane of a rigid deck section, so a section's rotation about the deck
    # axis moves them alike in that plane: the shared batch's roll correction uses one rail's lateral rows for
    # the pair (`shared_accelerations`); their vertical (N) rows differ by the rotation times the gauge
    from vbi_jax.coupled._rail import rail_nodal_contact

    system = case[0]
    assert float(abs(system.track.cant)) > 0.05 and float(abs(system.track.curvature)) > 0.0
    L, c = float(system.track_deck_length), system.deck_scale
    sw = jnp.linspace(1.0, L - 1.0, 4 * 101).reshape(101, 4)
    rc = rail_nodal_contact(system.rail_table, sw * c, c, jnp.eye(system.n_modes), 3)
    weights = jnp.stack([rc.value_weights, rc.slope_weights], 2)  # (n, 4, value / slope, side, Y / N / T, 14)
    vr = jnp.einsum("nwvscj,nwjm->nwvscm", weights, rc.rows)
    for v in range(2):  # the value and its slope
        y, z = vr[:, :, v, :, 0], vr[:, :, v, :, 1]
        assert float(jnp.max(jnp.abs(y[:, :, 0] - y[:, :, 1]))) <= 1e-12 * float(jnp.max(jnp.abs(y)))
        assert float(jnp.max(jnp.abs(z[:, :, 0] - z[:, :, 1]))) > 1e-3 * float(jnp.max(jnp.abs(z)))


def test_precomputed_algebra_equals_the_algebra_formed_in_the_field(case):
    system, linear, motion = case
    y0 = initial_state(system, linear)
    m = system.n_modes
    no_algebra = eqx.tree_at(lambda v: v.algebra, linear, None, is_leaf=lambda x: x is None)
    both = jax.jit(
        lambda t, st: (
            coupled_accelerations(system, t, st, motion, linear),
            coupled_accelerations(system, t, st, motion, no_algebra),
        )
    )
    for i, t in enumerate((-0.2, 0.3, 1.1, 2.5)):
        k = jax.random.split(jax.random.PRNGKey(i), 4)
        # mm / mrad and cm/s about steady curving; the deck displaced, wheels across the whole deck over the times
        st = CoupledState(
            y0.qv + 2e-3 * jax.random.normal(k[0], y0.qv.shape),
            2e-2 * jax.random.normal(k[1], y0.qv.shape),
            2e-3 * jax.random.normal(k[2], (m,)),
            2e-2 * jax.random.normal(k[3], (m,)),
        )
        pre, formed = both(t, st)
        assert _max_rel(pre, formed) < RTOL, t
        assert float(jnp.max(jnp.abs(pre[0]))) > 0.0


def test_precomputed_products_equal_the_dense_contact_jacobians_at_displaced_states(case):
    # W_N varies in its x, y and phi entries (irregularity slope, the tread's normal rolled with the wheelset,
    # the contact point's arm): the algebra's products with M^-1 against W_N formed densely, at states
    # displaced by centimetres and 10 mrad so that the varying parts are far from negligible
    from vbi_jax.vehicle import RailInput, contact_constraint, contact_parts, dofs

    system, linear, _ = case
    params, tr, alg = system.train.vehicle, system.track, linear.algebra
    rng = np.random.default_rng(5)
    rails = RailInput.smooth()
    rails = eqx.tree_at(
        lambda r: (r.lateral, r.irregularity_lateral, r.irregularity_vertical),
        rails,
        (
            jnp.asarray(rng.normal(size=8) * 5e-3),
            jnp.asarray(rng.normal(size=(8, 3)) * 1e-2),
            jnp.asarray(rng.normal(size=(8, 3)) * 1e-2),
        ),
    )
    q = linear.q_ref.at[dofs.WHEELSET_ROWS].add(jnp.asarray(rng.normal(size=20) * 1e-2))
    qd = jnp.zeros(38)
    W = contact_constraint(params, tr, q, qd, rails, system.train.speed).W
    cols = contact_parts(params, tr, q, qd, rails, system.train.speed)[0]
    d = alg.increments(cols)
    assert float(jnp.min(jnp.max(jnp.abs(d[:, 1:]), axis=0))) > 5e-3  # the roll and arm parts really vary
    Mi = linear.mass_inverse
    X = jnp.asarray(rng.normal(size=38))
    lam = jnp.asarray(rng.normal(size=8) * 1e4)
    np.testing.assert_allclose(alg.schur_blocks(d), W.T @ Mi @ W, rtol=1e-10, atol=1e-10 * float(jnp.abs(Mi).max()))
    np.testing.assert_allclose(alg.transpose_product(X, d), W.T @ X, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(alg.mass_weighted(lam, d), Mi @ W @ lam, rtol=1e-10, atol=1e-12)
