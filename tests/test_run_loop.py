"""The fixed-step loop's fused step against its unfused form: `ScanRungeKutta.step_evaluated` equals a step
followed by the field's own evaluation at its end, a lazy start equals a start that evaluates the field,
`drive_keeping` equals two drives, and the compiled run holds its field once."""

import re

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401  (float64)
from vbi_jax.coupled import jitted_linearisation
from vbi_jax.integrate import ScanRungeKutta
from vbi_jax.internal import (
    CoupledField,
    Run,
    drive,
    drive_keeping,
    production_observers,
    start,
    start_state,
)

from helpers import small_bridge_motion, small_bridge_system

OMEGA, ZETA = 2 * np.pi * 1.7, 0.04


def _oscillator(t, y):
    """A forced damped oscillator's (dy/dt, aux): aux its energy and the force (by-products of the field)."""
    force = jnp.sin(3.0 * t)
    dy = jnp.stack([y[1], -(OMEGA**2) * y[0] - 2 * ZETA * OMEGA * y[1] + force])
    return dy, {"energy": 0.5 * (y[1] ** 2 + OMEGA**2 * y[0] ** 2), "force": force}


@pytest.mark.parametrize("solver", [ScanRungeKutta(), ScanRungeKutta.rk4(), ScanRungeKutta.heun()])
def test_a_fused_step_is_a_step_and_the_field_at_its_end(solver):
    term = dfx.ODETerm(lambda t, y, args: _oscillator(t, y)[0])
    t0, t1, y0 = 0.3, 0.31, jnp.array([0.02, -0.4])
    f0, aux_start = _oscillator(t0, y0)
    y_ref = solver.step(term, t0, t1, y0, None, f0, False)[0]
    f_ref, aux_ref = _oscillator(t1, y_ref)
    step = jax.jit(solver.step_evaluated, static_argnums=0)
    y1, f1, aux1 = step(_oscillator, t0, t1, y0, f0)
    np.testing.assert_allclose(y1, y_ref, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(f1, f_ref, rtol=1e-14, atol=1e-14)
    for key in aux_ref:
        np.testing.assert_allclose(aux1[key], aux_ref[key], rtol=1e-14)
    # a step of length zero (a lazy start) is the field at the start, whatever the first stage given
    y1, f1, aux1 = step(_oscillator, t0, t0, y0, jnp.zeros(2))
    np.testing.assert_array_equal(y1, y0)
    np.testing.assert_allclose(f1, f0, rtol=1e-15)
    for key in aux_ref:
        np.testing.assert_allclose(aux1[key], aux_start[key], rtol=1e-15)


@pytest.fixture(scope="module")
def small_run():
    system = small_bridge_system(n_vehicles=1, n_modes=4, approach_length=5.0)
    motion = small_bridge_motion(seed=3, duration=2.0, dt=0.01, pga_horizontal=1.0)
    linear = jitted_linearisation(system)
    run = Run(CoupledField(system, motion, linear), system.start_time(), jnp.asarray(2e-3), ScanRungeKutta.rk4())
    return run, production_observers(system), start_state(system, linear)


def _close(a, b, rtol=1e-11):
    """Every leaf equal to `rtol` of its largest entry, or 1e-12 in SI units (round-off: the programs differ;
    the state and its rates are near zero, about 1e-14, a few steps from steady curving)."""
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        x, y = np.asarray(x, float), np.asarray(y, float)
        scale = np.max(np.abs(y[np.isfinite(y)]), initial=0.0)
        np.testing.assert_allclose(x, y, rtol=0, atol=rtol * scale + 1e-12)


def test_a_lazy_carry_is_started_by_the_loop(small_run):
    run, observers, y0 = small_run
    lazy, eager = start(run, observers, y0, lazy=True), start(run, observers, y0)
    assert bool(lazy.fresh) and eager.fresh is None
    for n in (0, 3):  # 0: the loop only starts it, as `start` does
        a = jax.jit(lambda c, n=n: drive(run, observers, c, until=jnp.asarray(n))[0])(lazy)
        b = jax.jit(lambda c, n=n: drive(run, observers, c, until=jnp.asarray(n))[0])(eager)
        assert int(a.k) == int(b.k) == n and not bool(a.fresh)
        _close((a.state, a.solver_state, a.observed), (b.state, b.solver_state, b.observed))
    with pytest.raises(ValueError, match="lazy carry"):
        drive(run, observers, lazy, steps=2)


def test_drive_keeping_is_two_drives(small_run):
    run, observers, y0 = small_run
    carry = start(run, observers, y0, lazy=True)

    @jax.jit
    def two(keep, until):
        first, _ = drive(run, observers, carry, until=jnp.minimum(keep, until))
        return first, drive(run, observers, first, until=until)[0]

    one = jax.jit(lambda keep, until: drive_keeping(run, observers, carry, until=until, keep=keep))
    for keep, until in ((4, 9), (0, 5), (12, 7)):
        kept, end = one(keep, until)
        ref_kept, ref_end = two(keep, until)
        assert int(kept.k) == min(keep, until) and int(end.k) == until
        _close((kept, end), (ref_kept, ref_end))


def _op_count(lowered) -> int:
    return len(re.findall(r"^\s*%\S+ = ", lowered.as_text(), flags=re.M))


def test_the_compiled_run_holds_its_field_once(small_run):
    """A step's stages, its end and a lazy start are one field in the program: the run's program is smaller
    than twice the field's own (a start or an end evaluated outside the stages' scan would each add one)."""
    run, observers, y0 = small_run
    field = jax.jit(lambda t, y: run.field(t, y)).lower(run.t0, y0)
    carry = start(run, observers, y0, lazy=True)
    program = jax.jit(lambda: drive(run, observers, carry, until=jnp.asarray(5))[0]).lower()
    n_field, n_program = _op_count(field), _op_count(program)
    assert n_field > 500  # the count sees the field
    assert n_program < 1.6 * n_field, (n_program, n_field)
