"""Plots of a campaign's statistics: exceedance tables, convergence, exceedance per bin and per group (a
record, a speed), fragility curves with their bootstrap band, the wall time per chunk; as matplotlib `Figure`
objects without pyplot state (safe under any backend, Agg included). Titles are wrapped to their figure's
width and the layout is constrained, so that no text extends past the figure."""

from __future__ import annotations

import textwrap

import numpy as np
import pandas as pd

from ._exceedance import TRAIN
from ._fragility import Fragility, FragilityBand, _fragility_data, fragility_curve

#: the y-axis label of the probability plots
PROBABILITY_LABEL = "P(exceedance)"


def _figure(figsize):
    # matplotlib loads here: the campaign's worker processes import this package and never plot
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _wrap(text: str, width_in: float, fontsize: float) -> str:
    """`text` wrapped to lines that fit `width_in` inches at `fontsize` points (an average character of the
    default sans-serif font is under 0.6 em wide); existing line breaks are kept."""
    chars = max(16, int(width_in * 72.0 / (0.6 * fontsize)))
    return "\n".join(line for part in str(text).split("\n") for line in (textwrap.wrap(part, chars) or [""]))


def _title(fig, text: str | None, ax=None, fontsize: float = 9.0):
    """The figure's title (`ax` None) or the axes' title, wrapped to the figure's width."""
    if not text:
        return
    if ax is None:
        fig.suptitle(_wrap(text, 0.95 * fig.get_figwidth(), fontsize), fontsize=fontsize)
    else:
        ax.set_title(_wrap(text, 0.8 * fig.get_figwidth(), fontsize), fontsize=fontsize)


def _finish(fig, path):
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def _yerr(frame: pd.DataFrame) -> np.ndarray:
    p = frame["probability"].to_numpy(dtype=float)
    return np.vstack(
        [
            np.clip(p - frame["ci_low"].to_numpy(dtype=float), 0, None),
            np.clip(frame["ci_high"].to_numpy(dtype=float) - p, 0, None),
        ]
    )


def plot_exceedance(table: pd.DataFrame, path=None, title: str | None = None):
    """Bar chart of an `exceedance_table`: one panel per metric (titled with its event, e.g.
    "derailment > 0.8"), one bar per vehicle and one for the train, with Wilson error bars.

    **Arguments:**

    - `table`: an `exceedance_table`.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.

    **Returns:**

    The matplotlib `Figure`.
    """
    metrics = list(dict.fromkeys(table["metric"]))
    fig = _figure((max(4.0, 0.5 * table["vehicle"].nunique() + 2.0), 2.2 * max(1, len(metrics)) + 0.5))
    axes = fig.subplots(max(1, len(metrics)), 1, squeeze=False)[:, 0]
    for ax, metric in zip(axes, metrics):
        sub = table[table["metric"] == metric]
        labels = [str(v) for v in sub["vehicle"]]
        colors = ["tab:red" if v == TRAIN else "tab:blue" for v in sub["vehicle"]]
        ax.bar(range(len(sub)), sub["probability"].fillna(0.0), yerr=_yerr(sub.fillna(0.0)), color=colors, capsize=3)
        ax.set_xticks(range(len(sub)), labels)
        ax.set_ylim(0, 1)
        ax.set_ylabel(PROBABILITY_LABEL)
        _title(fig, f"{metric} > {sub['limit'].iloc[0]:g}", ax=ax, fontsize=9.0)
    axes[-1].set_xlabel("vehicle")
    _title(fig, title, fontsize=10.0)
    return _finish(fig, path)


def plot_convergence(curve: pd.DataFrame, path=None, title: str | None = None, band_label: str = "confidence interval"):
    """Running exceedance estimate of `convergence_curve` with its confidence band, against the number of
    scenarios (log axis).

    **Arguments:**

    - `curve`: a `convergence_curve`.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot (the event and the interval); None: none.
    - `band_label`: the legend's name of the band (e.g. "95 % Wilson interval").

    **Returns:**

    The matplotlib `Figure`.
    """
    fig = _figure((5.0, 3.4))
    ax = fig.subplots()
    ax.fill_between(curve["n"], curve["ci_low"], curve["ci_high"], alpha=0.3, label=band_label)
    ax.plot(curve["n"], curve["probability"], "o-", ms=3, label="estimate k / n")
    ax.set_xscale("log")
    ax.set_xlabel("number of scenarios")
    ax.set_ylabel(PROBABILITY_LABEL)
    ax.set_ylim(0, 1)
    ax.legend(fontsize="small")
    _title(fig, title, fontsize=9.0)
    return _finish(fig, path)


def plot_by_bin(
    binned: pd.DataFrame, xlabel: str, path=None, title: str | None = None, interval_label: str = "interval"
):
    """Exceedance probability per bin at the bin centres with Wilson error bars, bin widths as horizontal
    bars.

    **Arguments:**

    - `binned`: an `exceedance_by_bin` table.
    - `xlabel`: the label of the binned column's axis (with its unit).
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.
    - `interval_label`: the legend's name of the error bars (e.g. "95 % Wilson interval").

    **Returns:**

    The matplotlib `Figure`.
    """
    fig = _figure((5.0, 3.4))
    ax = fig.subplots()
    shown = binned[binned["n"] > 0]
    ax.errorbar(
        shown["bin_mid"],
        shown["probability"],
        yerr=_yerr(shown),
        xerr=0.5 * (shown["bin_high"] - shown["bin_low"]),
        fmt="o",
        capsize=3,
        label=f"k / n per bin, {interval_label}",
    )
    ax.set_ylim(0, 1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(PROBABILITY_LABEL)
    ax.legend(fontsize="small")
    _title(fig, title, fontsize=9.0)
    return _finish(fig, path)


def plot_by_group(
    grouped: pd.DataFrame, label: str, path=None, title: str | None = None, interval_label: str = "interval"
):
    """Exceedance probability per group (an `exceedance_by_group` table) with its error bars: against the
    value for numeric groups (a speed), as horizontal bars named by the value otherwise (a record).

    **Arguments:**

    - `grouped`: an `exceedance_by_group` table.
    - `label`: the name of the grouping column (with its unit, e.g. "train speed (km/h)", "record").
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.
    - `interval_label`: the legend's name of the error bars (e.g. "95 % Wilson interval").

    **Returns:**

    The matplotlib `Figure`.
    """
    shown = grouped[grouped["n"] > 0]
    numeric = pd.api.types.is_numeric_dtype(shown["value"])
    if numeric:
        fig = _figure((5.0, 3.4))
        ax = fig.subplots()
        ax.errorbar(
            shown["value"],
            shown["probability"],
            yerr=_yerr(shown),
            fmt="o",
            capsize=3,
            label=f"k / n, {interval_label}",
        )
        ax.set_ylim(0, 1)
        ax.set_xlabel(label)
        ax.set_ylabel(PROBABILITY_LABEL)
    else:
        names = [str(v) if len(str(v)) <= 40 else str(v)[:37] + "..." for v in shown["value"]]
        fig = _figure((7.0, 1.8 + 0.28 * max(1, len(names))))
        ax = fig.subplots()
        ax.barh(
            range(len(names)),
            shown["probability"],
            xerr=_yerr(shown),
            capsize=3,
            color="tab:blue",
            label=f"k / n, {interval_label}",
        )
        ax.set_yticks(range(len(names)), [f"{n} ({k}/{m})" for n, k, m in zip(names, shown["k"], shown["n"])])
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_xlabel(PROBABILITY_LABEL)
        ax.set_ylabel(label)
    ax.legend(fontsize="small", loc="lower right" if not numeric else "best")
    _title(fig, title, fontsize=9.0)
    return _finish(fig, path)


def plot_fragility(
    im,
    failed,
    fragility: Fragility | FragilityBand | None,
    path=None,
    title: str | None = None,
    why_not: str | None = None,
    xlabel: str = "intensity measure",
    unit: str = "",
):
    """Outcomes (0/1, lightly jittered), their fraction in 10 quantile bins of IM and the fitted fragility
    curve, with its bootstrap band when `fragility` is a `FragilityBand`.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes, the same length.
    - `fragility`: the fitted `Fragility` or `FragilityBand`; None: the outcomes only, and `why_not` written
      on the plot.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.
    - `why_not`: why no curve could be fitted (e.g. too few exceedances), shown when `fragility` is None.
    - `xlabel`: the label of the intensity axis (with its unit).
    - `unit`: the intensity's unit in the legend (e.g. "g").

    **Returns:**

    The matplotlib `Figure`.
    """
    x, y = _fragility_data(im, failed)
    fig = _figure((5.5, 3.8))
    ax = fig.subplots()
    jitter = np.random.default_rng(0).uniform(-0.02, 0.02, size=y.size)
    ax.plot(x, y + jitter, ".", ms=2, alpha=0.3, color="0.5", label="outcomes (0/1)")
    order = np.argsort(x)
    groups = [g for g in np.array_split(order, min(10, x.size)) if g.size]
    ax.plot([x[g].mean() for g in groups], [y[g].mean() for g in groups], "s", label="fraction per IM decile")
    band = fragility if isinstance(fragility, FragilityBand) else None
    fit = band.fragility if band is not None else fragility
    u = f" {unit}" if unit else ""
    if band is not None:
        lo, hi = (round(100 * q) for q in band.quantiles)
        ax.fill_between(
            band.im,
            band.curve_low,
            band.curve_high,
            alpha=0.25,
            color="tab:orange",
            label=f"{lo}-{hi} % bootstrap band ({band.n_fitted} resamples)",
        )
    if fit is not None:
        top = band.im.max() if band is not None else max(x.max(), fit.theta * np.exp(2 * fit.beta))
        curve = fragility_curve(fit, np.linspace(0.0, top, 200))
        ax.plot(
            curve["im"],
            curve["probability"],
            "-",
            color="tab:orange",
            label=f"lognormal fit: median {fit.theta:.3g}{u}, beta {fit.beta:.2f}",
        )
    else:
        ax.text(
            0.5,
            0.5,
            "no fragility curve fitted:\n" + textwrap.fill(str(why_not or "unknown reason"), 48),
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize="small",
            bbox=dict(boxstyle="round", fc="white", ec="tab:red"),
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(exceedance | IM)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize="x-small", loc="upper left")
    _title(fig, title, fontsize=9.0)
    return _finish(fig, path)


def plot_timing(timing: pd.DataFrame, throughput: dict | None = None, path=None, title: str | None = None):
    """Wall time of each chunk (from `DIR/timing.jsonl`; the first includes compilation) against the chunk's
    number, and the campaign's rate over its wall time and its compilation and set-up time (from
    `DIR/throughput.json`) in the title when given.

    **Arguments:**

    - `timing`: a DataFrame with columns `chunk`, `n_scenarios`, `wall_s` (s), one row per finished chunk.
    - `throughput`: the campaign's throughput record (`scenarios_per_minute`, `wall_s`, `compile_s`, ...);
      None: not recorded.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: a title from `throughput`.

    **Returns:**

    The matplotlib `Figure`.
    """
    fig = _figure((5.5, 3.4))
    ax = fig.subplots()
    t = timing.sort_values("chunk")
    ax.bar(range(len(t)), t["wall_s"], color="tab:blue", label="wall time of the chunk (s)")
    ax.set_xticks(range(len(t)), [str(int(c)) for c in t["chunk"]])
    if len(t) > 20:  # a label every few chunks
        for j, lab in enumerate(ax.get_xticklabels()):
            lab.set_visible(j % max(1, len(t) // 10) == 0)
    ax.set_xlabel("chunk")
    ax.set_ylabel("wall time (s)")
    ax.legend(fontsize="small")
    if title is None:
        title = "wall time per chunk (the first includes compilation)"
        if throughput:
            title += (
                f"; campaign: {int(throughput['n_scenarios'])} scenarios in {float(throughput['wall_s']):.1f} s, "
                f"{float(throughput['scenarios_per_minute']):.1f} a minute over the wall time"
            )
            compile_s = throughput.get("compile_s")
            if compile_s is not None and np.isfinite(float(compile_s)):
                title += f", of which {float(compile_s):.1f} s compilation and set-up"
    _title(fig, title, fontsize=9.0)
    return _finish(fig, path)
