"""Lognormal fragility curves P(fail | IM) = Phi(ln(IM / theta) / beta) fitted by maximum likelihood to the
binary outcomes of a scenario campaign. NumPy, SciPy and pandas; nothing needs JAX."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from scipy import optimize, stats

from .._errors import VbiInputError


@dataclasses.dataclass(frozen=True)
class Fragility:
    """A lognormal fragility curve P(fail | IM) = Phi(ln(IM / theta) / beta).

    `theta` is the median capacity (the IM at 50 % failure probability, same unit as the IM, e.g. g for PGA),
    `beta` the logarithmic standard deviation (dimensionless), `log_likelihood` the maximised Bernoulli
    log-likelihood and `n` the number of outcomes fitted.
    """

    theta: float
    beta: float
    log_likelihood: float
    n: int

    def probability(self, im):
        """Failure probability at intensity `im` (array or scalar, same unit as `theta`; 0 for im <= 0)."""
        x = np.asarray(im, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.log(np.where(x > 0, x, 1.0) / self.theta) / self.beta
        p = np.where(x > 0, stats.norm.cdf(z), 0.0)
        p = np.where(np.isnan(x), np.nan, p)
        return float(p) if p.ndim == 0 else p


def _fragility_data(im, failed) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(im, dtype=float).ravel()
    y = np.asarray(failed, dtype=float).ravel()
    if x.shape != y.shape:
        raise VbiInputError(f"im and failed differ in length ({x.size} vs {y.size})", field="failed")
    if x.size == 0:
        raise VbiInputError("expected at least one outcome", field="im")
    if np.any(~np.isfinite(x)) or np.any(x <= 0):
        bad = x[~(np.isfinite(x) & (x > 0))][0]
        raise VbiInputError(f"expected finite intensities > 0, got {bad!r}", field="im")
    if np.any((y != 0) & (y != 1)):
        bad = y[(y != 0) & (y != 1)][0]
        raise VbiInputError(f"expected 0/1 (or boolean) outcomes, got {bad!r}", field="failed")
    return x, y


def _start(lx: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Probit-style starting guess (ln theta, ln beta): least squares of Phi^-1(empirical fraction) on ln IM
    over up to 10 quantile bins of ln IM; falls back to the sample median and spread of ln IM."""
    order = np.argsort(lx)
    groups = [g for g in np.array_split(order, min(10, max(2, lx.size // 5))) if g.size]
    mx = np.array([lx[g].mean() for g in groups])
    frac = np.array([(y[g].sum() + 0.5) / (g.size + 1.0) for g in groups])
    zq = stats.norm.ppf(frac)
    spread = float(np.std(lx)) or 1.0
    if np.ptp(mx) > 0:
        slope, intercept = np.polyfit(mx, zq, 1)
        if slope > 0:
            beta = 1.0 / slope
            return float(-intercept * beta), float(np.log(min(max(beta, 1e-2 * spread), 1e2 * spread)))
    # no usable trend: centre between the two outcome groups
    theta = 0.5 * (lx[y == 1].mean() + lx[y == 0].mean())
    return float(theta), float(np.log(spread))


def fit_lognormal_fragility(im, failed) -> Fragility:
    """Maximum-likelihood lognormal fragility from binary outcomes: maximises sum_i [y_i ln Phi(z_i) + (1 -
    y_i) ln Phi(-z_i)], z_i = ln(im_i / theta) / beta, over (ln theta, ln beta) with BFGS and the analytic
    gradient, from a probit-style starting guess.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes (1: the limit was exceeded), the same length.

    **Returns:**

    The fitted `Fragility`.

    **Raises:**

    `VbiInputError` when the outcomes are all 0 or all 1, or perfectly separated by IM (every failure at a
    higher IM than every non-failure): the maximum-likelihood estimate then does not exist (beta -> 0 or
    theta unbounded).
    """
    x, y = _fragility_data(im, failed)
    k = int(y.sum())
    if k == 0 or k == y.size:
        which = "no" if k == 0 else "every"
        raise VbiInputError(
            f"{which} scenario of {y.size} failed: a fragility curve needs both outcomes "
            "(widen the intensity range or add scenarios)",
            field="failed",
        )
    lx = np.log(x)
    if lx[y == 1].min() > lx[y == 0].max():
        raise VbiInputError(
            "the outcomes are perfectly separated by IM (every failure above every "
            "non-failure): the maximum-likelihood beta is 0; add scenarios around the "
            f"transition between im={np.exp(lx[y == 0].max()):g} and "
            f"im={np.exp(lx[y == 1].min()):g}",
            field="failed",
        )

    def nll(params):
        ln_theta, ln_beta = params
        beta = np.exp(ln_beta)
        z = (lx - ln_theta) / beta
        s = 2.0 * y - 1.0  # +1 failed, -1 survived: P(outcome) = Phi(s z)
        value = -np.sum(stats.norm.logcdf(s * z))
        # d/dz ln Phi(s z) = s phi(z) / Phi(s z)
        dz = s * np.exp(stats.norm.logpdf(z) - stats.norm.logcdf(s * z))
        grad = np.array([np.sum(dz) / beta, np.sum(dz * z)])
        return value, grad

    x0 = np.array(_start(lx, y))
    res = optimize.minimize(nll, x0, jac=True, method="BFGS", options=dict(gtol=1e-10, maxiter=500))
    ln_theta, ln_beta = res.x
    if not np.all(np.isfinite(res.x)):
        raise VbiInputError("the likelihood maximisation did not converge", field="failed")
    return Fragility(
        theta=float(np.exp(ln_theta)), beta=float(np.exp(ln_beta)), log_likelihood=float(-res.fun), n=int(y.size)
    )


def fragility_curve(fragility: Fragility, im=None, *, n_points: int = 200) -> pd.DataFrame:
    """The curve of a fragility, for plotting.

    **Arguments:**

    - `fragility`: the `Fragility`.
    - `im`: the intensities to evaluate (same unit as `theta`); default `n_points` from 0 to theta exp(3
      beta), where the probability is 99.87 %.
    - `n_points`: the number of intensities when `im` is not given.

    **Returns:**

    A DataFrame with columns `im, probability`.
    """
    if im is None:
        im = np.linspace(0.0, fragility.theta * np.exp(3.0 * fragility.beta), int(n_points))
    im = np.asarray(im, dtype=float).ravel()
    return pd.DataFrame(dict(im=im, probability=np.atleast_1d(fragility.probability(im))))
