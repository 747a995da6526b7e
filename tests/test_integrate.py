"""The structural diffrax term and the generalised-alpha solver against closed forms."""

import diffrax as dfx
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401  (float64)
from vbi_jax.integrate import GeneralizedAlpha, StructuralTerm

OMEGA, ZETA = 2 * np.pi * 2.0, 0.05
F0, W = 1.0, 2 * np.pi * 1.3


def _harmonic_force(t, u, v, args):
    return jnp.array([F0 * jnp.sin(W * t)])


def _closed_form(t):
    """Damped SDOF from rest under F0 sin(W t): steady state plus the homogeneous part that matches rest."""
    wd = OMEGA * np.sqrt(1 - ZETA**2)
    den = (OMEGA**2 - W**2) ** 2 + (2 * ZETA * OMEGA * W) ** 2
    A = F0 * (OMEGA**2 - W**2) / den  # sin coefficient
    B = -F0 * 2 * ZETA * OMEGA * W / den  # cos coefficient
    up = A * np.sin(W * t) + B * np.cos(W * t)
    # homogeneous: exp(-z w t)(c1 cos wd t + c2 sin wd t), u(0) = 0, v(0) = 0
    c1 = -B
    c2 = (-(A * W) + ZETA * OMEGA * c1) / wd
    uh = np.exp(-ZETA * OMEGA * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    return up + uh


def _solve(solver, dt, ctrl=None, t1=4.0, diagonal=True):
    if diagonal:
        term = StructuralTerm(
            jnp.array([1.0]), jnp.array([2 * ZETA * OMEGA]), jnp.array([OMEGA**2]), _harmonic_force, diagonal=True
        )
    else:
        term = StructuralTerm(
            jnp.eye(1), jnp.array([[2 * ZETA * OMEGA]]), jnp.array([[OMEGA**2]]), _harmonic_force, diagonal=False
        )
    ts = jnp.linspace(0.0, t1, 81)
    sol = dfx.diffeqsolve(
        term,
        solver,
        0.0,
        t1,
        dt,
        (jnp.zeros(1), jnp.zeros(1)),
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=ctrl or dfx.ConstantStepSize(),
        max_steps=200_000,
    )
    return np.asarray(ts), np.asarray(sol.ys[0][:, 0])


@pytest.mark.parametrize("rho_inf", [1.0, 0.8])
@pytest.mark.parametrize("diagonal", [True, False])
def test_generalized_alpha_matches_closed_form(rho_inf, diagonal):
    ts, u = _solve(GeneralizedAlpha(rho_inf=rho_inf), 1e-3, diagonal=diagonal)
    ref = _closed_form(ts)
    assert np.max(np.abs(u - ref)) / np.max(np.abs(ref)) < 2e-4


def test_generalized_alpha_is_second_order():
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        ts, u = _solve(GeneralizedAlpha(), dt)
        errs.append(np.max(np.abs(u - _closed_form(ts))))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 1.8) and np.all(rates < 2.3), rates


def test_kvaerno5_reference_path_on_the_same_term():
    ts, u = _solve(dfx.Kvaerno5(), 1e-3, ctrl=dfx.PIDController(rtol=1e-9, atol=1e-12))
    ref = _closed_form(ts)
    assert np.max(np.abs(u - ref)) / np.max(np.abs(ref)) < 1e-6


def test_trapezoidal_rule_conserves_energy_of_undamped_oscillator():
    # rho_inf = 1 (average acceleration) conserves the energy of a free linear oscillator exactly
    k = jnp.array([4.0, 25.0])
    term = StructuralTerm(jnp.ones(2), jnp.zeros(2), k, lambda t, u, v, a: jnp.zeros(2), diagonal=True)
    sol = dfx.diffeqsolve(
        term,
        GeneralizedAlpha(rho_inf=1.0),
        0.0,
        50.0,
        0.05,
        (jnp.array([1.0, -0.5]), jnp.zeros(2)),
        saveat=dfx.SaveAt(steps=True),
        max_steps=2000,
    )
    u, v = sol.ys
    energy = 0.5 * jnp.sum(v**2 + k * u**2, axis=-1)
    # SaveAt(steps=True) pads the max_steps rows past the last step with inf: every step taken is finite
    n = int(sol.stats["num_accepted_steps"])
    assert n == 1000 and bool(jnp.all(jnp.isfinite(energy[:n])))
    assert bool(jnp.all(jnp.isinf(energy[n:])))
    assert float(jnp.max(jnp.abs(energy[:n] / energy[0] - 1.0))) < 1e-10


def test_numerical_dissipation_of_high_frequencies():
    # rho_inf < 1 damps a mode far above 1/dt, leaves a slow one nearly untouched
    k = jnp.array([1.0, 1e6])
    term = StructuralTerm(jnp.ones(2), jnp.zeros(2), k, lambda t, u, v, a: jnp.zeros(2), diagonal=True)
    sol = dfx.diffeqsolve(
        term,
        GeneralizedAlpha(rho_inf=0.5),
        0.0,
        2.0,
        0.01,
        (jnp.ones(2), jnp.zeros(2)),
        saveat=dfx.SaveAt(t1=True),
        max_steps=1000,
    )
    u = np.asarray(sol.ys[0][-1])
    assert abs(u[1]) < 1e-6  # 200 steps at spectral radius 0.5
    assert abs(u[0] - np.cos(2.0)) < 1e-3


@pytest.mark.parametrize(
    "make,order",
    [
        (lambda: __import__("vbi_jax").integrate.ScanRungeKutta(), 3),
        (lambda: __import__("vbi_jax").integrate.ScanRungeKutta.rk4(), 4),
        (lambda: __import__("vbi_jax").integrate.ScanRungeKutta.heun(), 2),
    ],
)
def test_scan_runge_kutta_order_and_agreement_with_diffrax(make, order):
    from vbi_jax.integrate import ScanRungeKutta  # noqa: F401

    term = dfx.ODETerm(
        lambda t, y, a: jnp.stack([y[1], -(OMEGA**2) * y[0] - 2 * ZETA * OMEGA * y[1] + F0 * jnp.sin(W * t)])
    )
    errs = []
    for dt in (8e-3, 4e-3, 2e-3):
        sol = dfx.diffeqsolve(term, make(), 0.0, 2.0, dt, jnp.zeros(2), saveat=dfx.SaveAt(t1=True), max_steps=5000)
        errs.append(abs(float(sol.ys[-1, 0]) - _closed_form(np.array([2.0]))[0]))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.35), rates
    if order == 3:  # the same tableau as diffrax's Bosh3 main stages: identical steps
        a = dfx.diffeqsolve(term, make(), 0.0, 1.0, 1e-2, jnp.zeros(2), saveat=dfx.SaveAt(t1=True), max_steps=500)
        b = dfx.diffeqsolve(term, dfx.Bosh3(), 0.0, 1.0, 1e-2, jnp.zeros(2), saveat=dfx.SaveAt(t1=True), max_steps=500)
        assert float(jnp.max(jnp.abs(a.ys - b.ys))) < 1e-13
