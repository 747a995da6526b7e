"""Fourier amplitude spectra and elastic response spectra of accelerograms (pure jnp)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import VbiInputError, check_positive


def fourier_amplitude_spectrum(acc, dt) -> tuple[Float[Array, " f"], Float[Array, "... f"]]:
    """Fourier amplitude spectrum of `acc` (m/s^2, time on the last axis) sampled at `dt` (s).

    The amplitude `|sum_j acc_j exp(-2 pi i k j / n)| * dt` is the discrete estimate of the continuous
    Fourier transform modulus |A(f)|, in m/s. A sine of amplitude A lasting T seconds (an integer number
    of cycles) gives A T / 2 at its frequency; Parseval reads sum(acc^2) dt = sum over all two-sided bins
    of amplitude^2 / (n dt).

    Arguments:
        acc: the acceleration (m/s^2), time on the last axis (n samples), any leading axes.
        dt: the sampling interval (s).

    Returns:
        `(freq_hz, amplitude)`: the non-negative FFT frequencies k / (n dt) (Hz), shape (f,), and the
        amplitudes (m/s), shape (..., f). Raises `VbiInputError` if a concrete `dt` is not finite and > 0.
    """
    if not isinstance(dt, jax.core.Tracer):
        dt = check_positive(dt, "dt", source="fourier_amplitude_spectrum")
    a = jnp.asarray(acc, dtype=jnp.float64)
    n = a.shape[-1]
    freq = jnp.fft.rfftfreq(n, dt)
    return freq, jnp.abs(jnp.fft.rfft(a, axis=-1)) * dt


class ResponseSpectrum(NamedTuple):
    """Elastic response spectrum of an SDOF oscillator at each period.

    `periods` (s), `sd` peak relative displacement (m), `sv` pseudo-velocity omega sd (m/s),
    `sa` pseudo-acceleration omega^2 sd (m/s^2), `damping` ratio.
    """

    periods: Float[Array, " p"]
    sd: Float[Array, " p"]
    sv: Float[Array, " p"]
    sa: Float[Array, " p"]
    damping: float


def nigam_jennings_coefficients(omega, zeta, dt) -> tuple[Float[Array, "... 2 2"], Float[Array, "... 2 2"]]:
    """Exact recurrence for u'' + 2 zeta omega u' + omega^2 u = -a(t), a linear between samples.

    Returns `(A, B)` with `[u, v]_{k+1} = A [u, v]_k + B [a_k, a_{k+1}]` (Nigam and Jennings 1969),
    valid for 0 <= zeta < 1; broadcasts over `omega` (rad/s).
    """
    w = jnp.asarray(omega, dtype=jnp.float64)
    z = jnp.asarray(zeta, dtype=jnp.float64)
    sq = jnp.sqrt(1.0 - z**2)
    wd = w * sq
    e = jnp.exp(-z * w * dt)
    s = jnp.sin(wd * dt)
    c = jnp.cos(wd * dt)
    a11 = e * (z / sq * s + c)
    a12 = e * s / wd
    a21 = -w / sq * e * s
    a22 = e * (c - z / sq * s)
    p = (2.0 * z**2 - 1.0) / (w**2 * dt)
    q = 2.0 * z / (w**3 * dt)
    b11 = e * ((p + z / w) * s / wd + (q + 1.0 / w**2) * c) - q
    b12 = -e * (p * s / wd + q * c) - 1.0 / w**2 + q
    cs = c - z / sq * s
    ws = wd * s + z * w * c
    b21 = e * ((p + z / w) * cs - (q + 1.0 / w**2) * ws) + 1.0 / (w**2 * dt)
    b22 = -e * (p * cs - q * ws) - 1.0 / (w**2 * dt)
    A = jnp.stack([jnp.stack([a11, a12], -1), jnp.stack([a21, a22], -1)], -2)
    B = jnp.stack([jnp.stack([b11, b12], -1), jnp.stack([b21, b22], -1)], -2)
    return A, B


@jax.jit
def _peak_displacement(acc: Float[Array, " n"], dt, omega: Float[Array, " p"], zeta) -> Float[Array, " p"]:
    A, B = nigam_jennings_coefficients(omega, zeta, dt)
    pairs = jnp.stack([acc[:-1], acc[1:]], axis=-1)  # (n-1, 2)

    def step(carry, ak):
        x, peak = carry  # x: (p, 2)
        x = jnp.einsum("pij,pj->pi", A, x) + jnp.einsum("pij,j->pi", B, ak)
        return (x, jnp.maximum(peak, jnp.abs(x[:, 0]))), None

    x0 = jnp.zeros((omega.shape[0], 2))
    (_, peak), _ = jax.lax.scan(step, (x0, jnp.zeros(omega.shape[0])), pairs)
    return peak


def response_spectrum(acc, dt, periods, damping: float = 0.05) -> ResponseSpectrum:
    """Elastic response spectrum of a ground acceleration `acc` (m/s^2) at `dt` (s).

    For each period T (s) the SDOF u'' + 2 zeta w u' + w^2 u = -acc (w = 2 pi / T), from rest, is
    integrated with the exact piecewise-linear recurrence of Nigam and Jennings (1969) (one `lax.scan`
    over time, vectorised over periods); `sd = max |u|`, `sv = w sd`, `sa = w^2 sd`. Jittable for fixed
    shapes.

    Arguments:
        acc: the ground acceleration (m/s^2), time on the last axis; it may carry leading batch axes (vmapped).
        dt: the sampling interval (s), > 0.
        periods: the periods T (s), a 1-D array of values > 0.
        damping: the damping ratio zeta, in [0, 1) (default 0.05).

    Returns:
        The `ResponseSpectrum` (`periods` (s), `sd` (m), `sv` (m/s), `sa` (m/s^2), each with `acc`'s batch
        axes before the period axis, and `damping`). Raises `VbiInputError` (for concrete, untraced values) if
        `periods` is not a non-empty 1-D array of finite values > 0, `damping` not in [0, 1), or `dt` not
        finite and > 0.
    """
    p_np = None
    try:
        p_np = np.asarray(periods, dtype=np.float64)
    except Exception:  # traced periods: no set-up check possible
        pass
    if p_np is not None:
        if p_np.ndim != 1 or p_np.size == 0 or not np.all(np.isfinite(p_np)) or np.any(p_np <= 0):
            raise VbiInputError(
                f"periods {periods!r}; expected a 1-D array of periods > 0 s",
                source="response_spectrum",
                field="periods",
            )
    if not isinstance(damping, jax.core.Tracer):
        dz = float(damping)
        if not (0.0 <= dz < 1.0):
            raise VbiInputError(
                f"damping = {dz}; expected 0 <= damping < 1", source="response_spectrum", field="damping"
            )
    if not isinstance(dt, jax.core.Tracer):
        check_positive(dt, "dt", source="response_spectrum")
    a = jnp.asarray(acc, dtype=jnp.float64)
    T = jnp.asarray(periods, dtype=jnp.float64)
    w = 2.0 * jnp.pi / T
    fn = lambda x: _peak_displacement(x, dt, w, damping)  # noqa: E731
    for _ in range(a.ndim - 1):
        fn = jax.vmap(fn)
    sd = fn(a)
    return ResponseSpectrum(periods=T, sd=sd, sv=w * sd, sa=w**2 * sd, damping=damping)
