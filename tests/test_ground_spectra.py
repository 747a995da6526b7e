"""Fourier amplitude and response spectra against closed forms and a second method."""

from __future__ import annotations

import numpy as np
import jax
import pytest
import scipy.linalg
import scipy.signal

from tests.helpers import rel_err
from vbi_jax._errors import VbiInputError
from vbi_jax.ground import (
    fourier_amplitude_spectrum,
    nigam_jennings_coefficients,
    response_spectrum,
    synthetic_ground_motion,
)


def test_fas_of_a_sine_and_parseval():
    A, f0, dt, T = 2.0, 2.0, 0.01, 10.0
    t = np.arange(int(round(T / dt))) * dt
    freq, amp = fourier_amplitude_spectrum(A * np.sin(2 * np.pi * f0 * t), dt)
    freq, amp = np.asarray(freq), np.asarray(amp)
    k = int(np.argmin(np.abs(freq - f0)))
    assert abs(freq[k] - f0) < 1e-12
    assert rel_err(amp[k], A * T / 2) < 1e-12  # |A(f0)| = A T / 2
    assert np.max(np.delete(amp, k)) < 1e-10 * amp[k]
    # Parseval on noise (odd and even n): sum a^2 dt = sum_two-sided |A|^2 / (n dt)
    rng = np.random.default_rng(0)
    for n in (1000, 1001):
        a = rng.normal(size=n)
        _, amp = fourier_amplitude_spectrum(a, dt)
        amp = np.asarray(amp)
        w = np.full(amp.shape, 2.0)
        w[0] = 1.0
        if n % 2 == 0:
            w[-1] = 1.0
        assert rel_err(np.sum(w * amp**2) / (n * dt), np.sum(a**2) * dt) < 1e-12
    # batch axes
    _, amp3 = fourier_amplitude_spectrum(np.stack([a, 2 * a]), dt)
    np.testing.assert_allclose(np.asarray(amp3[1]), 2 * np.asarray(amp3[0]), rtol=1e-13)


def _expm_recurrence(w, z, dt):
    """Second method: exact discretisation of the SDOF with linear forcing by the matrix exponential."""
    M = np.zeros((4, 4))
    M[:2, :2] = [[0.0, 1.0], [-w * w, -2 * z * w]]
    M[1, 2] = -1.0
    M[2, 3] = 1.0
    E = scipy.linalg.expm(M * dt)
    B = np.stack([E[:2, 2] - E[:2, 3] / dt, E[:2, 3] / dt], axis=-1)
    return E[:2, :2], B


@pytest.mark.parametrize("w,z,dt", [(6.283, 0.05, 0.005), (120.0, 0.2, 0.01), (1.0, 0.0, 0.02), (2000.0, 0.05, 0.005)])
def test_nigam_jennings_coefficients_equal_matrix_exponential(w, z, dt):
    A, B = nigam_jennings_coefficients(w, z, dt)
    Ar, Br = _expm_recurrence(w, z, dt)
    np.testing.assert_allclose(np.asarray(A), Ar, rtol=1e-10, atol=1e-12 * np.max(np.abs(Ar)))
    np.testing.assert_allclose(np.asarray(B), Br, rtol=1e-8, atol=1e-10 * np.max(np.abs(Br)))


def test_response_to_a_long_sine_is_the_steady_state_amplification():
    """Sa = A / sqrt((1 - r^2)^2 + (2 zeta r)^2) for a slowly ramped long sine; 1 / (2 zeta) at resonance."""
    A, f_in, zeta, dt = 1.5, 1.0, 0.05, 0.005
    t = np.arange(0.0, 90.0, dt)
    ramp = np.where(t < 30.0, 0.5 * (1 - np.cos(np.pi * t / 30.0)), 1.0)  # slow start: no transient overshoot
    a = A * ramp * np.sin(2 * np.pi * f_in * t)
    r = np.array([1.0, 0.5, 0.8, 1.25, 2.0])
    periods = r / f_in  # r = W / w = T / T_in
    rs = response_spectrum(a, dt, periods, damping=zeta)
    daf = 1.0 / np.sqrt((1 - r**2) ** 2 + (2 * zeta * r) ** 2)
    np.testing.assert_allclose(np.asarray(rs.sa), A * daf, rtol=0.01)
    assert rel_err(rs.sa[0], A / (2 * zeta)) < 0.01
    w = 2 * np.pi / periods
    np.testing.assert_allclose(np.asarray(rs.sd) * w**2, np.asarray(rs.sa), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(rs.sd) * w, np.asarray(rs.sv), rtol=1e-13)


@pytest.fixture(scope="module")
def synth():
    return synthetic_ground_motion(seed=4, duration=5.0)  # same shape as other tests: one compile


def test_response_spectrum_equals_scipy_lsim(synth):
    a = np.asarray(synth.acc[0])
    dt = float(synth.dt)
    t = np.arange(a.size) * dt
    periods = np.array([0.1, 0.5, 2.0])
    rs = response_spectrum(a, dt, periods, damping=0.05)
    for T, sd in zip(periods, np.asarray(rs.sd)):
        w = 2 * np.pi / T
        sys = scipy.signal.lti([[0, 1], [-w * w, -0.1 * w]], [[0], [-1]], [[1, 0]], [[0]])
        _, u, _ = scipy.signal.lsim(sys, a, t)  # linear interpolation of the input, matrix exponential
        assert rel_err(sd, np.max(np.abs(u))) < 1e-8


def test_short_period_tends_to_pga_and_batching(synth):
    acc = np.asarray(synth.acc)
    dt = float(synth.dt)
    rs = response_spectrum(acc, dt, np.array([0.002, 0.01, 1.0]), damping=0.05)
    assert rs.sa.shape == (3, 3)
    pga = np.max(np.abs(acc), axis=-1)
    np.testing.assert_allclose(np.asarray(rs.sa[:, 0]), pga, rtol=2e-3)
    np.testing.assert_allclose(np.asarray(rs.sa[:, 1]), pga, rtol=5e-2)
    single = response_spectrum(acc[1], dt, np.array([0.002, 0.01, 1.0]), damping=0.05)
    np.testing.assert_allclose(np.asarray(rs.sa[1]), np.asarray(single.sa), rtol=1e-13)
    # jittable and differentiable in the record's scale
    _, g = jax.jvp(lambda s: response_spectrum(s * acc[0], dt, np.array([0.3]), 0.05).sa[0], (1.0,), (1.0,))
    assert rel_err(g, response_spectrum(acc[0], dt, np.array([0.3]), 0.05).sa[0]) < 1e-10  # Sa is linear in s


def test_response_spectrum_bad_input():
    with pytest.raises(VbiInputError, match="periods"):
        response_spectrum(np.zeros(10), 0.01, np.array([0.0, 1.0]))
    with pytest.raises(VbiInputError, match="damping"):
        response_spectrum(np.zeros(10), 0.01, np.array([1.0]), damping=1.2)
    with pytest.raises(VbiInputError, match="dt"):
        response_spectrum(np.zeros(10), -0.01, np.array([1.0]))
    with pytest.raises(VbiInputError, match="dt"):
        fourier_amplitude_spectrum(np.zeros(10), 0.0)
