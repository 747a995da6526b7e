"""The report of a finished (or partial) campaign: exceedance table, convergence, timing and intensity
dependence, fragility fit, with plots (`vbi-jax report DIR`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .._errors import VbiInputError
from ..sensitivity import smoothed_exceedance
from ._exceedance import (
    DEFAULT_LIMITS,
    METRIC_DEFINITIONS,
    counted_results,
    definition_limits,
    exceedance_by_bin,
    exceedance_table,
    vehicle_columns,
)
from ._fragility import fit_lognormal_fragility
from ._intervals import convergence_curve
from ._plots import plot_by_bin, plot_convergence, plot_exceedance, plot_fragility
from ._store import CampaignStore


#: scenario columns the report bins the train's exceedance by, when the campaign varies them, with their
#: axis labels: the timing, the intensity and the swept parameters (exceedance against parameter)
BIN_COLUMNS = {
    "arrival_time_s": "earthquake arrival time (s)",
    "pga_g": "PGA (g)",
    "speed_kmh": "train speed (km/h)",
    "incidence_deg": "incidence of the record (degrees)",
    "bridge_damping_ratio": "bridge modal damping ratio (-)",
    "primary_damping_scale": "primary suspension damping factor (-)",
    "secondary_damping_scale": "secondary suspension damping factor (-)",
}


def _train_max(df, metric):
    cols = list(vehicle_columns(df, metric).values())
    return df[cols].max(axis=1) if cols else None


#: the per-scenario table's CSV file in the report folder (`campaign_report(..., csv=True)`)
SCENARIOS_CSV = "scenarios.csv"


def campaign_report(
    directory,
    *,
    confidence: float = 0.95,
    bins: int = 8,
    limits=None,
    plots: bool = True,
    metric: str = "paper",
    csv: bool = False,
) -> dict:
    """Statistics of the campaign in `directory`: exceedance tables, convergence, bins and a fragility fit.

    Plots and CSV tables go to `directory/report/`.

    Arguments:
        directory: the campaign's output folder (with its `results/`).
        confidence: the confidence level of the Wilson intervals (default 0.95).
        bins: the number of bins of the exceedance against arrival time, PGA and the other swept scenario
            parameters (`BIN_COLUMNS`; at most the number of distinct values).
        limits: the limits, keyed `derailment`, `offload`, `car_acc_vertical`, `car_acc_lateral` (default
            `DEFAULT_LIMITS`), the same for either `metric`.
        plots: write the PNG plots (default True).
        metric: the definition of the running-safety measures (`METRIC_DEFINITIONS`): `"paper"` (the default:
            the instantaneous Q/P and offload factor, columns `derailment_v{i}`, `offload_v{i}`) or
            `"en14363"` (Y/Q as EN 14363 evaluates it, the offload factor's sliding mean and the flange-climb
            flag, columns `yq_en14363_v{i}`, `offload_sliding_mean_v{i}`, `flange_climb_v{i}`).
        csv: also write the per-scenario table (every finished scenario's row of `DIR/results/`, sorted by
            `scenario_id`: its parameters, results and status) to `directory/report/scenarios.csv`, its path
            in `rep["csv"]`; missing values are empty cells.

    Returns:
        The dict `rep`: `table` (exceedance per metric and vehicle and for the train, Wilson intervals; `n` and
        `k` the scenarios each probability counts and its exceedances), `exceedance` (its rows as dicts),
        `n_scenarios`, `n_failed` (left out: numerical failures before any loss of contact, rows not run),
        `n_counted`, `n_contact_loss` (counted as exceeding every wheel-load limit), `n_drift`,
        `failure_reasons` and `status_treatment` (`vbi_jax.campaign.counted_results`), `plots` (the report
        folder), `definition` (the chosen `metric`), the convergence of the whole-train Q/P and offload
        estimates, exceedance against arrival time and PGA, and a lognormal fragility fit of the train's "any
        limit exceeded" against PGA when the outcomes allow one. Raises `VbiInputError` for an unknown
        `metric`, a `directory` without `results/` or without a finished chunk, or results lacking the
        columns of `metric`."""
    if metric not in METRIC_DEFINITIONS:
        raise VbiInputError(f"expected one of {sorted(METRIC_DEFINITIONS)}, got {metric!r}", field="metric")
    store = CampaignStore(directory)
    if not (Path(directory) / "results").is_dir():
        raise VbiInputError(
            "no results/ folder: not a campaign output (run `vbi-jax campaign` first)", source=str(directory)
        )
    df = store.results()
    if not len(df):
        raise VbiInputError("the campaign has no finished chunk yet", source=str(directory))
    limits = dict(DEFAULT_LIMITS if limits is None else limits)
    names = METRIC_DEFINITIONS[metric]
    table_limits = definition_limits(metric, limits)
    if metric != "paper":
        missing = [c for c in names.values() if not vehicle_columns(df, c)]
        if missing:
            raise VbiInputError(
                f"the results have no {missing[0]}_v1, {missing[0]}_v2, ... columns (a campaign run "
                f"before the {metric} evaluation existed?); use metric='paper'",
                source=str(directory),
                field="metric",
            )
        # car-body limits without columns are skipped as in the default table
        table_limits = {k: v for k, v in table_limits.items() if k in names.values() or vehicle_columns(df, k)}
    ok, status = counted_results(df)  # contact loss counts as exceeding; numerical failures are left out
    table = exceedance_table(df, table_limits if metric != "paper" else limits, confidence=confidence)
    outdir = Path(directory) / "report"
    outdir.mkdir(exist_ok=True)
    table.to_csv(outdir / "exceedance.csv", index=False)
    if csv:  # the raw rows, as stored (before contact loss is counted as an exceedance)
        df.to_csv(outdir / SCENARIOS_CSV, index=False)
    rep = {
        "n_scenarios": int(len(df)),
        "n_failed": status["n_failed"],
        "n_counted": status["n_counted"],
        "n_contact_loss": status["n_contact_loss"],
        "n_drift": status["n_drift"],
        "failure_reasons": status["failure_reasons"],
        "status_treatment": status["status_treatment"],
        "table": table,
        "exceedance": table.to_dict(orient="records"),
        "plots": str(outdir),
        "definition": metric,
    }
    interval = f"{confidence:.0%} Wilson intervals"
    n_text = f"{status['n_counted']} of {len(df)} scenarios counted ({status['n_contact_loss']} lost contact)"
    if csv:
        rep["csv"] = str(outdir / SCENARIOS_CSV)
    if plots:
        plot_exceedance(
            table,
            outdir / "exceedance.png",
            title=f"P(peak > limit) per vehicle and for the train ({metric} definition); {n_text}; {interval}",
        )
    # any safety limit exceeded by any vehicle: the train's outcome
    qp, off = _train_max(ok, names["derailment"]), _train_max(ok, names["offload"])
    if qp is not None and off is not None and len(ok):
        unsafe = (qp > limits["derailment"]) | (off > limits["offload"])
        if "flange_climb" in names:
            unsafe = unsafe | (_train_max(ok, names["flange_climb"]) > 0.5)
        failed = unsafe.astype(float).to_numpy()
        event = (
            f"any vehicle: {names['derailment']} > {limits['derailment']:g} or {names['offload']} > "
            f"{limits['offload']:g}" + (" or flange climb" if "flange_climb" in names else "")
        )
        rep["train_event"] = event
        curve = convergence_curve(failed, confidence=confidence)
        curve.to_csv(outdir / "convergence.csv", index=False)
        rep["convergence"] = curve.to_dict(orient="records")
        if plots:
            plot_convergence(
                curve,
                outdir / "convergence.png",
                title=f"P({event}); {interval.replace('Wilson intervals', 'Wilson band')}",
            )
        work = ok.assign(train_unsafe=failed)
        # the timing and intensity, and every other scenario parameter the campaign sweeps
        for col, label in BIN_COLUMNS.items():
            if col in work and work[col].notna().sum() > 1 and work[col].nunique() > 1:
                b = exceedance_by_bin(
                    work, "train_unsafe", 0.5, col, min(bins, int(work[col].nunique())), confidence=confidence
                )
                b.to_csv(outdir / f"exceedance_by_{col}.csv", index=False)
                rep[f"exceedance_by_{col}"] = b.to_dict(orient="records")
                if plots:
                    plot_by_bin(
                        b,
                        label,
                        outdir / f"exceedance_by_{col}.png",
                        title=f"P({event}) per bin of {label}; {interval}",
                    )
        im = work["pga_g"].to_numpy(dtype=float) if "pga_g" in work else np.array([])
        good = np.isfinite(im) & (im > 0)
        frag_title = f"lognormal fragility of P({event}) against PGA"
        try:
            frag = fit_lognormal_fragility(im[good], failed[good])
            rep["fragility"] = {"theta_g": frag.theta, "beta": frag.beta, "n": frag.n}
            if plots:
                plot_fragility(
                    im[good], failed[good], frag, outdir / "fragility_pga.png", title=frag_title, xlabel="PGA (g)"
                )
        except VbiInputError as exc:
            why = str(exc).split(": ", 1)[-1] if str(exc).startswith("failed") else str(exc)
            rep["fragility"] = {"note": f"not fitted: {why}"}
            if plots and good.any():  # the outcomes, and why no curve
                plot_fragility(
                    im[good],
                    failed[good],
                    None,
                    outdir / "fragility_pga.png",
                    title=frag_title,
                    why_not=why,
                    xlabel="PGA (g)",
                )
    smooth = smoothed_exceedance_table(ok, limits)
    if smooth is not None:
        smooth.to_csv(outdir / "smoothed_exceedance.csv", index=False)
        rep["smoothed_exceedance"] = smooth.to_dict(orient="records")
    pd.Series({k: v for k, v in rep.items() if isinstance(v, (int, str))}).to_csv(outdir / "summary.csv")
    return rep


def smoothed_exceedance_table(df: pd.DataFrame, limits=None, relative_width: float = 0.05):
    """From a campaign with gradient columns (`[sensitivity]`): per train-level measure with a limit, the
    smoothed exceedance probability P_s = mean sigmoid((KS - limit) / w), w = `relative_width` x limit, and
    its gradient dP_s/dtheta per parameter (`vbi_jax.sensitivity.smoothed_exceedance`). None without
    gradient columns. Columns: metric, limit, width, parameter, probability_smooth, gradient, n."""
    limits = dict(DEFAULT_LIMITS if limits is None else limits)
    rows = []
    for metric, limit in limits.items():
        col = f"ks_{metric}"
        grads = [c for c in df.columns if c.startswith(f"d_{metric}__d_")]
        if col not in df or not grads:
            continue
        sub = df[[col] + grads].dropna()
        if not len(sub):
            continue
        w = relative_width * float(limit)
        p, g = smoothed_exceedance(sub[col].to_numpy(), float(limit), w, sub[grads].to_numpy())
        for c, gi in zip(grads, np.asarray(g)):
            rows.append(
                {
                    "metric": metric,
                    "limit": float(limit),
                    "width": w,
                    "parameter": c.split("__d_", 1)[1],
                    "probability_smooth": float(p),
                    "gradient": float(gi),
                    "n": int(len(sub)),
                }
            )
    return pd.DataFrame(rows) if rows else None
