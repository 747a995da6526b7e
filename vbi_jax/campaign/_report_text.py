"""The text of a campaign report (`vbi-jax report DIR`, `campaign_report(...)["text"]`): the interval method
and level, the statuses and the rows counted apart, the train-level events, the per-vehicle table one line a
vehicle, the exceedance per record, speed and PGA bin, the fragility fit or why there is none, the
campaign's throughput. Plain Python on the report's dict; nothing needs JAX."""

from __future__ import annotations

import math

import pandas as pd

from ._exceedance import TRAIN

#: the name of each measure (per-vehicle column prefix) in the report's text, with its unit where it has one
MEASURE_LABELS = {
    "derailment": "derailment factor Q/P",
    "offload": "offload factor",
    "yq_en14363": "Y/Q, EN 14363 2 m sliding mean",
    "offload_sliding_mean": "offload factor, 2 m sliding mean",
    "flange_climb": "flange-climb flag (EN 14363)",
    "car_acc_vertical": "vertical car-body acceleration (m/s^2)",
    "car_acc_lateral": "lateral car-body acceleration (m/s^2)",
}

#: the short column headings of the per-vehicle table
SHORT_LABELS = {
    "derailment": "Q/P",
    "offload": "offload",
    "yq_en14363": "Y/Q14363",
    "offload_sliding_mean": "offload_mean",
    "flange_climb": "flange_climb",
    "car_acc_vertical": "acc_vert",
    "car_acc_lateral": "acc_lat",
}


def interval_text(confidence: float) -> str:
    """The interval method and level as the report states it.

    Arguments:
        confidence: the two-sided confidence level, in (0, 1).

    Returns:
        e.g. "Wilson score interval, 95 % (two-sided)".
    """
    return f"Wilson score interval, {float(confidence) * 100:g} % (two-sided)"


def _p(value) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{float(value):.3f}"


def _columns(headers: list[str], rows: list[list[str]], indent: str = "  ") -> list[str]:
    """`rows` under `headers`, each column as wide as its widest cell; text left-aligned, the rest right."""
    widths = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h) for j, h in enumerate(headers)]
    left = [j == 0 for j in range(len(headers))]

    def line(cells):
        return indent + "  ".join(c.ljust(w) if lj else c.rjust(w) for c, w, lj in zip(cells, widths, left)).rstrip()

    return [line(headers)] + [line(r) for r in rows]


def _stat_cells(r: dict) -> list[str]:
    return [str(int(r["n"])), str(int(r["k"])), _p(r["probability"]), f"[{_p(r['ci_low'])}, {_p(r['ci_high'])}]"]


def _counts(rep: dict) -> list[str]:
    out = [
        f"scenarios: {rep['n_scenarios']} in the results; {rep['n_counted']} counted ({rep['n_contact_loss']} lost "
        f"wheel-rail contact: exceeding every wheel-load limit; {rep['n_drift']} flagged for constraint drift); "
        f"{rep['n_failed']} left out (failed numerically or not run); {rep.get('n_before_earthquake', 0)} before "
        "the earthquake"
    ]
    for why, k in rep["failure_reasons"].items():
        out.append(f"  left out: {k} x {why}")
    nb = rep.get("n_before_earthquake", 0)
    if nb:
        be = rep["before_earthquake"]
        speeds = ", ".join(f"{v:g} km/h ({k})" for v, k in be["speeds_kmh"].items()) or "speed not in the results"
        vehicles = ", ".join(f"{i} ({k})" for i, k in be["vehicles"].items()) or "not identified"
        out.append(
            f"  before the earthquake: {nb} scenario(s) lost contact or exceeded a limit on the deck before the "
            "earthquake arrived (the train's own running, not an earthquake effect: left out of every "
            f"probability below); at {speeds}; vehicles (scenarios): {vehicles}"
        )
    return out


def _per_vehicle(table: pd.DataFrame) -> list[str]:
    metrics = list(dict.fromkeys(table["metric"]))
    limits = {m: table.loc[table["metric"] == m, "limit"].iloc[0] for m in metrics}
    headers = ["vehicle"] + [f"{SHORT_LABELS.get(m, m)}>{limits[m]:g}" for m in metrics]
    cells = {(r["metric"], r["vehicle"]): r for r in table.to_dict(orient="records")}
    vehicles = [v for v in dict.fromkeys(table["vehicle"]) if v != TRAIN]
    rows = []
    for v in vehicles:
        row = [str(v)]
        for m in metrics:
            r = cells.get((m, v))
            row.append("" if r is None else f"{_p(r['probability'])} ({int(r['k'])}/{int(r['n'])})")
        rows.append(row)
    return _columns(headers, rows)


def _by(rep: dict, key: str, label: str, unit: str = "") -> list[str]:
    rows = rep.get(key)
    if not rows:
        return []
    if "value" in rows[0]:
        first = [f"{r['value']:g}" if isinstance(r["value"], (int, float)) else str(r["value"]) for r in rows]
        label = label.replace(" bin", "")
    else:
        first = [
            f"[{r['bin_low']:.3g}, {r['bin_high']:.3g}{']' if j == len(rows) - 1 else ')'}" for j, r in enumerate(rows)
        ]
    out = [f"per {label}:"]
    heading = label + (f" ({unit})" if unit else "")
    out += _columns([heading, "n", "k", "P", "interval"], [[f, *_stat_cells(r)] for f, r in zip(first, rows)])
    return out


def _fragility(rep: dict) -> list[str]:
    frag = rep.get("fragility")
    if frag is None:
        return []
    head = f"fragility (lognormal in PGA) of P({rep.get('train_event', 'the train event')}):"
    if "note" in frag:
        return [head, f"  {frag['note']}"]
    lo, hi = (round(100 * q) for q in frag["quantiles"])
    out = [
        head,
        f"  median {frag['theta_g']:.3g} g ({lo}-{hi} % bootstrap band {frag['theta_g_band'][0]:.3g}-"
        f"{frag['theta_g_band'][1]:.3g} g), beta {frag['beta']:.3g} ({frag['beta_band'][0]:.3g}-"
        f"{frag['beta_band'][1]:.3g})",
        f"  from {frag['exceedances']} exceedances and {frag['non_exceedances']} non-exceedances at "
        f"{frag['levels']} PGA levels; {frag['n_fitted']} of {frag['n_resamples']} resamples of the scenarios "
        f"refitted (seed {frag['seed']})",
    ]
    if "warning" in frag:
        out.append(f"  warning: {frag['warning']}")
    return out


def throughput_text(rec: dict | None) -> str:
    """The campaign's throughput as the report prints it.

    Arguments:
        rec: the record of `DIR/throughput.json` (`read_throughput`), or None.

    Returns:
        One line: scenarios a minute over the wall time, the compilation and set-up time apart, the rate
        after the first round of chunks (one per worker), workers and mode; "not recorded" without a record.
    """
    if not rec:
        return "throughput: not recorded (no throughput.json in the campaign folder)"
    text = (
        f"throughput: {int(rec['n_scenarios'])} scenarios in {float(rec['wall_s']):.1f} s wall time: "
        f"{float(rec['scenarios_per_minute']):.1f} scenarios a minute"
    )
    if rec.get("compile_s") is not None and math.isfinite(float(rec["compile_s"])):
        text += f"; compilation and set-up {float(rec['compile_s']):.1f} s (before the first chunk's result)"
    steady = rec.get("steady_scenarios_per_minute")
    if steady is not None and math.isfinite(float(steady)):
        first = "round of chunks (one per worker)" if int(rec.get("workers") or 1) > 1 else "chunk"
        text += f"; {float(steady):.1f} a minute after the first {first}"
    extra = ", ".join(f"{k} {rec[k]}" for k in ("workers", "mode") if rec.get(k) is not None)
    return text + (f" ({extra})" if extra else "")


def report_text(rep: dict) -> str:
    """The text of a campaign report.

    Arguments:
        rep: the dict of `campaign_report`.

    Returns:
        The text, lines joined by newlines: the definition and interval, the statuses, the train-level events,
        the per-vehicle table, the exceedance per record, speed and PGA bin, the fragility, the throughput and
        where the files are.
    """
    lines = [
        f"running-safety definition: {rep['definition']}; intervals: {rep['interval']}; n scenarios counted, "
        "k exceedances, P = k / n",
        *_counts(rep),
        "",
        "train (any vehicle exceeds the limit):",
    ]
    if rep.get("train"):
        lines += _columns(["event", "n", "k", "P", "interval"], [[r["event"], *_stat_cells(r)] for r in rep["train"]])
    else:
        lines.append("  no counted scenario")
    lines += [
        "",
        "per vehicle: P (k/n); the intervals in exceedance.csv and exceedance.json",
        *_per_vehicle(rep["table"]),
    ]
    event = rep.get("train_event")
    if event:
        lines += ["", f"train event P({event}):"]
        lines += _by(rep, "exceedance_by_record", "record")
        lines += _by(rep, "exceedance_by_speed_kmh", "speed", "km/h")
        lines += _by(rep, "exceedance_by_pga_g", "PGA bin", "g")
    lines += ["", *_fragility(rep), throughput_text(rep.get("throughput")), f"plots and tables: {rep['plots']}"]
    return "\n".join(lines)
