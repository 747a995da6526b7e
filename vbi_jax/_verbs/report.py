"""`vbi-jax report DIR`: exceedance statistics of a campaign, with plots."""

from __future__ import annotations

from .._json import dumps


from .campaign import SAFETY_DEFINITIONS


def add_parser(sub):
    p = sub.add_parser(
        "report",
        help="exceedance probabilities (Wilson score intervals) of the train and each vehicle, per record, speed "
        "and PGA bin, fragility with a bootstrap band, throughput and plots of a campaign",
        description="Read DIR/results/ of a campaign and print, with Wilson score intervals (--confidence, "
        "default 95 %): the train-level events first (any vehicle exceeding the running-safety limits, then "
        "each limit: Q/P 0.8, offload 0.6, the EN 14363 measures where present, car-body accelerations), the "
        "per-vehicle table (one line a vehicle; every interval in DIR/report/exceedance.csv and .json), the "
        "train's exceedance per record, per speed and per PGA bin, a lognormal fragility fit against PGA with "
        "a 5-95 % bootstrap band when there are at least 5 exceedances, 5 non-exceedances and 3 PGA levels "
        "(else why not), and the campaign's throughput from DIR/throughput.json. Plots go to DIR/report/: the "
        "exceedance table, the estimator's convergence with sample size, exceedance per record and speed and "
        "against arrival time (the timing problem), PGA and every other swept parameter, the fragility, the "
        "wall time per chunk. --metric en14363 evaluates the running safety as EN 14363 does instead of the "
        "paper's instantaneous maxima (see below). Statuses: a scenario that lost wheel-rail contact counts as "
        "exceeding every wheel-load limit (Q/P, offload, the EN 14363 measures) for each vehicle that lost it "
        "and for the train, also when the run went non-finite afterwards; scenarios that failed numerically "
        "before any loss of contact, or were not run (input problems), are left out (n_failed, with their "
        "reasons); scenarios that lost contact or exceeded a limit before the earthquake arrived are not "
        "earthquake effects: left out of every probability and counted apart (n_before_earthquake, with their "
        "speeds and vehicles); constraint drift is counted with its values and flagged.",
        epilog=SAFETY_DEFINITIONS,
    )
    p.add_argument("dir", help="campaign folder (the --out of `vbi-jax campaign`)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence level (default 0.95)")
    p.add_argument("--bins", type=int, default=8, help="bins for the arrival-time and PGA plots (default 8)")
    p.add_argument(
        "--metric",
        choices=("paper", "en14363"),
        default="paper",
        help="running-safety definition: paper (default; instantaneous Q/P and offload factor, columns "
        "derailment_v<i>, offload_v<i>) or en14363 (2 m sliding mean of the 20 Hz low-passed Y/Q, the "
        "offload factor's sliding mean and the flange-climb flag, columns yq_en14363_v<i>, "
        "offload_sliding_mean_v<i>, flange_climb_v<i>; the same limits 0.8 / 0.6)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print {interval, confidence, n_scenarios, n_failed, n_counted, n_before_earthquake, "
        "before_earthquake, n_contact_loss, n_drift, failure_reasons, status_treatment, train_event, train: "
        "[{measure, event, limit, probability, ci_low, ci_high, n, k}], exceedance: [{metric, limit, vehicle, "
        "probability, ci_low, ci_high, n, k}], exceedance_by_<column>: [...], fragility, throughput, "
        "definition}: definition the --metric used, n the scenarios a probability counts, k its exceedances",
    )
    p.add_argument(
        "--csv",
        action="store_true",
        help="also write the per-scenario table (every finished scenario's parameters, results and "
        "status, as in DIR/results/) to DIR/report/scenarios.csv, and say where (--json: key csv)",
    )
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..campaign import campaign_report

    rep = campaign_report(args.dir, confidence=args.confidence, bins=args.bins, metric=args.metric, csv=args.csv)
    if args.json:
        keep = ("metric", "limit", "vehicle", "probability", "ci_low", "ci_high", "n", "k")
        ex = [{k: r[k] for k in keep} for r in rep["exceedance"]]
        out = {k: rep[k] for k in JSON_KEYS if k in rep}
        by = {k: v for k, v in rep.items() if k.startswith("exceedance_by_")}
        extra = {"csv": rep["csv"]} if "csv" in rep else {}
        print(dumps({**out, "exceedance": ex, **by, "definition": rep["definition"], **extra}))
    else:
        print(rep["text"])
        if "csv" in rep:
            print(f"per-scenario table: {rep['csv']}")
    return 0


#: the keys of the report's dict that --json prints besides the exceedance table and the per-bin tables
JSON_KEYS = (
    "interval",
    "confidence",
    "n_scenarios",
    "n_failed",
    "n_counted",
    "n_before_earthquake",
    "before_earthquake",
    "n_contact_loss",
    "n_drift",
    "failure_reasons",
    "status_treatment",
    "train_event",
    "train",
    "fragility",
    "throughput",
)
