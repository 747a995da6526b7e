"""The report of a finished (or partial) campaign (`vbi-jax report DIR`): the train-level exceedance of every
limit first, the per-vehicle table, the exceedance per record, per speed and per bin of PGA, arrival time
and the other swept parameters, the convergence of the estimate, a lognormal fragility fit against PGA with
its bootstrap band when the outcomes allow a meaningful one, the campaign's throughput, plots and tables in
`DIR/report/`, and its text (`_report_text`). Every statistic counts the rows as `counted_results` says
(rows flagged `BEFORE_EARTHQUAKE` counted apart). NumPy, SciPy, pandas and matplotlib."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .._errors import VbiInputError
from .._json import dumps
from ..sensitivity import smoothed_exceedance
from ._exceedance import (
    DEFAULT_LIMITS,
    METRIC_DEFINITIONS,
    TRAIN,
    counted_results,
    definition_limits,
    exceedance_by_bin,
    exceedance_by_group,
    exceedance_probability,
    exceedance_table,
    vehicle_columns,
)
from ._fragility import FIT_MINIMUM, bootstrap_fragility, fragility_counts, fragility_fit_problem
from ._intervals import convergence_curve
from ._plots import plot_by_bin, plot_by_group, plot_convergence, plot_exceedance, plot_fragility, plot_timing
from ._report_text import MEASURE_LABELS, interval_text, report_text
from ._store import CampaignStore
from ._throughput import THROUGHPUT_FILE


#: scenario columns the report bins the train's exceedance by, when the campaign varies them, with their
#: axis labels: the timing, the intensity and the swept parameters (exceedance against parameter); a column
#: with at most `bins` distinct values (the levels of a grid) is taken per value instead
BIN_COLUMNS = {
    "arrival_time_s": "earthquake arrival time (s)",
    "pga_g": "PGA (g)",
    "speed_kmh": "train speed (km/h)",
    "incidence_deg": "incidence of the record (degrees)",
    "bridge_damping_ratio": "bridge modal damping ratio (-)",
    "primary_damping_scale": "primary suspension damping factor (-)",
    "secondary_damping_scale": "secondary suspension damping factor (-)",
}

#: scenario columns the report groups the train's exceedance by, one row per distinct value (a speed only
#: when it takes at most `MAX_GROUPS` values; else it is binned as `BIN_COLUMNS` says), with their labels
GROUP_COLUMNS = {"record": "record", "speed_kmh": "train speed (km/h)"}
MAX_GROUPS = 24

#: the order of the limits in the train-level table: the running safety of the paper, EN 14363's, comfort
MEASURE_ORDER = (
    "derailment",
    "offload",
    "yq_en14363",
    "offload_sliding_mean",
    "flange_climb",
    "car_acc_vertical",
    "car_acc_lateral",
)

#: the campaign's throughput record, written by `run_campaign`: {n_scenarios, wall_s (s), compile_s (s; set-up
#: and compilation before the first chunk's result), scenarios_per_minute, steady_scenarios_per_minute,
#: workers, mode}
#: the wall time of each chunk, one JSON object a line: {chunk, n_scenarios, wall_s (s), rss_mib}
TIMING_FILE = "timing.jsonl"

#: the per-scenario table's CSV file in the report folder (`campaign_report(..., csv=True)`)
SCENARIOS_CSV = "scenarios.csv"


def _train_max(df, metric):
    cols = list(vehicle_columns(df, metric).values())
    return df[cols].max(axis=1) if cols else None


def read_throughput(directory) -> dict | None:
    """The campaign's throughput record `DIR/throughput.json` (`THROUGHPUT_FILE`), or None when absent or
    unreadable.

    Arguments:
        directory: the campaign's output folder.

    Returns:
        The record as a dict (`n_scenarios`, `wall_s` in s, `compile_s` in s, `scenarios_per_minute`,
        `steady_scenarios_per_minute`, `workers`, `mode`), or None.
    """
    path = Path(directory) / THROUGHPUT_FILE
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    needed = ("n_scenarios", "wall_s", "scenarios_per_minute")
    return rec if isinstance(rec, dict) and all(k in rec for k in needed) else None


def read_timing(directory) -> pd.DataFrame | None:
    """The chunks' wall times of `DIR/timing.jsonl` (`TIMING_FILE`; the last entry of a chunk that ran more
    than once), or None when absent or empty.

    Arguments:
        directory: the campaign's output folder.

    Returns:
        A DataFrame with columns `chunk, n_scenarios, wall_s` (s), sorted by chunk, or None.
    """
    path = Path(directory) / TIMING_FILE
    rows = []
    try:
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
                rows.append(
                    {"chunk": int(r["chunk"]), "n_scenarios": int(r["n_scenarios"]), "wall_s": float(r["wall_s"])}
                )
            except (ValueError, KeyError, TypeError):
                continue
    except OSError:
        return None
    if not rows:
        return None
    return pd.DataFrame(rows).drop_duplicates("chunk", keep="last").sort_values("chunk").reset_index(drop=True)


def _train_limits(df: pd.DataFrame, metric: str, limits: dict) -> dict:
    """{column prefix: limit} of every measure with per-vehicle columns in `df`, in `MEASURE_ORDER`: the chosen
    definition's running-safety measures, the other definition's where present, the car-body accelerations."""
    both = {**definition_limits("en14363", limits), **definition_limits("paper", limits)}
    both.update(definition_limits(metric, limits))
    return {m: both[m] for m in MEASURE_ORDER if m in both and vehicle_columns(df, m)}


def _train_rows(df, metric, limits, confidence, failed, event) -> pd.DataFrame:
    """The train-level table: the running-safety event of the definition first, then each limit."""
    r = exceedance_probability(failed, 0.5, confidence)
    rows = [dict(measure="running_safety", event=event, limit=np.nan, **{k: r[k] for k in _STAT})]
    table = exceedance_table(df, _train_limits(df, metric, limits), confidence=confidence)
    for t in table[table["vehicle"] == TRAIN].to_dict(orient="records"):
        label = MEASURE_LABELS.get(t["metric"], t["metric"])
        rows.append(
            dict(measure=t["metric"], event=f"{label} > {t['limit']:g}", limit=t["limit"], **{k: t[k] for k in _STAT})
        )
    return pd.DataFrame(rows, columns=["measure", "event", "limit", *_STAT])


_STAT = ("probability", "ci_low", "ci_high", "n", "k")


def campaign_report(
    directory,
    *,
    confidence: float = 0.95,
    bins: int = 8,
    limits=None,
    plots: bool = True,
    metric: str = "paper",
    csv: bool = False,
    n_resamples: int = 300,
    seed: int = 0,
) -> dict:
    """Statistics of the campaign in `directory`: the train-level events, the per-vehicle table, exceedance per
    record, speed and bin, convergence, a fragility fit with its bootstrap band, throughput; plots and tables
    in `directory/report/`, the text in `report.txt` there and in `rep["text"]`.

    Arguments:
        directory: the campaign's output folder (with its `results/`).
        confidence: the two-sided confidence level of the Wilson score intervals (default 0.95).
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
        n_resamples: the bootstrap resamples of the fragility band (default 300).
        seed: the seed of the fragility bootstrap's generator (the band is deterministic for a seed).

    Returns:
        The dict `rep`: `interval` (the method and level, e.g. "Wilson score interval, 95 % (two-sided)"),
        `confidence`; `train` (the train-level events as dicts: `measure`, `event`, `limit`, `probability`,
        `ci_low`, `ci_high`, `n`, `k`; first the definition's running-safety event, any vehicle exceeding
        any of its limits, then each limit with columns in the results: the paper's, EN 14363's, comfort);
        `table` (the definition's exceedance per limit and vehicle and for the train, also in
        `exceedance.csv` and `exceedance.json`) and `exceedance` (its rows as dicts); `n_scenarios`,
        `n_counted`, `n_failed` (left out: numerical failures before any loss of contact, rows not run),
        `n_before_earthquake` and `before_earthquake` (left out: flagged `BEFORE_EARTHQUAKE`, with their
        speeds, vehicles and scenario ids), `n_contact_loss` (counted as exceeding every wheel-load limit),
        `n_drift`, `failure_reasons`, `status_treatment` (`counted_results`); `train_event`, `convergence`;
        `exceedance_by_record`, `exceedance_by_speed_kmh` and `exceedance_by_{column}` for each swept
        `BIN_COLUMNS` column (rows with `n`, `k`, `probability` and its interval; per distinct `value`
        for records and for columns with few values, else per bin `bin_low`, `bin_high`, `bin_mid`);
        `fragility` (`theta_g`, `beta`, their 5-95 % bootstrap bands `theta_g_band`, `beta_band`, `n`, the
        counts, `n_resamples`, `n_fitted`, `seed`, and a `warning` when the median
        lies outside the campaign's PGA range; or `note`: "not fitted: " and why, with the counts);
        `throughput` (`DIR/throughput.json`, None when not recorded); `plots` (the report folder);
        `definition` (the chosen `metric`); `text` (the printed report). Raises `VbiInputError` for an
        unknown `metric`, a `directory` without `results/` or without a finished chunk, or results lacking
        the columns of `metric`."""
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
    # contact loss counts as exceeding; numerical failures and rows before the earthquake are left out
    ok, status = counted_results(df, table_limits)
    table = exceedance_table(df, table_limits if metric != "paper" else limits, confidence=confidence)
    outdir = Path(directory) / "report"
    outdir.mkdir(exist_ok=True)
    table.to_csv(outdir / "exceedance.csv", index=False)
    interval = interval_text(confidence)
    (outdir / "exceedance.json").write_text(
        dumps({"interval": interval, "definition": metric, "rows": table.to_dict(orient="records")}, indent=1)
    )
    if csv:  # the raw rows, as stored (before contact loss is counted as an exceedance)
        df.to_csv(outdir / SCENARIOS_CSV, index=False)
    rep = {
        "interval": interval,
        "confidence": float(confidence),
        "n_scenarios": int(len(df)),
        "n_failed": status["n_failed"],
        "n_before_earthquake": status["n_before_earthquake"],
        "before_earthquake": status["before_earthquake"],
        "n_counted": status["n_counted"],
        "n_contact_loss": status["n_contact_loss"],
        "n_drift": status["n_drift"],
        "failure_reasons": status["failure_reasons"],
        "status_treatment": status["status_treatment"],
        "table": table,
        "exceedance": table.to_dict(orient="records"),
        "plots": str(outdir),
        "definition": metric,
        "throughput": read_throughput(directory),
    }
    level = f"{confidence * 100:g} % Wilson"
    n_text = f"{status['n_counted']} of {len(df)} scenarios counted"
    if csv:
        rep["csv"] = str(outdir / SCENARIOS_CSV)
    if plots:
        plot_exceedance(
            table,
            outdir / "exceedance.png",
            title=f"P(peak > limit) per vehicle and for the train ({metric} definition); {n_text}; "
            f"{level} score intervals",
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
        train = _train_rows(df, metric, limits, confidence, failed, event)
        train.to_csv(outdir / "train.csv", index=False)
        rep["train"] = train.to_dict(orient="records")
        curve = convergence_curve(failed, confidence=confidence)
        curve.to_csv(outdir / "convergence.csv", index=False)
        rep["convergence"] = curve.to_dict(orient="records")
        if plots:
            plot_convergence(
                curve,
                outdir / "convergence.png",
                title=f"running estimate of P({event}) against the number of scenarios; {level} score band",
                band_label=f"{level} score interval",
            )
        work = ok.assign(train_unsafe=failed)
        _by_parameter(work, rep, outdir, event, bins, confidence, plots)
        _fragility(work, failed, rep, outdir, event, plots, n_resamples, seed)
    else:
        rep["train"] = []
    timing = read_timing(directory)
    if plots and timing is not None:
        plot_timing(timing, rep["throughput"], outdir / "timing.png")
    smooth = smoothed_exceedance_table(ok, limits)
    if smooth is not None:
        smooth.to_csv(outdir / "smoothed_exceedance.csv", index=False)
        rep["smoothed_exceedance"] = smooth.to_dict(orient="records")
    rep["text"] = report_text(rep)
    (outdir / "report.txt").write_text(rep["text"] + "\n")
    pd.Series({k: v for k, v in rep.items() if isinstance(v, (int, str)) and k != "text"}).to_csv(
        outdir / "summary.csv"
    )
    return rep


def _by_parameter(work, rep, outdir, event, bins, confidence, plots):
    """The train's exceedance per record and speed (`GROUP_COLUMNS`) and for each swept `BIN_COLUMNS` column
    per bin, or per value where it takes at most `bins` values (the levels of a grid), into `rep` and the
    report folder."""
    level = f"{confidence * 100:g} % Wilson score interval"
    columns = {**GROUP_COLUMNS, **BIN_COLUMNS}
    for col, label in columns.items():
        if col not in work or not work[col].notna().any():
            continue
        distinct = int(work[col].nunique())
        if col == "record" or 1 < distinct <= (MAX_GROUPS if col in GROUP_COLUMNS else bins):
            g = exceedance_by_group(work, "train_unsafe", 0.5, col, confidence=confidence)
            kind, table, plot = "per", g, plot_by_group
        elif col in BIN_COLUMNS and distinct > 1:
            b = exceedance_by_bin(work, "train_unsafe", 0.5, col, min(bins, distinct), confidence=confidence)
            kind, table, plot = "per bin of", b, plot_by_bin
        else:
            continue
        table.to_csv(outdir / f"exceedance_by_{col}.csv", index=False)
        rep[f"exceedance_by_{col}"] = table.to_dict(orient="records")
        if plots:
            plot(
                table,
                label,
                outdir / f"exceedance_by_{col}.png",
                title=f"P({event}) {kind} {label}",
                interval_label=level,
            )


def _fragility(work, failed, rep, outdir, event, plots, n_resamples, seed):
    """The lognormal fragility of the train's event against PGA with its bootstrap band, when the outcomes
    allow a meaningful fit (`FIT_MINIMUM`); else the reason, into `rep` and the report folder."""
    im = work["pga_g"].to_numpy(dtype=float) if "pga_g" in work else np.array([])
    good = np.isfinite(im) & (im > 0)
    if not good.any():
        rep["fragility"] = {"note": "not fitted: no scenario with a PGA (column pga_g)"}
        return
    x, y = im[good], failed[good]
    counts = fragility_counts(x, y)
    why = fragility_fit_problem(x, y)
    band = None
    if why is None:
        try:
            band = bootstrap_fragility(x, y, n_resamples=n_resamples, seed=seed)
        except VbiInputError as exc:
            why = str(exc).split(": ", 1)[-1] if str(exc).startswith("failed") else str(exc)
    if band is None:
        rep["fragility"] = {"note": f"not fitted: {why}", **counts, "minimum": dict(FIT_MINIMUM)}
    else:
        f = band.fragility
        rep["fragility"] = {
            "theta_g": f.theta,
            "beta": f.beta,
            "theta_g_band": [band.theta_low, band.theta_high],
            "beta_band": [band.beta_low, band.beta_high],
            "quantiles": list(band.quantiles),
            **counts,
            "n_resamples": band.n_resamples,
            "n_fitted": band.n_fitted,
            "seed": band.seed,
        }
        if not x.min() <= f.theta <= x.max():
            rep["fragility"]["warning"] = (
                f"the median {f.theta:.3g} g lies outside the campaign's PGA range {x.min():.3g}-{x.max():.3g} g: "
                "an extrapolation"
            )
    if plots:
        plot_fragility(
            x,
            y,
            band,
            outdir / "fragility_pga.png",
            title=f"lognormal fragility of P({event}) against PGA",
            why_not=why,
            xlabel="PGA (g)",
            unit="g",
        )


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
