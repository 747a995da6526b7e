"""Plots of a campaign's statistics: exceedance tables, convergence, exceedance per bin, fragility curves,
as matplotlib `Figure` objects without pyplot state (safe under any backend, Agg included)."""

from __future__ import annotations

import textwrap

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ._exceedance import TRAIN
from ._fragility import Fragility, _fragility_data, fragility_curve


def _figure(figsize):
    return Figure(figsize=figsize, layout="constrained")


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
        ax.set_ylabel("P(exceed)")
        ax.set_title(f"{metric} > {sub['limit'].iloc[0]:g}", fontsize="medium")
    axes[-1].set_xlabel("vehicle")
    if title:
        fig.suptitle(title, fontsize="medium")
    return _finish(fig, path)


def plot_convergence(curve: pd.DataFrame, path=None, title: str | None = None):
    """Running exceedance estimate of `convergence_curve` with its confidence band, against the number of
    scenarios (log axis).

    **Arguments:**

    - `curve`: a `convergence_curve`.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot (the event and the interval); None: none.

    **Returns:**

    The matplotlib `Figure`.
    """
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    ax.fill_between(curve["n"], curve["ci_low"], curve["ci_high"], alpha=0.3, label="confidence interval")
    ax.plot(curve["n"], curve["probability"], "o-", ms=3, label="estimate")
    ax.set_xscale("log")
    ax.set_xlabel("number of scenarios")
    ax.set_ylabel("P(exceed)")
    ax.legend()
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)


def plot_by_bin(binned: pd.DataFrame, xlabel: str, path=None, title: str | None = None):
    """Exceedance probability per bin at the bin centres with Wilson error bars, bin widths as horizontal
    bars.

    **Arguments:**

    - `binned`: an `exceedance_by_bin` table.
    - `xlabel`: the label of the binned column's axis (with its unit).
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.

    **Returns:**

    The matplotlib `Figure`.
    """
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    shown = binned[binned["n"] > 0]
    ax.errorbar(
        shown["bin_mid"],
        shown["probability"],
        yerr=_yerr(shown),
        xerr=0.5 * (shown["bin_high"] - shown["bin_low"]),
        fmt="o",
        capsize=3,
    )
    ax.set_ylim(0, 1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(exceed)")
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)


def plot_fragility(
    im,
    failed,
    fragility: Fragility | None,
    path=None,
    title: str | None = None,
    why_not: str | None = None,
    xlabel: str = "intensity measure",
):
    """Outcomes (0/1, lightly jittered), their fraction in 10 quantile bins of IM and the fitted fragility
    curve.

    **Arguments:**

    - `im`: the intensity measures of the scenarios (> 0, e.g. PGA in g), a 1-D array.
    - `failed`: their 0/1 (or boolean) outcomes, the same length.
    - `fragility`: the fitted `Fragility`; None: the outcomes only, and `why_not` written on the plot.
    - `path`: where to save the figure as a PNG (150 dpi); None: not saved.
    - `title`: the title above the plot; None: none.
    - `why_not`: why no curve could be fitted (e.g. perfect separation), shown when `fragility` is None.
    - `xlabel`: the label of the intensity axis (with its unit).

    **Returns:**

    The matplotlib `Figure`.
    """
    x, y = _fragility_data(im, failed)
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    jitter = np.random.default_rng(0).uniform(-0.02, 0.02, size=y.size)
    ax.plot(x, y + jitter, ".", ms=2, alpha=0.3, color="0.5", label="outcomes")
    order = np.argsort(x)
    groups = [g for g in np.array_split(order, min(10, x.size)) if g.size]
    ax.plot([x[g].mean() for g in groups], [y[g].mean() for g in groups], "s", label="binned fraction")
    if fragility is not None:
        curve = fragility_curve(
            fragility, np.linspace(0.0, max(x.max(), fragility.theta * np.exp(2 * fragility.beta)), 200)
        )
        ax.plot(
            curve["im"],
            curve["probability"],
            "-",
            label=f"lognormal: theta={fragility.theta:.3g}, beta={fragility.beta:.2f}",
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
    ax.set_ylabel("P(fail | IM)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)
