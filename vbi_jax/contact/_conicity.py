"""Equivalent conicity of a wheelset on its track (EN 15302) and its kinematic (Klingel) wavelength, from the
wheelset's rolling-radius difference function Delta r(y).

Set-up and reporting code in numpy / scipy: it is evaluated once per profile pair (or per table), never
traced, vmapped or differentiated, and it is not on the solver's path.

**Conventions.** `y` is the lateral displacement of the wheelset relative to the track (m). `Delta r(y)`
(m) is the rolling radius of the wheel towards which the wheelset moves minus that of the other wheel, so
that coned wheels of conicity `lambda` give `Delta r = 2 lambda y` and a stable wheelset has
`Delta r` rising through zero at its centred (equilibrium) position `y0`. `r0` is the nominal rolling
radius (m) and `e0` half the lateral distance between the two wheels' contact points (m; the knife-edge
model's half gauge `b`, `Track.half_gauge`; 0.75 m at standard gauge).

**The free wheelset's kinematic motion.** Rolling without slip at speed V, a wheelset with yaw angle psi
moves laterally at dy/dt = V psi, and the two wheels' rolling radii r0 +- Delta r/2 turn it at
dpsi/dt = -V Delta r(y) / (2 e0 r0). In the arc length x = V t:

    y' = psi,   psi' = -Delta r(y) / (2 e0 r0),   so   y'' = -Delta r(y) / (2 e0 r0),

nonlinear in y through Delta r. With Delta r = 2 lambda y it is harmonic with the wavenumber
sqrt(lambda / (e0 r0)): Klingel's wavelength L = 2 pi sqrt(e0 r0 / lambda). Its first integral,
psi^2 = (C - S(y)) / (e0 r0) with S(y) = integral of Delta r from y0 to y, gives the half wavelength of
the nonlinear motion between its turning points y_min and y_max (S(y_min) = S(y_max) = C) as the
integral of dy / psi.

**Equivalent conicity (EN 15302).** EN 15302 defines the equivalent conicity at the lateral amplitude
y-hat as the conicity of the coned wheelset whose kinematic motion has the same wavelength as the given
wheelset's motion of amplitude y-hat (half its peak-to-peak excursion y_max - y_min); it sets no limits.
The equivalent conicity is commonly quoted at y-hat = 3 mm (`EN15302_AMPLITUDE`), the amplitude at which
the TSI LOC&PAS assesses it for standard-gauge track and wheelsets with at least 7 mm between track gauge
and flange-face spacing. The standard's informative annexes give two ways to compute it, both here
(`equivalent_conicity`'s `method`):

- `"kinematic"` (Annex B, integration of the nonlinear differential equation): the wavelength L of the
  nonlinear motion above, by quadrature of its first integral, and lambda_eq = 4 pi^2 e0 r0 / L^2
  (Klingel's formula inverted). This is the definition itself, and the default. e0 r0 cancels: the
  result does not depend on them.
- `"regression"` (Annex C, linear regression of the Delta r function): the slope of the least-squares
  straight line through Delta r over y0 +- y-hat, halved. With `weighting="sinusoidal"` (the default)
  each y is weighted by the time a sinusoidal motion of amplitude y-hat spends there, 1 / sqrt(y-hat^2 -
  (y - y0)^2): the slope is then the first Fourier harmonic of Delta r along y = y0 + y-hat sin(phi), the
  harmonic linearisation (describing function) of Delta r, lambda_eq = (1 / (2 pi y-hat)) integral over
  phi of Delta r(y0 + y-hat sin phi) sin phi. `weighting="uniform"` gives the unweighted regression
  over equally spaced y.

For coned wheels all of them give lambda. For Delta r = 2 lambda y + c y^3 the harmonic linearisation
gives lambda + (3/8) c y-hat^2, the uniform regression lambda + (3/10) c y-hat^2, and the kinematic
definition the exact (elliptic-integral) wavelength of the Duffing oscillator, to which the harmonic
linearisation is the first-order approximation.

**Delta r as data.** `delta_r` is either a numpy-vectorised callable `f(y) -> Delta r` (m -> m), whose
integrals are Gauss-Legendre quadratures (exact to rounding for smooth functions), or a pair of sampled
arrays `(y, Delta r)` (m, strictly increasing y), taken as the piecewise-linear function through the
samples, whose integrals and regression moments are evaluated exactly (a jump of the contact point is a
steep segment). Pass real profiles' Delta r, which has kinks and jumps, as samples.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .._errors import VbiInputError, check_positive

#: The lateral amplitude y-hat (m) at which the equivalent conicity is commonly quoted and the TSI LOC&PAS
#: assesses it (track gauge minus flange-face spacing at least 7 mm): 3 mm.
EN15302_AMPLITUDE = 3.0e-3

_GL_SEGMENT_POINTS = 64  # Gauss-Legendre points per integral of a callable Delta r
_GL_WAVELENGTH_POINTS = 1024  # per half of the wavelength's quadrature
_CHEBYSHEV_POINTS = 4096  # midpoints of the phase for the sinusoidal regression of a callable Delta r
_SOURCE = "equivalent conicity"


@functools.cache
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1], computed once when first needed (1024 points take a
    tenth of a second: not at import)."""
    return np.polynomial.legendre.leggauss(n)


class _RollingRadiusDifference:
    """Delta r(y) as a callable or as piecewise-linear samples: values, integrals, the equilibrium y0 and the
    regression moments."""

    def __init__(self, delta_r):
        if callable(delta_r):
            self._function = delta_r
            self._y = None
            self.y_range = (-np.inf, np.inf)
        else:
            try:
                y, dr = (np.asarray(a, dtype=float) for a in delta_r)
            except (TypeError, ValueError):
                raise VbiInputError(
                    "expected a callable Delta r(y) or a pair of sampled arrays (y, Delta r) in m",
                    source=_SOURCE,
                    field="delta_r",
                ) from None
            if y.ndim != 1 or y.shape != dr.shape or y.size < 2:
                raise VbiInputError(
                    f"expected two 1-D arrays (y, Delta r) of one length >= 2, got shapes {y.shape} and {dr.shape}",
                    source=_SOURCE,
                    field="delta_r",
                )
            if not (np.all(np.isfinite(y)) and np.all(np.isfinite(dr))):
                raise VbiInputError("expected finite samples (y, Delta r)", source=_SOURCE, field="delta_r")
            if not np.all(np.diff(y) > 0):
                k = int(np.argmin(np.diff(y)))
                raise VbiInputError(
                    f"expected strictly increasing y, got y[{k}] = {y[k]!r} m, y[{k + 1}] = {y[k + 1]!r} m",
                    source=_SOURCE,
                    field="delta_r",
                )
            self._function = None
            self._y, self._dr = y, dr
            self._slope = np.diff(dr) / np.diff(y)
            # the integral from y[0] to each sample
            self._cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (dr[1:] + dr[:-1]) * np.diff(y))])
            self.y_range = (float(y[0]), float(y[-1]))

    def value(self, y):
        """Delta r at `y` (m)."""
        if self._function is not None:
            return np.asarray(self._function(np.asarray(y, dtype=float)), dtype=float)
        return np.interp(y, self._y, self._dr)

    def integral(self, start, length):
        """The integral of Delta r from `start` to `start + length` (arrays broadcast; `length` may be
        negative), m^2. The interval's length enters as given, so that short intervals at a turning point
        keep their relative accuracy."""
        start, length = np.broadcast_arrays(np.asarray(start, dtype=float), np.asarray(length, dtype=float))
        if self._function is not None:
            nodes, weights = _gauss_legendre(_GL_SEGMENT_POINTS)
            half = 0.5 * length
            points = (start + half)[..., None] + half[..., None] * nodes
            return half * (self.value(points) @ weights)
        # exact for the piecewise-linear samples: the trapezoid on each piece, the partial piece at `start`
        # measured from `start`, the one at the end from the given length (not from the rounded end point)
        y, cumulative, last = self._y, self._cumulative, self._y.size - 2
        end, n, up = start + length, np.abs(length), length >= 0.0
        sign = np.where(up, 1.0, -1.0)
        k_start = np.where(up, np.searchsorted(y, start, "right"), np.searchsorted(y, start, "left")) - 1
        k_end = np.where(up, np.searchsorted(y, end, "left"), np.searchsorted(y, end, "right")) - 1
        k_start, k_end = np.clip(k_start, 0, last), np.clip(k_end, 0, last)
        after_start, after_end = np.minimum(k_start + 1, last + 1), np.minimum(k_end + 1, last + 1)
        knot_start = np.where(up, y[after_start], y[k_start])  # the first knot passed
        knot_end = np.where(up, y[k_end], y[after_end])  # the last knot passed
        first = np.abs(knot_start - start)
        rest = n - first - np.abs(knot_end - knot_start)
        whole = np.where(up, cumulative[k_end] - cumulative[after_start], cumulative[after_end] - cumulative[k_start])
        across = whole + sign * 0.5 * (
            first * (self.value(start) + self.value(knot_start)) + rest * (self.value(knot_end) + self.value(end))
        )
        same_piece = sign * 0.5 * n * (self.value(start) + self.value(end))
        return np.where(k_start == k_end, same_piece, across)

    def equilibrium(self) -> float:
        """The centred position y0 (m): the zero of Delta r nearest y = 0 where Delta r rises."""
        if float(self.value(0.0)) == 0.0:
            return 0.0
        if self._function is None:
            y, dr = self._y, self._dr
            rising = np.nonzero((dr[:-1] <= 0.0) & (dr[1:] > 0.0))[0]
            if rising.size == 0:
                raise VbiInputError(
                    "Delta r does not rise through zero within the samples: no centred position",
                    source=_SOURCE,
                    field="delta_r",
                )
            roots = y[rising] - dr[rising] / self._slope[rising]
            return float(roots[np.argmin(np.abs(roots))])
        grid = np.linspace(-0.02, 0.02, 4001)
        values = self.value(grid)
        rising = np.nonzero((values[:-1] <= 0.0) & (values[1:] > 0.0))[0]
        if rising.size == 0:
            raise VbiInputError(
                "Delta r does not rise through zero within +-20 mm: no centred position", source=_SOURCE
            )
        k = rising[np.argmin(np.abs(grid[rising]))]
        return float(brentq(lambda y: float(self.value(y)), grid[k], grid[k + 1], xtol=1e-18, rtol=8.9e-16))

    def check_inside(self, low: float, high: float, amplitude: float) -> None:
        lo, hi = self.y_range
        if low < lo or high > hi:
            raise VbiInputError(
                f"the motion of amplitude {amplitude * 1e3:g} mm reaches y in [{low * 1e3:.4g}, {high * 1e3:.4g}] "
                f"mm, outside the samples' range [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm",
                source=_SOURCE,
                field="amplitude",
            )

    def first_moment(self, centre: float, amplitude: float, weighting: str) -> float:
        """The integral of Delta r(centre + u) u w(u) over |u| <= amplitude, with w = 1 / sqrt(a^2 - u^2)
        (sinusoidal) or w = 1 (uniform), m^3 (sinusoidal) or m^4 (uniform)."""
        if self._function is not None:
            if weighting == "sinusoidal":  # Gauss-Chebyshev: u = a sin(phi), du / sqrt(a^2 - u^2) = dphi
                n = _CHEBYSHEV_POINTS
                sin_phi = np.sin(2.0 * np.pi * (np.arange(n) + 0.5) / n)
                return float(np.pi * amplitude * np.mean(self.value(centre + amplitude * sin_phi) * sin_phi))
            nodes, weights = _gauss_legendre(_GL_SEGMENT_POINTS)
            u = amplitude * nodes
            return float(amplitude * np.sum(weights * self.value(centre + u) * u))
        # piecewise linear: on each piece Delta r = p + q u, and the moments of u and u^2 are closed forms
        knots = np.clip(self._y - centre, -amplitude, amplitude)
        ua, ub = knots[:-1], knots[1:]
        q = self._slope
        p = self._dr[:-1] - q * (self._y[:-1] - centre)
        if weighting == "sinusoidal":

            def first(u):  # integral of u / sqrt(a^2 - u^2)
                return -np.sqrt(np.maximum(amplitude * amplitude - u * u, 0.0))

            def second(u):  # integral of u^2 / sqrt(a^2 - u^2)
                return 0.5 * amplitude * amplitude * np.arcsin(u / amplitude) + 0.5 * u * first(u)

        else:

            def first(u):
                return 0.5 * u * u

            def second(u):
                return u * u * u / 3.0

        return float(np.sum(p * (first(ub) - first(ua)) + q * (second(ub) - second(ua))))


def _amplitudes(amplitude) -> np.ndarray:
    a = np.asarray(amplitude, dtype=float)
    if a.ndim > 1 or a.size == 0 or not np.all(np.isfinite(a)) or not np.all(a > 0.0):
        raise VbiInputError(
            f"expected a positive amplitude in m or a 1-D array of them, got {amplitude!r}",
            source=_SOURCE,
            field="amplitude",
        )
    return a


def _per_amplitude(values, amplitude):
    out = np.asarray(values, dtype=float)
    return float(out) if np.ndim(amplitude) == 0 else out


def _turning_points(dr: _RollingRadiusDifference, y0: float, amplitude: float) -> tuple[float, float]:
    """(y_min, y_max) of the kinematic motion of amplitude `amplitude` about `y0`: S(y_min) = S(y_max) with
    y_max - y_min = 2 amplitude."""

    def energy_balance(t):  # S(y0 + t) - S(y0 + t - 2 a) = integral of Delta r over the excursion
        return float(dr.integral(y0 + t - 2.0 * amplitude, 2.0 * amplitude))

    # y_max = y0 + t with t in [0, 2 a], narrowed to the excursions that stay within the data
    lo, hi = dr.y_range
    t_low, t_high = max(0.0, lo - y0 + 2.0 * amplitude), min(2.0 * amplitude, hi - y0)
    if not (t_low < t_high and energy_balance(t_low) < 0.0 < energy_balance(t_high)):
        raise VbiInputError(
            f"no motion of amplitude {amplitude * 1e3:g} mm about y0 = {y0 * 1e3:g} mm within the data's "
            f"y range [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm (the excursion must reach where Delta r restores "
            "the wheelset on both sides)",
            source=_SOURCE,
            field="amplitude",
        )
    t = brentq(energy_balance, t_low, t_high, xtol=1e-18, rtol=8.9e-16, maxiter=500)
    return y0 + t - 2.0 * amplitude, y0 + t


def _half_wavelength(dr: _RollingRadiusDifference, y_min: float, y_max: float, e0_r0: float) -> float:
    """The arc length of the kinematic motion from y_min to y_max: the integral of dy / psi with psi^2 =
    (C - S(y)) / (e0 r0), over y = y_c + a sin(theta) (a = (y_max - y_min) / 2), which removes the
    inverse-square-root singularities at the turning points."""
    nodes, weights = _gauss_legendre(_GL_WAVELENGTH_POINTS)
    a = 0.5 * (y_max - y_min)
    total = 0.0
    for side in (-1.0, 1.0):  # theta in [-pi/2, 0] and [0, pi/2], each measured from its nearer turning point
        theta = 0.25 * np.pi * (nodes + side)
        sin_theta, cos_theta = np.sin(theta), np.cos(theta)
        # C - S(y) as the integral from the nearer turning point, over its distance from it taken without
        # cancellation: a (1 -+ sin theta) = a cos^2 theta / (1 +- sin theta)
        if side > 0:
            energy = -dr.integral(y_max, -a * cos_theta**2 / (1.0 + sin_theta))
        else:
            energy = -dr.integral(y_min, a * cos_theta**2 / (1.0 - sin_theta))
        energy = np.maximum(energy, np.finfo(float).tiny)
        total += 0.25 * np.pi * float(np.sum(weights * a * cos_theta * np.sqrt(e0_r0 / energy)))
    return total


def klingel_wavelength(conicity, r0, e0):
    """Klingel's kinematic wavelength of a wheelset with coned wheels, L = 2 pi sqrt(e0 r0 / lambda).

    **Arguments:**

    - `conicity`: the (equivalent) conicity lambda, - (a number or an array).
    - `r0`: the nominal rolling radius, m.
    - `e0`: half the lateral distance between the two wheels' contact points, m.

    **Returns:**

    The wavelength of the free wheelset's kinematic sinusoidal motion, m (a float, or an array shaped as
    `conicity`).
    """
    r0 = check_positive(r0, "r0", source=_SOURCE)
    e0 = check_positive(e0, "e0", source=_SOURCE)
    lam = np.asarray(conicity, dtype=float)
    if not np.all(lam > 0.0):
        raise VbiInputError(f"expected a conicity > 0, got {conicity!r}", source=_SOURCE, field="conicity")
    return _per_amplitude(2.0 * np.pi * np.sqrt(e0 * r0 / lam), conicity)


def conicity_from_wavelength(wavelength, r0, e0):
    """The conicity whose Klingel wavelength is `wavelength`: lambda = 4 pi^2 e0 r0 / L^2.

    **Arguments:**

    - `wavelength`: the kinematic wavelength L, m (a number or an array).
    - `r0`: the nominal rolling radius, m.
    - `e0`: half the lateral distance between the two wheels' contact points, m.

    **Returns:**

    The conicity, - (a float, or an array shaped as `wavelength`).
    """
    r0 = check_positive(r0, "r0", source=_SOURCE)
    e0 = check_positive(e0, "e0", source=_SOURCE)
    length = np.asarray(wavelength, dtype=float)
    if not np.all(length > 0.0):
        raise VbiInputError(f"expected a wavelength > 0, got {wavelength!r}", source=_SOURCE, field="wavelength")
    return _per_amplitude(4.0 * np.pi**2 * e0 * r0 / length**2, wavelength)


def kinematic_wavelength(delta_r, amplitude, r0, e0):
    """The wavelength of a free wheelset's nonlinear kinematic motion y'' = -Delta r(y) / (2 e0 r0) at the
    lateral amplitude y-hat, by quadrature of its first integral (EN 15302 Annex B).

    **Arguments:**

    - `delta_r`: the rolling-radius difference, a numpy-vectorised callable `f(y)` (m -> m) or a pair of
      sampled arrays `(y, Delta r)` in m (see the module's notes).
    - `amplitude`: the lateral amplitude y-hat, half the peak-to-peak excursion, m (a number or a 1-D array).
    - `r0`: the nominal rolling radius, m.
    - `e0`: half the lateral distance between the two wheels' contact points, m.

    **Returns:**

    The wavelength in arc length, m, per amplitude (a float, or an array shaped as `amplitude`).
    """
    e0_r0 = check_positive(e0, "e0", source=_SOURCE) * check_positive(r0, "r0", source=_SOURCE)
    dr = _RollingRadiusDifference(delta_r)
    y0 = dr.equilibrium()
    out = []
    for a in _amplitudes(amplitude).ravel():
        y_min, y_max = _turning_points(dr, y0, a)
        out.append(2.0 * _half_wavelength(dr, y_min, y_max, e0_r0))
    return _per_amplitude(np.reshape(out, np.shape(amplitude)), amplitude)


def equivalent_conicity(delta_r, amplitude=EN15302_AMPLITUDE, *, method="kinematic", weighting="sinusoidal"):
    """The equivalent conicity of a wheelset at the lateral amplitude y-hat, by the methods of EN 15302.

    `method="kinematic"` (the default): EN 15302's definition, the conicity of the coned wheelset whose
    kinematic wavelength equals that of the given wheelset's nonlinear kinematic motion of amplitude y-hat
    (Annex B, integration of the nonlinear differential equation; `kinematic_wavelength`), lambda_eq =
    4 pi^2 e0 r0 / L^2, in which e0 r0 cancels. `method="regression"` (Annex C): half the slope of the
    least-squares line through Delta r over y0 +- y-hat, weighted by the time a sinusoidal motion of
    amplitude y-hat spends at each y, 1 / sqrt(y-hat^2 - (y - y0)^2) (`weighting="sinusoidal"`, the harmonic
    linearisation of Delta r), or unweighted (`weighting="uniform"`). Both are taken about the centred
    position y0 (the zero of Delta r nearest y = 0, where it rises; 0 for a symmetric wheelset).

    **Arguments:**

    - `delta_r`: the rolling-radius difference of the wheelset, a numpy-vectorised callable `f(y)` (m -> m)
      or a pair of sampled arrays `(y, Delta r)` in m, y strictly increasing (taken piecewise linear). The
      kinematic method needs it over the excursion y_min..y_max (2 y-hat wide), the regression over y0 +- y-hat.
    - `amplitude`: the lateral amplitude y-hat, m (a number or a 1-D array) [`EN15302_AMPLITUDE`, 3 mm].
    - `method`: `"kinematic"` or `"regression"`.
    - `weighting`: the regression's weighting, `"sinusoidal"` or `"uniform"` (unused by the kinematic method).

    **Returns:**

    The equivalent conicity lambda_eq, -, per amplitude (a float, or an array shaped as `amplitude`).
    """
    if method not in ("kinematic", "regression"):
        raise VbiInputError(f"expected 'kinematic' or 'regression', got {method!r}", source=_SOURCE, field="method")
    if weighting not in ("sinusoidal", "uniform"):
        raise VbiInputError(f"expected 'sinusoidal' or 'uniform', got {weighting!r}", source=_SOURCE, field="weighting")
    amplitudes = _amplitudes(amplitude)
    if method == "kinematic":
        wavelength = np.asarray(kinematic_wavelength(delta_r, amplitudes, 1.0, 1.0))
        return _per_amplitude(np.reshape(4.0 * np.pi**2 / wavelength**2, np.shape(amplitude)), amplitude)
    dr = _RollingRadiusDifference(delta_r)
    y0 = dr.equilibrium()
    out = []
    for a in amplitudes.ravel():
        dr.check_inside(y0 - a, y0 + a, a)
        second_moment = 0.5 * np.pi * a * a if weighting == "sinusoidal" else 2.0 * a**3 / 3.0
        out.append(0.5 * dr.first_moment(y0, a, weighting) / second_moment)
    return _per_amplitude(np.reshape(out, np.shape(amplitude)), amplitude)


@dataclass(frozen=True)
class KinematicOscillation:
    """A free wheelset's kinematic motion integrated in arc length (`kinematic_oscillation`).

    **Fields:**

    - `wavelength`: the mean distance between successive maxima of y, m.
    - `amplitude`: half the peak-to-peak excursion of y over the run, m.
    - `centre`: the centred position y0 about which it oscillates, m.
    - `x`: the arc length of the samples, m.
    - `y`: the lateral displacement at `x`, m.
    - `yaw`: the yaw angle psi = dy/dx at `x`, rad.
    """

    wavelength: float
    amplitude: float
    centre: float
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray


def kinematic_oscillation(delta_r, amplitude, r0, e0, *, wavelengths=4, rtol=1e-11):
    """Integrate a free wheelset's kinematic (Klingel) motion y' = psi, psi' = -Delta r(y) / (2 e0 r0) in arc
    length from its turning point y_max at rest in yaw, and measure its wavelength between successive maxima
    of y (an explicit Runge-Kutta integration, scipy's DOP853, independent of the quadrature of
    `kinematic_wavelength`).

    **Arguments:**

    - `delta_r`: the rolling-radius difference, a numpy-vectorised callable `f(y)` (m -> m) or a pair of
      sampled arrays `(y, Delta r)` in m.
    - `amplitude`: the lateral amplitude y-hat (half the peak-to-peak excursion), m: the motion starts at the
      turning point y_max of the motion of this amplitude about the centred position y0.
    - `r0`: the nominal rolling radius, m.
    - `e0`: half the lateral distance between the two wheels' contact points, m.
    - `wavelengths`: how many wavelengths to integrate and average over [4].
    - `rtol`: the integrator's relative tolerance [1e-11]. On a sampled Delta r the integrator steps through
      every kink of the samples; 1e-9 keeps the wavelength of S1002 on UIC60 (samples every 0.02 mm) within
      1e-7 of the quadrature's at a third of the cost.

    **Returns:**

    A `KinematicOscillation`: the measured wavelength and amplitude and the samples of the motion.
    """
    e0_r0 = check_positive(e0, "e0", source=_SOURCE) * check_positive(r0, "r0", source=_SOURCE)
    amplitudes = _amplitudes(amplitude)
    if amplitudes.size != 1:
        raise VbiInputError(f"expected one amplitude in m, got {amplitude!r}", source=_SOURCE, field="amplitude")
    a = float(amplitudes.ravel()[0])
    if int(wavelengths) != wavelengths or wavelengths < 1:
        raise VbiInputError(f"expected a positive integer, got {wavelengths!r}", source=_SOURCE, field="wavelengths")
    dr = _RollingRadiusDifference(delta_r)
    y0 = dr.equilibrium()
    y_min, y_max = _turning_points(dr, y0, a)

    def vector_field(x, state):
        return [state[1], -float(dr.value(state[0])) / (2.0 * e0_r0)]

    def maximum(x, state):  # psi falls through zero at a maximum of y
        return state[1]

    maximum.direction = -1.0
    # a bound on the run: by Sturm's comparison no wavelength exceeds that of the linear motion with the
    # smallest secant slope Delta r(y) / (y - y0) over the excursion; twice it, and one wavelength more
    grid = np.linspace(y_min, y_max, 801)
    grid = grid[np.abs(grid - y0) > 1e-3 * a]
    secant = dr.value(grid) / (grid - y0)
    slope = max(float(np.min(secant[secant > 0.0], initial=np.inf)), 1e-12)
    x_end = 2.0 * (wavelengths + 1) * 2.0 * np.pi * np.sqrt(2.0 * e0_r0 / slope)
    from scipy.integrate import solve_ivp  # here: scipy.integrate's import is the start of every campaign worker

    solution = solve_ivp(
        vector_field,
        (0.0, x_end),
        [y_max, 0.0],
        method="DOP853",
        rtol=rtol,
        atol=rtol * a * np.array([1.0, 1e-3]),
        events=maximum,
        dense_output=True,
    )
    maxima = solution.t_events[0]
    maxima = maxima[maxima > 1e-9 * x_end]
    if maxima.size < wavelengths:
        raise VbiInputError(
            f"the motion of amplitude {a * 1e3:g} mm did not complete {wavelengths} wavelengths "
            f"(integrator: {solution.message})",
            source=_SOURCE,
            field="amplitude",
        )
    x_last = float(maxima[wavelengths - 1])
    x = np.linspace(0.0, x_last, 200 * wavelengths + 1)
    y, yaw = solution.sol(x)
    return KinematicOscillation(
        wavelength=x_last / wavelengths,
        amplitude=0.5 * float(np.max(y) - np.min(y)),
        centre=y0,
        x=x,
        y=y,
        yaw=yaw,
    )
