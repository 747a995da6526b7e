"""The restructured production field (`coupled_accelerations` with the linearised vehicle: precomputed vehicle
algebra) against the implementation it replaces (`_coupled_accelerations_reference`): the same outputs to
round-off at random states under a ground motion, and over a short run (peaks and final state)."""

import types

import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.bridge import BridgeSpec
from vbi_jax.coupled import CoupledState, build_coupled_system, initial_state, jitted_linearisation, simulate
from vbi_jax.coupled import _simulate, _step
from vbi_jax.coupled._system import _coupled_accelerations_reference, coupled_accelerations
from vbi_jax.ground import synthetic_ground_motion

RTOL = 1e-9


def _max_rel(a, b):
    """Per leaf, the largest |a - b| over the largest |b|; the worst leaf."""
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    return max(float(jnp.max(jnp.abs(x - y)) / jnp.maximum(jnp.max(jnp.abs(y)), 1e-300)) for x, y in zip(la, lb))


@pytest.fixture(scope="module")
def case():
    system = build_coupled_system(
        BridgeSpec(max_deck_element=6.0, pier_elements=4), n_vehicles=2, n_modes=6, approach_length=15.0
    )
    linear = jitted_linearisation(system)
    motion = synthetic_ground_motion(seed=2, duration=4.0, pga_horizontal=2.0).without_metadata()
    return system, linear, motion


def test_nodal_rail_equals_the_fitted_table(case):
    # the rail in nodal space against the fitted table's vectors and projections, on and off the deck and
    # across the element and transition ends
    import numpy as np

    from vbi_jax.coupled._rail import rail_nodal_contact, rail_table_contact
    from vbi_jax.vehicle._dynamics import SIDE_SIGN

    system = case[0]
    L, c = float(system.track_deck_length), system.deck_scale
    sw = jnp.linspace(-8.0, L + 8.0, 4 * 251).reshape(251, 4)  # per wheelset
    sig = jnp.repeat(sw, 2, axis=1)
    Q = jnp.asarray(np.random.default_rng(3).standard_normal((system.n_modes, 2)))
    rail = jnp.asarray((SIDE_SIGN < 0).astype(np.int32))
    vals, proj = rail_table_contact(system.rail_table, sig * c, rail, c, Q)
    rc = rail_nodal_contact(system.rail_table, sw * c, c, Q)
    v = jnp.einsum("nwscj,nwjm->nwscm", rc.value_weights, rc.rows).reshape(vals.shape)
    for k in range(3):  # per component (Y, N, T) and per derivative order and component
        assert float(jnp.max(jnp.abs(v[:, :, k] - vals[:, :, k]))) <= 1e-12 * float(jnp.max(jnp.abs(vals[:, :, k])))
        for cmp in range(2):
            a, b = rc.proj[:, :, k, cmp], proj[:, :, k, cmp]
            assert float(jnp.max(jnp.abs(a - b))) <= 1e-12 * float(jnp.max(jnp.abs(b))), (k, cmp)


def test_field_equals_reference_at_random_states(case):
    system, linear, motion = case
    y0 = initial_state(system, linear)
    m = system.n_modes
    both = jax.jit(
        lambda t, st: (
            coupled_accelerations(system, t, st, motion, linear),
            _coupled_accelerations_reference(system, t, st, motion, linear),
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
        lean, ref = both(t, st)
        assert _max_rel(lean, ref) < RTOL, t
    # a `LinearVehicle` without its precomputed algebra: formed in the field, the same result
    no_algebra = eqx.tree_at(lambda v: v.algebra, linear, None, is_leaf=lambda x: x is None)
    lean2 = jax.jit(lambda t, st: coupled_accelerations(system, t, st, motion, no_algebra))(t, st)
    assert _max_rel(lean2, ref) < RTOL


def test_run_equals_reference_run(case, monkeypatch):
    system, linear, motion = case
    kw = dict(t_end=0.3, dt=5e-3, en14363_evaluation=None)
    lean = simulate(system, motion, **kw)
    # the same run with the reference field: a fresh compilation of the production path (a new function
    # object, so no cached trace of the lean field answers) that calls it
    f = _simulate.production_run.__wrapped__
    fresh = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
    monkeypatch.setattr(_step, "coupled_accelerations", _coupled_accelerations_reference)
    monkeypatch.setattr(_simulate, "production_run", eqx.filter_jit(fresh))
    ref = simulate(system, motion, **kw)
    assert int(lean.status) == int(ref.status) == 0
    # the runs differ in round-off (a vacuous comparison of one run with itself would give exact zeros)
    assert float(jnp.max(jnp.abs(lean.final_state.qv - ref.final_state.qv))) > 0.0
    assert _max_rel(lean.peaks, ref.peaks) < RTOL
    assert _max_rel(lean.final_state, ref.final_state) < RTOL
