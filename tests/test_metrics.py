"""Metrics: safety factors on hand-computed values, bounds of the smooth aggregates."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import vbi_jax  # noqa: F401  (float64)
from vbi_jax.metrics import (
    SafetyLimits,
    derailment_factor,
    ks_max,
    offload_factor,
    peak_metrics,
    pnorm_max,
    smooth_abs,
    smooth_exceedance,
)

from helpers import rel_err

_ks = jax.jit(ks_max)


def test_limits_from_vehicle_md():
    lim = SafetyLimits()
    assert (lim.derailment_factor, lim.offload_factor) == (0.8, 0.6)
    assert (lim.car_body_acc_vertical, lim.car_body_acc_lateral) == (2.0, 1.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.offload_factor = 0.7  # type: ignore[misc]


def test_derailment_and_offload_hand_values():
    # wheel load P0 = 43862.5 * 9.81 / 8 (car body only, a hand example), Q/P = 12 kN / 60 kN = 0.2
    Q = jnp.array([12e3, -30e3, 5e3])
    P = jnp.array([60e3, 40e3, 0.0])
    dq = np.asarray(derailment_factor(Q, P))
    assert rel_err(dq[0], 0.2) < 1e-15 and rel_err(dq[1], 0.75) < 1e-15
    assert np.isfinite(dq[2]) and dq[2] >= 5e3  # lifted wheel: large, finite
    assert np.isfinite(float(derailment_factor(1.0, -1e3)))
    g = jax.grad(lambda p: derailment_factor(12e3, p))(60e3)
    assert rel_err(g, -12e3 / 60e3**2) < 1e-12
    P0 = 43862.5 * 9.81 / 8
    assert rel_err(offload_factor(0.88 * P0, P0), 0.12) < 1e-12  # the paper's no-earthquake peak
    assert float(offload_factor(P0, P0)) == 0.0 and float(offload_factor(0.0, P0)) == 1.0


def test_peak_metrics():
    t = jnp.linspace(0, 1, 101)
    Q = jnp.stack([3e3 * jnp.sin(2 * np.pi * t), -9e3 * t], axis=1)
    P = jnp.stack([60e3 + 0 * t, 60e3 - 30e3 * t], axis=1)
    acc_v = 0.5 * jnp.sin(3 * t)
    acc_l = -1.8 * t
    pk = peak_metrics(Q, P, 60e3, acc_v, acc_l)
    assert rel_err(pk["derailment_factor"], 9e3 / 30e3) < 1e-12  # at t = 1 on wheel 2
    assert rel_err(pk["offload_factor"], 0.5) < 1e-12
    assert rel_err(pk["car_body_acc_vertical"], 0.5) < 1e-3  # sin(3 t) peaks at t = pi/6 inside [0, 1]
    assert rel_err(pk["car_body_acc_lateral"], 1.8) < 1e-12
    assert rel_err(pk["car_body_acc_lateral_ratio"], 1.2) < 1e-12
    assert rel_err(pk["derailment_factor_ratio"], 0.3 / 0.8) < 1e-12


@settings(max_examples=30, deadline=None)
@given(
    x=arrays(np.float64, st.sampled_from([1, 7, 50]), elements=st.floats(-1e3, 1e3)),
    rho=st.sampled_from([1.0, 10.0, 1e3, 1e6]),
)
def test_ks_bound(x, rho):
    ks = float(_ks(jnp.asarray(x), rho))
    m = float(np.max(x))
    assert np.isfinite(ks)
    tol = 1e-12 * max(1.0, abs(m))
    assert m - tol <= ks <= m + np.log(x.size) / rho + tol


def test_ks_gradient_and_axis():
    x = jnp.array([[1.0, 2.0, 3.0], [0.0, 0.0, 5.0]])
    g = jax.grad(lambda v: ks_max(v, 2.0))(x)
    assert rel_err(jnp.sum(g), 1.0) < 1e-12  # softmax weights
    w = np.exp(2 * np.asarray(x))
    np.testing.assert_allclose(g, w / w.sum(), rtol=1e-12)
    ks_rows = ks_max(x, 1e4, axis=1)
    np.testing.assert_allclose(ks_rows, [3.0, 5.0], atol=np.log(3) / 1e4)
    # equal entries: KS = max + ln(n)/rho exactly (the bound is tight)
    assert rel_err(ks_max(jnp.ones(4), 3.0), 1 + np.log(4) / 3) < 1e-14


def test_pnorm_bounds_and_gradient():
    x = jnp.array([0.3, -0.9, 0.5, 0.1])
    for p in (2.0, 8.0, 200.0):
        v = float(pnorm_max(x, p))
        assert 0.9 <= v <= 4 ** (1 / p) * 0.9 + 1e-15
    assert rel_err(pnorm_max(x, 2.0), np.linalg.norm(np.asarray(x))) < 1e-14
    assert np.isfinite(float(pnorm_max(jnp.array([1e200, 1e200]), 50.0)))  # no overflow
    g = jax.grad(lambda v: pnorm_max(v, 2.0))(x)
    np.testing.assert_allclose(g, np.asarray(x) / np.linalg.norm(np.asarray(x)), rtol=1e-12)
    assert np.all(np.isfinite(np.asarray(jax.grad(lambda v: pnorm_max(v, 4.0))(jnp.zeros(3)))))


def test_smooth_exceedance_and_abs():
    lim, w = 0.8, 0.01
    assert float(smooth_exceedance(lim, lim, w)) == 0.5
    assert float(smooth_exceedance(lim + 0.1, lim, w)) > 1 - np.exp(-10)
    assert float(smooth_exceedance(lim - 0.1, lim, w)) < np.exp(-10)
    g = jax.grad(smooth_exceedance)(lim, lim, w)
    assert rel_err(g, 1 / (4 * w)) < 1e-12
    assert abs(float(smooth_abs(-2.0, 1e-3)) - 2.0) < 1e-3
    assert float(jax.grad(lambda v: smooth_abs(v, 1e-3))(0.0)) == 0.0
