"""Campaign statistics: Wilson intervals (SciPy) against the closed form on a grid and published values, coverage,
bootstrap (SciPy) against a NumPy one and on degenerate samples, lognormal
fragility maximum likelihood, exceedance tables and bins on hand-counted tables, plots."""

from __future__ import annotations

import math
import statistics
import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from vbi_jax._errors import VbiInputError
from vbi_jax.campaign import (
    DEFAULT_LIMITS,
    Fragility,
    bootstrap_interval,
    contact_loss_by_vehicle,
    counted_results,
    convergence_curve,
    exceedance_by_bin,
    exceedance_probability,
    exceedance_table,
    fit_lognormal_fragility,
    fragility_curve,
    plot_by_bin,
    plot_convergence,
    plot_exceedance,
    plot_fragility,
    wilson_interval,
)

Z95 = 1.959963984540054


def _wilson_by_hand(k, n, z=Z95):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


# ------------------------------------------------------------------------------------------------ Wilson


def test_wilson_closed_form():
    low, high = wilson_interval(5, 20)
    lo_ref, hi_ref = _wilson_by_hand(5, 20)
    assert low == pytest.approx(lo_ref, rel=1e-12)
    assert high == pytest.approx(hi_ref, rel=1e-12)
    # published values for 5/20 at 95 %: 0.1119, 0.4687
    assert low == pytest.approx(0.1119, abs=1e-4)
    assert high == pytest.approx(0.4687, abs=1e-4)


def test_wilson_published_extremes():
    # 0/10 and 10/10: the upper (lower) bound is z^2 / (n + z^2) = 0.2775 (1 - 0.2775)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 10)[1] == pytest.approx(Z95**2 / (10 + Z95**2), rel=1e-12)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def test_wilson_vectorised_and_empty():
    k = np.array([0, 3, 7, 0])
    n = np.array([10, 10, 50, 0])
    low, high = wilson_interval(k, n)
    assert low.shape == high.shape == (4,)
    for i in range(3):
        if k[i] > 0:
            assert (low[i], high[i]) == pytest.approx(_wilson_by_hand(k[i], n[i]), rel=1e-12)
    assert (low[3], high[3]) == (0.0, 1.0)
    # a higher confidence widens the interval
    lo99, hi99 = wilson_interval(3, 10, confidence=0.99)
    assert lo99 < low[1] and hi99 > high[1]
    with pytest.raises(VbiInputError, match="k, n"):
        wilson_interval(11, 10)
    with pytest.raises(VbiInputError, match="confidence"):
        wilson_interval(1, 10, confidence=95)


def _wilson_closed_form(k, n, confidence):
    """The Wilson interval from its closed form, vectorised, with z from the standard library (independent of
    the SciPy code under test); k = 0 and k = n at their exact end points."""
    z = statistics.NormalDist().inv_cdf(0.5 + 0.5 * confidence)
    k, n = np.asarray(k, float), np.asarray(n, float)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z * np.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    return np.where(k == 0, 0.0, centre - half), np.where(k == n, 1.0, centre + half)


def test_wilson_matches_closed_form_on_a_grid():
    # every k of n = 1..30, and 0, 1, 2, n - 2, n - 1, n and ten between for some n up to 400, at four
    # confidences: the SciPy-based interval equals the closed form to 1e-12 (the values are in [0, 1], so
    # absolute); n = 0 is the uninformative (0, 1). (About 1 ms per (k, n) pair: binomtest also computes a
    # p-value, hence not every k of every n.)
    k_of = {m: np.arange(m + 1) for m in range(1, 31)}
    for m in (57, 100, 137, 250, 399, 400):
        k_of[m] = np.unique(np.concatenate([[0, 1, 2, m - 2, m - 1, m], np.linspace(3, m - 3, 10).round()]))
    k = np.concatenate(list(k_of.values()))
    n = np.concatenate([np.full(v.size, m) for m, v in k_of.items()])
    worst = 0.0
    for confidence in (0.5, 0.9, 0.95, 0.999):
        low, high = wilson_interval(k, n, confidence)
        lo_ref, hi_ref = _wilson_closed_form(k, n, confidence)
        worst = max(worst, np.abs(low - lo_ref).max(), np.abs(high - hi_ref).max())
        assert np.all(low[k == 0] == 0.0) and np.all(high[k == n] == 1.0)
        assert np.all((0.0 < low[k > 0]) & (high[k < n] < 1.0)) and np.all(low < high)
        empty_low, empty_high = wilson_interval(np.zeros(3, int), np.zeros(3, int), confidence)
        assert np.all(empty_low == 0.0) and np.all(empty_high == 1.0)
    assert worst < 1e-12
    assert k.size > 550


def test_wilson_published_newcombe():
    # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (score interval without continuity
    # correction), 95 %
    for (k, n), ref in {
        (81, 263): (0.2553, 0.3662),
        (15, 148): (0.0624, 0.1605),
        (0, 20): (0.0, 0.1611),
        (1, 29): (0.0061, 0.1718),
    }.items():
        assert wilson_interval(k, n) == pytest.approx(ref, abs=6e-5)


def test_wilson_shapes_and_integer_counts():
    # broadcasting (2, 1) against (3,), repeated pairs, and an empty array keep their shapes
    low, high = wilson_interval(np.array([[0], [2]]), np.array([2, 3, 3]))
    assert low.shape == high.shape == (2, 3)
    assert (low[1, 1], high[1, 1]) == pytest.approx(_wilson_by_hand(2, 3), abs=1e-12)
    assert low[1, 1] == low[1, 2] and high[0, 0] == pytest.approx(Z95**2 / (2 + Z95**2), abs=1e-12)
    e_low, e_high = wilson_interval(np.array([], int), np.array([], int))
    assert e_low.shape == e_high.shape == (0,)
    assert wilson_interval(0, 0) == (0.0, 1.0) and isinstance(wilson_interval(3, 7)[0], float)
    assert wilson_interval(3.0, 7.0) == pytest.approx(_wilson_by_hand(3, 7), abs=1e-12)
    with pytest.raises(VbiInputError, match="integer counts"):
        wilson_interval(2.5, 10)


def test_wilson_coverage():
    # 4000 binomial(200, 0.1) experiments: the nominal 95 % interval covers p about 95 % of the time
    rng = np.random.default_rng(12345)
    k = rng.binomial(200, 0.1, size=4000)
    low, high = wilson_interval(k, np.full_like(k, 200))
    coverage = np.mean((low <= 0.1) & (0.1 <= high))
    assert 0.93 <= coverage <= 0.97


def test_bootstrap_close_to_wilson_at_large_n():
    rng = np.random.default_rng(7)
    x = (rng.random(3000) < 0.2).astype(float)
    wl, wh = wilson_interval(int(x.sum()), x.size)
    bl, bh = bootstrap_interval(x, n_boot=2000, seed=1)
    # the bootstrap percentile interval of a mean tends to the normal one; both are about +-0.0143 wide here
    assert bl == pytest.approx(wl, abs=0.003)
    assert bh == pytest.approx(wh, abs=0.003)
    assert bootstrap_interval(x, seed=1) == bootstrap_interval(x, seed=1)


def _percentile_bootstrap_numpy(x, confidence, n_boot, seed):
    """The percentile bootstrap of the mean written out with NumPy (the implementation before SciPy's)."""
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    alpha = 1.0 - confidence
    return np.quantile(means, [alpha / 2.0, 1.0 - alpha / 2.0])


@pytest.mark.parametrize("kind", ["bernoulli", "lognormal"])
def test_bootstrap_matches_numpy_percentile_bootstrap(kind):
    # SciPy's percentile bootstrap and a NumPy one, with different seeds, agree within resampling error.
    # The q-quantile of B resampled means has a standard error sqrt(q (1 - q) / B) / f(x_q), with f the
    # (about normal, sd s / sqrt(n)) density of the mean; the difference of two independent estimates has
    # sqrt(2) times that. We allow 5 of these, plus one grid step 1/n for 0/1 data (its resampled means lie
    # on k / n, so the two percentiles can land on neighbouring grid points).
    rng = np.random.default_rng(11)
    n, n_boot, confidence = (1000, 20000, 0.95) if kind == "bernoulli" else (400, 20000, 0.95)
    x = (rng.random(n) < 0.2).astype(float) if kind == "bernoulli" else rng.lognormal(0.0, 0.5, n)
    new = np.array(bootstrap_interval(x, confidence, n_boot=n_boot, seed=3))
    ref = _percentile_bootstrap_numpy(x, confidence, n_boot, seed=4)
    q = 0.5 * (1.0 - confidence)
    sd_mean = x.std() / math.sqrt(n)
    se_quantile = math.sqrt(q * (1 - q) / n_boot) * sd_mean / stats.norm.pdf(stats.norm.ppf(q))
    tol = 5.0 * math.sqrt(2.0) * se_quantile + (1.0 / n if kind == "bernoulli" else 0.0)
    assert np.abs(new - ref).max() < tol
    # the tolerance is small against the interval (a 90 % interval instead would fail)
    width = ref[1] - ref[0]
    assert tol < 0.2 * width
    assert np.abs(np.array(bootstrap_interval(x, 0.9, n_boot=n_boot, seed=3)) - ref).max() > tol
    # and the interval is about the normal one, mean +- 1.96 s / sqrt(n)
    assert new == pytest.approx(x.mean() + np.array([-1, 1]) * Z95 * sd_mean, abs=0.1 * width)


def test_bootstrap_degenerate_samples():
    # 0/1 data with no exceedance (or only exceedances) give the collapsed (0, 0) ((1, 1)), without a SciPy
    # warning or NaN; a constant sample and a single value give (value, value)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert bootstrap_interval(np.zeros(50)) == (0.0, 0.0)
        assert bootstrap_interval(np.ones(50)) == (1.0, 1.0)
        assert bootstrap_interval(np.full(7, 0.3)) == (0.3, 0.3)
        assert bootstrap_interval([2.5]) == (2.5, 2.5)
        assert bootstrap_interval([np.nan, 1.0, np.nan]) == (1.0, 1.0)
        # one exceedance in 50: a proper interval, low at 0 and high near 3/50 (the 97.5 % point of
        # binomial(50, 1/50) / 50)
        one = np.zeros(50)
        one[0] = 1.0
        low, high = bootstrap_interval(one, n_boot=4000, seed=0)
        assert low == 0.0 and high == pytest.approx(stats.binom.ppf(0.975, 50, 0.02) / 50, abs=0.021)
        r = exceedance_probability(np.zeros(20), 0.5, method="bootstrap")
        assert (r["k"], r["ci_low"], r["ci_high"]) == (0, 0.0, 0.0)
    with pytest.raises(VbiInputError, match="indicator"):
        bootstrap_interval([np.nan])
    with pytest.raises(VbiInputError, match="n_boot"):
        bootstrap_interval([0.0, 1.0], n_boot=0)
    with pytest.raises(VbiInputError, match="confidence"):
        bootstrap_interval([0.0, 1.0], confidence=1.5)


def test_exceedance_probability_nan_and_strict():
    values = np.array([0.5, 0.8, 0.81, np.nan, 1.2, np.nan, 0.1])
    r = exceedance_probability(values, 0.8)
    assert (r["n"], r["k"], r["n_invalid"]) == (5, 2, 2)  # 0.8 itself does not exceed
    assert r["probability"] == pytest.approx(0.4, rel=1e-15)
    assert (r["ci_low"], r["ci_high"]) == pytest.approx(_wilson_by_hand(2, 5), rel=1e-12)
    rb = exceedance_probability(values, 0.8, method="bootstrap")
    assert 0.0 <= rb["ci_low"] <= 0.4 <= rb["ci_high"] <= 1.0
    with pytest.raises(VbiInputError, match="method"):
        exceedance_probability(values, 0.8, method="exact")


# ------------------------------------------------------------------------------------------------ fragility


def test_fragility_recovers_theta_beta():
    rng = np.random.default_rng(0)
    n, theta, beta = 4000, 0.2, 0.4
    im = theta * np.exp(rng.normal(0.0, 0.6, n))
    failed = rng.random(n) < stats.norm.cdf(np.log(im / theta) / beta)
    f = fit_lognormal_fragility(im, failed)
    assert f.theta == pytest.approx(theta, rel=0.05)
    assert f.beta == pytest.approx(beta, rel=0.05)
    assert f.n == n
    # and within 3 standard errors from the Fisher information of the probit model in (ln theta, ln beta)
    # (about 1 % for theta and 3 % for beta here, so the 5 % check above is about 1.7 standard errors on beta)
    z = np.log(im / f.theta) / f.beta
    w = stats.norm.pdf(z) ** 2 / (stats.norm.cdf(z) * stats.norm.sf(z))
    g = np.stack([-np.ones(n) / f.beta, -z])
    cov = np.linalg.inv((g * w) @ g.T)
    se_ln_theta, se_ln_beta = np.sqrt(np.diag(cov))
    assert 0.005 < se_ln_theta < 0.02 and 0.02 < se_ln_beta < 0.04
    assert abs(math.log(f.theta / theta)) < 3 * se_ln_theta
    assert abs(math.log(f.beta / beta)) < 3 * se_ln_beta
    # the log-likelihood reported is the one at the optimum, and it beats the truth
    ll = np.sum(np.where(failed, stats.norm.logcdf(z), stats.norm.logsf(z)))
    assert f.log_likelihood == pytest.approx(ll, rel=1e-10)
    z0 = np.log(im / theta) / beta
    assert f.log_likelihood >= np.sum(np.where(failed, stats.norm.logcdf(z0), stats.norm.logsf(z0)))


def test_fragility_exact_probit():
    # two intensity levels: the two-parameter model is saturated, the MLE reproduces both fractions exactly,
    # Phi((ln im_j - ln theta) / beta) = p_j, solved in closed form
    im = np.repeat([0.1, 0.3], 100)
    failed = np.concatenate([np.arange(100) < 20, np.arange(100) < 70])
    z1, z2 = stats.norm.ppf(0.2), stats.norm.ppf(0.7)
    beta = (np.log(0.3) - np.log(0.1)) / (z2 - z1)
    theta = np.exp(np.log(0.1) - beta * z1)
    f = fit_lognormal_fragility(im, failed)
    assert f.beta == pytest.approx(beta, rel=1e-6)
    assert f.theta == pytest.approx(theta, rel=1e-6)
    assert f.probability(np.array([0.1, 0.3])) == pytest.approx([0.2, 0.7], abs=1e-7)
    assert f.probability(f.theta) == pytest.approx(0.5, abs=1e-12)
    assert f.probability(0.0) == 0.0


def test_fragility_degenerate_outcomes():
    im = np.linspace(0.05, 0.5, 20)
    with pytest.raises(VbiInputError, match="no scenario of 20 failed"):
        fit_lognormal_fragility(im, np.zeros(20))
    with pytest.raises(VbiInputError, match="every scenario of 20 failed"):
        fit_lognormal_fragility(im, np.ones(20))
    with pytest.raises(VbiInputError, match="perfectly separated"):
        fit_lognormal_fragility(im, im > 0.3)
    with pytest.raises(VbiInputError, match="im"):
        fit_lognormal_fragility(np.array([0.1, -0.2]), np.array([0, 1]))


def test_fragility_curve_frame():
    f = Fragility(theta=0.2, beta=0.4, log_likelihood=0.0, n=10)
    curve = fragility_curve(f, n_points=50)
    assert list(curve.columns) == ["im", "probability"] and len(curve) == 50
    assert curve["im"].iloc[-1] == pytest.approx(0.2 * math.exp(1.2))
    assert curve["probability"].iloc[-1] == pytest.approx(stats.norm.cdf(3.0))
    assert np.all(np.diff(curve["probability"]) >= 0)


# ------------------------------------------------------------------------------------------------ tables


def _campaign_frame():
    # 6 scenarios, 3 vehicles; the last scenario failed (status 1, non-finite, no contact loss): not counted
    return pd.DataFrame(
        {
            "scenario_id": [0, 1, 2, 3, 4, 5],
            "status": [0, 0, 0, 0, 0, 1],
            "derailment_v1": [0.1, 0.9, 0.2, 0.3, 0.85, 5.0],
            "derailment_v2": [0.1, 0.2, 0.95, 0.3, 0.1, 5.0],
            "derailment_v3": [0.1, 0.2, 0.3, 0.3, np.nan, 5.0],
            "offload_v1": [0.0, 0.1, 0.7, 0.0, 0.0, 1.0],
            "offload_v2": [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            "offload_v3": [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            "arrival_time_s": [-4.0, -1.0, 0.0, 2.5, 5.0, 0.0],
        }
    )


def test_exceedance_table_counts():
    df = _campaign_frame()
    table = exceedance_table(df)
    assert list(table.columns) == ["metric", "limit", "vehicle", "probability", "ci_low", "ci_high", "n", "k"]
    assert table.attrs["n_excluded"] == 1
    assert set(table["metric"]) == {"derailment", "offload"}  # no acceleration columns: skipped
    d = table[table["metric"] == "derailment"].set_index("vehicle")
    assert list(d.index) == [1, 2, 3, "train"]
    assert d.loc[1, ["n", "k"]].tolist() == [5, 2]
    assert d.loc[2, ["n", "k"]].tolist() == [5, 1]
    assert d.loc[3, ["n", "k"]].tolist() == [4, 0]  # one NaN
    # train: scenarios 1, 2 and 4 exceed (4 through vehicle 1, despite the NaN of vehicle 3)
    assert d.loc["train", ["n", "k"]].tolist() == [5, 3]
    assert d.loc["train", "probability"] == pytest.approx(0.6, rel=1e-15)
    assert (d.loc["train", "ci_low"], d.loc["train", "ci_high"]) == pytest.approx(_wilson_by_hand(3, 5), rel=1e-12)
    assert d["limit"].unique().tolist() == [DEFAULT_LIMITS["derailment"]]
    o = table[table["metric"] == "offload"].set_index("vehicle")
    assert o.loc[1, "probability"] == pytest.approx(0.2) and o.loc["train", "k"] == 1


def test_exceedance_table_options():
    df = _campaign_frame()
    t = exceedance_table(df, {"derailment": 0.25}, vehicles=[1, 3])
    d = t.set_index("vehicle")
    assert d.loc[1, "k"] == 3 and d.loc[3, "k"] == 2
    # train from vehicles 1 and 3 only: scenarios 1, 3, 4 (4 through vehicle 1), 2 (vehicle 3's 0.3)
    assert d.loc["train", ["n", "k"]].tolist() == [5, 4]
    # vehicle numbers sort numerically
    wide = pd.DataFrame({f"offload_v{i}": [0.7] for i in (10, 2, 1)})
    assert exceedance_table(wide)["vehicle"].tolist() == [1, 2, 10, "train"]
    with pytest.raises(VbiInputError, match="car_acc_vertical_v1"):
        exceedance_table(df, {"car_acc_vertical": 1.3})
    with pytest.raises(VbiInputError, match="vehicle 7"):
        exceedance_table(df, vehicles=[7])


def test_exceedance_by_bin_counts():
    df = _campaign_frame()
    b = exceedance_by_bin(df, "derailment_v1", 0.8, by="arrival_time_s", bins=[-5.0, 0.0, 5.0])
    assert list(b.columns) == ["bin_low", "bin_high", "bin_mid", "probability", "ci_low", "ci_high", "n", "k"]
    # [-5, 0): scenarios 0, 1 -> 1 exceedance; [0, 5]: scenarios 2, 3, 4 (5.0 on the closing edge) -> 1
    assert b["n"].tolist() == [2, 3] and b["k"].tolist() == [1, 1]
    assert b["bin_mid"].tolist() == [-2.5, 2.5]
    assert b["probability"].tolist() == pytest.approx([0.5, 1 / 3])
    # the train metric by name, 2 equal bins over [-4, 5]
    t = exceedance_by_bin(df, "derailment", 0.8, by="arrival_time_s", bins=2)
    assert t["bin_low"].tolist() == pytest.approx([-4.0, 0.5]) and t["bin_high"].iloc[-1] == 5.0
    assert t["n"].tolist() == [3, 2] and t["k"].tolist() == [2, 1]


def test_convergence_curve():
    x = np.array([0, 1, 0, 0, 1, 0, 0, 0, 0, 1] * 10)
    curve = convergence_curve(x, n_points=8)
    assert list(curve.columns) == ["n", "probability", "ci_low", "ci_high"]
    assert curve["n"].iloc[0] == 1 and curve["n"].iloc[-1] == 100
    assert np.all(np.diff(curve["n"]) > 0)
    row = curve[curve["n"] == 100].iloc[0]
    assert row["probability"] == pytest.approx(0.3)
    assert (row["ci_low"], row["ci_high"]) == pytest.approx(_wilson_by_hand(30, 100), rel=1e-12)
    for _, r in curve.iterrows():
        assert r["probability"] == pytest.approx(x[: int(r["n"])].mean())


def test_plots_return_figures(tmp_path):
    df = _campaign_frame()
    fig = plot_exceedance(exceedance_table(df), path=tmp_path / "exceedance.png")
    assert fig.axes and (tmp_path / "exceedance.png").stat().st_size > 0
    plot_convergence(convergence_curve(np.arange(50) % 3 == 0), path=tmp_path / "convergence.png")
    plot_by_bin(
        exceedance_by_bin(df, "derailment", 0.8, "arrival_time_s", 3), "arrival time (s)", path=tmp_path / "bins.png"
    )
    im = np.linspace(0.05, 0.5, 40)
    failed = (np.arange(40) % 3 == 0) | (im > 0.35)
    fig = plot_fragility(im, failed, fit_lognormal_fragility(im, failed), path=tmp_path / "fragility.png")
    assert len(fig.axes) == 1
    assert all((tmp_path / n).is_file() for n in ("convergence.png", "bins.png", "fragility.png"))


# ------------------------------------------------------------------------------ statuses: contact loss


def _loss_frame():
    """A reported case: 8 scenarios at 0.8 g, 2 vehicles; 4 lost contact (vehicle 2 in rows 0-2, both
    vehicles in row 3, which then went non-finite), 3 of the other 4 exceed offload 0.6."""
    nan = np.nan
    return pd.DataFrame(
        {
            "scenario_id": np.arange(8),
            "status": [8, 8, 8, 9, 0, 0, 0, 0],
            "status_text": ["loss of wheel-rail contact"] * 3 + ["non-finite state; loss"] + ["ok"] * 4,
            "pga_g": [0.8] * 8,
            "arrival_time_s": [0.0, 1.0, 2.0, 3.0, 0.5, 1.5, 2.5, 3.5],
            "offload_v1": [0.3, 0.2, 0.4, nan, 0.7, 0.9, 0.65, 0.1],
            "offload_v2": [1.0, 1.0, 1.0, nan, 0.1, 0.1, 0.1, 0.1],
            "derailment_v1": [0.1, 0.1, 0.1, nan, 0.1, 0.1, 0.1, 0.1],
            "derailment_v2": [0.5, 0.5, 0.5, nan, 0.1, 0.1, 0.1, 0.1],
            "car_acc_vertical_v1": [0.5, 0.5, 0.5, nan, 0.5, 0.5, 0.5, 0.5],
            "car_acc_vertical_v2": [2.5, 0.5, 0.5, nan, 0.5, 0.5, 0.5, 0.5],
            "contact_loss_time_s": [1.0, 2.0, 3.0, 4.0] + [nan] * 4,
            "contact_loss_vehicle": [2, 2, 2, 1] + [nan] * 4,
            "contact_loss_time_s_v1": [nan, nan, nan, 4.0] + [nan] * 4,
            "contact_loss_time_s_v2": [1.0, 2.0, 3.0, 4.1] + [nan] * 4,
        }
    )


def test_contact_loss_counts_as_exceeding_every_wheel_load_limit():
    table = exceedance_table(_loss_frame()).set_index(["metric", "vehicle"])
    # the train: 7 of 8 exceed offload 0.6 (before: 0.75 from the 4 without a loss)
    assert table.loc[("offload", "train"), ["n", "k"]].tolist() == [8, 7]
    assert table.loc[("offload", "train"), "probability"] == pytest.approx(7 / 8, rel=1e-15)
    # per vehicle: vehicle 2 lost contact in rows 0-3, vehicle 1 only in row 3
    assert table.loc[("offload", 2), ["n", "k"]].tolist() == [8, 4]
    assert table.loc[("offload", 1), ["n", "k"]].tolist() == [8, 3 + 1]  # rows 4, 5, 6 and the loss of row 3
    assert table.loc[("derailment", 2), ["n", "k"]].tolist() == [8, 4]  # Q/P 0.5 < 0.8, but contact was lost
    assert table.loc[("derailment", "train"), ["n", "k"]].tolist() == [8, 4]
    # the car-body accelerations are not wheel-load limits: their values as computed, NaN left out
    assert table.loc[("car_acc_vertical", 2), ["n", "k"]].tolist() == [7, 1]
    st = exceedance_table(_loss_frame()).attrs["status"]
    assert (st["n_failed"], st["n_counted"], st["n_contact_loss"]) == (0, 8, 4)


def test_only_numerical_failures_before_a_loss_leave_the_denominator():
    df = _loss_frame()
    df.loc[7, ["status", "status_text"]] = [1, "non-finite state"]  # non-finite, no loss: left out
    df.loc[6, ["status", "status_text"]] = [2, "constraint drift above tolerance"]  # drift: kept
    df.loc[5, ["status", "status_text"]] = [16, "input: unknown record 'x'"]  # not run: left out
    out, info = counted_results(df)
    assert list(out["scenario_id"]) == [0, 1, 2, 3, 4, 6]
    assert (info["n_failed"], info["n_counted"], info["n_drift"], info["n_contact_loss"]) == (2, 6, 1, 4)
    assert info["failure_reasons"] == {"non-finite state": 1, "input: unknown record 'x'": 1}
    table = exceedance_table(df).set_index(["metric", "vehicle"])
    assert table.loc[("offload", "train"), ["n", "k"]].tolist() == [6, 6]
    assert table.attrs["n_excluded"] == 2


def test_contact_loss_in_the_bins_and_without_per_vehicle_columns():
    df = _loss_frame()
    b = exceedance_by_bin(df, "offload", 0.6, "arrival_time_s", [0.0, 2.0, 4.0])
    assert b[["n", "k"]].to_numpy().tolist() == [[4, 4], [4, 3]]
    # an older table: only the first vehicle that lost contact and the status bit
    old = df.drop(columns=["contact_loss_time_s_v1", "contact_loss_time_s_v2"])
    lost = contact_loss_by_vehicle(old)
    assert lost.tolist()[:4] == [[False, True], [False, True], [False, True], [True, False]]
    t = exceedance_table(old).set_index(["metric", "vehicle"])
    assert t.loc[("offload", "train"), ["n", "k"]].tolist() == [8, 7]


def test_status_bits_are_the_solvers():
    # the statistics read each status bit of the solver and of the campaign as it is meant
    from vbi_jax import Status

    S = Status
    status = [0, S.NONFINITE, S.SOLVER, S.INPUT, S.DRIFT, S.GRADIENT, S.CONTACT_LOSS, S.CONTACT_LOSS | S.NONFINITE]
    df = pd.DataFrame({"status": [int(s) for s in status], "offload_v1": 0.1})
    ok, info = counted_results(df)
    assert info["failure_reasons"] == {"non-finite state": 1, "solver failure": 1, "input": 1}
    assert (info["n_counted"], info["n_drift"], info["n_contact_loss"]) == (5, 1, 2)
    assert ok["offload_v1"].tolist() == [0.1, 0.1, 0.1, math.inf, math.inf]


def _synthetic_store(tmp_path, n=40, separated=True):
    """A finished campaign folder without compute: PGA and speed swept, the outcome set by PGA."""
    from vbi_jax.campaign import CampaignStore

    rng = np.random.default_rng(4)
    pga = np.linspace(0.05, 0.5, n)
    speed = np.tile([100.0, 160.0], n // 2)
    qp = np.where(pga > 0.3, 0.9, 0.3) if separated else rng.uniform(0.2, 1.2, n) * pga / pga.mean()
    scen = pd.DataFrame(
        {
            "scenario_id": np.arange(n),
            "record": "synthetic",
            "pga_g": pga,
            "speed_kmh": speed,
            "arrival_time_s": rng.uniform(-2, 2, n),
        }
    )
    res = scen.assign(
        derailment_v1=qp,
        offload_v1=0.1,
        car_acc_vertical_v1=0.1,
        car_acc_lateral_v1=0.1,
        contact_loss_time_s=np.nan,
        contact_loss_time_s_v1=np.nan,
        contact_loss_vehicle=np.nan,
        status=0,
        status_text="ok",
    )
    store = CampaignStore(tmp_path / "c")
    store.initialise({"campaign": {"name": "synthetic"}}, scen, n)
    store.write_chunk(0, res)
    return tmp_path / "c", res


def test_report_says_why_no_fragility_and_plots_each_swept_parameter(tmp_path):
    from vbi_jax.campaign import campaign_report

    d, res = _synthetic_store(tmp_path)
    rep = campaign_report(d)
    # every Q/P exceedance above 0.3 g, none below: perfect separation, no maximum-likelihood fit
    assert "perfectly separated" in rep["fragility"]["note"] and rep["fragility"]["note"].startswith("not fitted")
    assert (d / "report" / "fragility_pga.png").is_file()  # the outcomes, with the reason on the plot
    assert rep["train_event"] == "any vehicle: derailment > 0.8 or offload > 0.6"
    # speed is swept: exceedance against speed, with its counts (20 scenarios at each speed)
    by_speed = pd.DataFrame(rep["exceedance_by_speed_kmh"])
    assert by_speed["n"].sum() == 40 and (d / "report" / "exceedance_by_speed_kmh.png").is_file()
    exact = (res["derailment_v1"] > 0.8).groupby(res["speed_kmh"]).mean().to_numpy()
    np.testing.assert_allclose(by_speed.loc[by_speed["n"] > 0, "probability"].to_numpy(), exact, rtol=1e-12)
    assert "exceedance_by_incidence_deg" not in rep  # not varied: no plot


def test_report_fits_fragility_when_outcomes_overlap(tmp_path):
    from vbi_jax.campaign import campaign_report

    d, res = _synthetic_store(tmp_path, separated=False)
    rep = campaign_report(d, plots=False)
    assert rep["fragility"]["n"] == 40 and 0.05 < rep["fragility"]["theta_g"] < 1.0


def test_plot_titles_name_event_limit_and_interval(tmp_path):
    df = pd.DataFrame({"derailment_v1": [0.1, 0.9, 0.5], "offload_v1": [0.1, 0.2, 0.7]})
    table = exceedance_table(df, {"derailment": 0.8, "offload": 0.6})
    fig = plot_exceedance(table, title="P(peak > limit); 95% Wilson intervals")
    assert fig._suptitle.get_text() == "P(peak > limit); 95% Wilson intervals"
    assert [a.get_title() for a in fig.axes] == ["derailment > 0.8", "offload > 0.6"]
    im, failed = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0, 0, 1, 1])
    fig = plot_fragility(im, failed, None, why_not="perfectly separated", title="fragility", xlabel="PGA (g)")
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any("perfectly separated" in t for t in texts) and fig.axes[0].get_xlabel() == "PGA (g)"
