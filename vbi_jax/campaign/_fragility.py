"""Lognormal fragility curves P(fail | IM) = Phi(ln(IM / theta) / beta) fitted by maximum likelihood to the
binary outcomes of a scenario campaign, the counts a meaningful fit needs (`FIT_MINIMUM`) and a bootstrap band
of the curve and of its median. NumPy, SciPy and pandas; nothing needs JAX."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from scipy import optimize, special, stats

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
    return _maximise_likelihood(lx, y, np.array(_start(lx, y)))


def _separated(lx: np.ndarray, y: np.ndarray) -> bool:
    """Whether the outcomes allow no maximum-likelihood fit: all equal, or every failure above every survival."""
    k = int(y.sum())
    return k == 0 or k == y.size or bool(lx[y == 1].min() > lx[y == 0].max())


def _resample_likelihood(lx: np.ndarray, y: np.ndarray, x0: np.ndarray) -> tuple[float, float] | None:
    """(theta, beta) maximising the likelihood of a bootstrap resample, by BFGS from `x0` with the analytic
    gradient and SciPy's special functions directly (the resamples' band needs no more than 1e-7 of the
    gradient); None when the maximisation does not converge to finite values."""
    s = 2.0 * y - 1.0  # +1 failed, -1 survived: P(outcome) = Phi(s z)

    def nll(params):
        beta = np.exp(params[1])
        z = (lx - params[0]) / beta
        log_p = special.log_ndtr(s * z)
        dz = s * np.exp(-0.5 * z * z - _LOG_SQRT_2PI - log_p)
        return -np.sum(log_p), np.array([np.sum(dz) / beta, np.sum(dz * z)])

    res = optimize.minimize(nll, x0, jac=True, method="BFGS", options=dict(gtol=1e-7, maxiter=200))
    if not np.all(np.isfinite(res.x)):
        return None
    return float(np.exp(res.x[0])), float(np.exp(res.x[1]))


_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)


def _maximise_likelihood(lx: np.ndarray, y: np.ndarray, x0: np.ndarray) -> Fragility:
    """The maximum-likelihood `Fragility` of outcomes `y` at log intensities `lx`, by BFGS from (ln theta,
    ln beta) = `x0`, with the analytic gradient."""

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


#: the fewest exceedances, non-exceedances and distinct intensity levels for which `fragility_fit_problem`
#: allows a fit: with fewer, the two parameters rest on a handful of outcomes and the median is an
#: extrapolation
FIT_MINIMUM = {"exceedances": 5, "non_exceedances": 5, "levels": 3}


def fragility_counts(im, failed) -> dict:
    """The counts that decide whether a fragility fit is meaningful.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes, the same length.

    **Returns:**

    A dict: `n` (outcomes), `exceedances`, `non_exceedances` and `levels` (distinct intensities).
    """
    x, y = _fragility_data(im, failed)
    k = int(y.sum())
    return {"n": int(y.size), "exceedances": k, "non_exceedances": int(y.size) - k, "levels": int(np.unique(x).size)}


def fragility_fit_problem(im, failed, minimum=None) -> str | None:
    """Why no meaningful lognormal fragility can be fitted to the outcomes, or None when one can.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes, the same length.
    - `minimum`: {`exceedances`, `non_exceedances`, `levels`: the fewest of each}; default `FIT_MINIMUM`.

    **Returns:**

    None, or the reason with the counts (e.g. "3 exceedances and 37 non-exceedances at 8 intensity levels:
    a fit needs at least 5 of each at 3 or more levels"), or the maximum-likelihood estimate's absence when
    the outcomes are perfectly separated by IM.
    """
    need = dict(FIT_MINIMUM if minimum is None else minimum)
    c = fragility_counts(im, failed)
    counts = (
        f"{c['exceedances']} exceedances and {c['non_exceedances']} non-exceedances at {c['levels']} intensity levels"
    )
    if (
        c["exceedances"] < need["exceedances"]
        or c["non_exceedances"] < need["non_exceedances"]
        or c["levels"] < need["levels"]
    ):
        return (
            f"{counts}: a fit needs at least {need['exceedances']} exceedances, {need['non_exceedances']} "
            f"non-exceedances and {need['levels']} intensity levels"
        )
    x, y = _fragility_data(im, failed)
    if _separated(np.log(x), y):
        return (
            f"{counts}, perfectly separated by IM (every failure above every non-failure): the maximum-likelihood "
            f"beta is 0; add scenarios between im={x[y == 0].max():g} and im={x[y == 1].min():g}"
        )
    return None


@dataclasses.dataclass(frozen=True)
class FragilityBand:
    """A fitted fragility with its bootstrap band: the scenarios resampled with replacement, each resample
    refitted, and the `low` and `high` quantiles (default 5 % and 95 %) of the resampled curves at each
    intensity of `im` and of the resampled medians and betas.

    `fragility` is the fit to all outcomes; `im` the intensities of the band (same unit as the IM);
    `curve_low`, `curve_high` the band of P(fail | IM) there; `theta_low`, `theta_high` the band of the
    median; `beta_low`, `beta_high` that of beta; `n_resamples` the resamples drawn and `n_fitted` those
    that could be fitted (a resample with no failure, or perfectly separated, has no estimate and is left
    out); `quantiles` the (low, high) quantiles; `seed` the resampling generator's seed.
    """

    fragility: Fragility
    im: np.ndarray
    curve_low: np.ndarray
    curve_high: np.ndarray
    theta_low: float
    theta_high: float
    beta_low: float
    beta_high: float
    n_resamples: int
    n_fitted: int
    quantiles: tuple[float, float]
    seed: int


def bootstrap_fragility(
    im, failed, *, n_resamples: int = 300, seed: int = 0, quantiles=(0.05, 0.95), im_grid=None
) -> FragilityBand:
    """Maximum-likelihood lognormal fragility (`fit_lognormal_fragility`) with a bootstrap band: the
    scenarios resampled with replacement (`numpy.random.default_rng(seed)`, deterministic for a seed), each
    resample refitted from the full fit, and the quantiles of the resampled curves and parameters.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes (1: the limit was exceeded), the same length.
    - `n_resamples`: the number of bootstrap resamples (>= 10).
    - `seed`: the seed of the resampling generator.
    - `quantiles`: the (low, high) quantiles of the band, in (0, 1).
    - `im_grid`: the intensities of the curve's band (same unit as `im`); default 200 from 0 to the larger
      of the largest `im` and theta exp(2 beta).

    **Returns:**

    The `FragilityBand`. Raises `VbiInputError` as `fit_lognormal_fragility` does, and when fewer than half
    of the resamples can be fitted (the band would describe only the resamples that happen to overlap).
    """
    fit = fit_lognormal_fragility(im, failed)
    x, y = _fragility_data(im, failed)
    if int(n_resamples) < 10:
        raise VbiInputError(f"expected at least 10 resamples, got {n_resamples!r}", field="n_resamples")
    q_low, q_high = (float(q) for q in quantiles)
    if not 0.0 < q_low < q_high < 1.0:
        raise VbiInputError(f"expected 0 < low < high < 1, got {quantiles!r}", field="quantiles")
    grid = (
        np.linspace(0.0, max(x.max(), fit.theta * np.exp(2.0 * fit.beta)), 200)
        if im_grid is None
        else np.asarray(im_grid, dtype=float).ravel()
    )
    lx = np.log(x)
    x0 = np.array([np.log(fit.theta), np.log(fit.beta)])
    rng = np.random.default_rng(seed)
    params = []
    for _ in range(int(n_resamples)):
        idx = rng.integers(0, x.size, x.size)
        if _separated(lx[idx], y[idx]):
            continue
        fitted = _resample_likelihood(lx[idx], y[idx], x0)
        if fitted is not None:
            params.append(fitted)
    if 2 * len(params) < int(n_resamples):
        raise VbiInputError(
            f"only {len(params)} of {int(n_resamples)} bootstrap resamples could be fitted (the others have no "
            "failure or are perfectly separated): too few outcomes near the transition for a band",
            field="failed",
        )
    p = np.array(params)
    curves = np.array([Fragility(theta=t, beta=b, log_likelihood=np.nan, n=x.size).probability(grid) for t, b in p])
    return FragilityBand(
        fragility=fit,
        im=grid,
        curve_low=np.quantile(curves, q_low, axis=0),
        curve_high=np.quantile(curves, q_high, axis=0),
        theta_low=float(np.quantile(p[:, 0], q_low)),
        theta_high=float(np.quantile(p[:, 0], q_high)),
        beta_low=float(np.quantile(p[:, 1], q_low)),
        beta_high=float(np.quantile(p[:, 1], q_high)),
        n_resamples=int(n_resamples),
        n_fitted=len(params),
        quantiles=(q_low, q_high),
        seed=int(seed),
    )
