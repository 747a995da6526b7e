"""`vbi-jax campaign CONFIG.toml`: a vectorised Monte Carlo / grid campaign, resumable, into a Parquet dataset."""

from __future__ import annotations

import sys

from .._errors import VbiInputError
from .._json import dumps
from ._contact_option import add_contact_option


#: The two running-safety definitions side by side (the campaign's and the report's --help)
SAFETY_DEFINITIONS = (
    "Running safety, two definitions side by side (docs/safety_evaluation.md): "
    "(1) the paper's, the default of the report: derailment factor Q/P (lateral over vertical wheel force) "
    "and offload factor (P0 - P)/P0 as the instantaneous, unfiltered maxima over the run and the vehicle's 8 "
    "wheels, columns derailment_v<i>, offload_v<i>, limits 0.8 and 0.6; "
    "(2) EN 14363's Y/Q (the same ratio; the standard writes Y for the lateral and Q for the vertical force): "
    "the wheel forces low-passed at 20 Hz (4th-order Butterworth), the ratio's sliding mean over 2 m of "
    "track, its maximum, columns yq_en14363_v<i> and the train's yq_en14363_max with its vehicle, wheel, "
    "time and position (yq_en14363_vehicle, _wheel, _time_s, _position_m), limit 0.8; beside it the offload "
    "factor's 2 m sliding mean offload_sliding_mean_v<i> (our choice: EN 14363 has no running criterion for "
    "the offload), Nadal's flange-climb limit (tan g - mu)/(1 + mu tan g) of the flange angle g (70 degrees) "
    "and the friction coefficient mu (the contact's, 0.3: 1.34), column nadal_limit, and the flag "
    "flange_climb_v<i> / flange_climb when a wheel's low-passed Y/Q stays above it over more than 2 m "
    "(nadal_distance_max_m: the longest such distance). The optional [safety] section of CONFIG.toml sets "
    "window_m, cutoff_hz, filter_order, flange_climb_distance_m, flange_angle (rad) and mu."
)


def add_parser(sub):
    p = sub.add_parser(
        "campaign",
        help="run (or resume) a campaign of coupled scenarios into DIR/results/ (Parquet)",
        description="Run the scenarios of CONFIG.toml (explicit table, grid or Monte Carlo / Latin hypercube "
        "sample over record, PGA or scale, incidence, arrival time, speed, irregularity seed and model "
        "parameters) through the coupled solver in chunks of --batch scenarios (on a CPU one scenario after the "
        "other, sharing the earthquake-free run before each arrival; on accelerators vmapped and sharded over "
        "the local devices), in --workers processes (default: one per core) or on a Dask cluster with "
        "--scheduler. Each finished chunk is written atomically to "
        "DIR/results/; rerunning the same command resumes, and rerunning it with a larger [scenarios] n of a "
        "Monte Carlo sample keeps the finished scenarios and runs only the new ones (a Latin hypercube does "
        "not nest: refused). --example prints a small configuration that runs as it is.",
        epilog=SAFETY_DEFINITIONS,
    )
    p.add_argument("config", nargs="?", help="campaign configuration (TOML)")
    p.add_argument("--out", default=None, help="output folder (default: vbi_out/<campaign name>)")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        help="scenarios per chunk (default: the config's, else 32 in shared-schedule and vmapped "
        "chunks, with several workers at most half each worker's share rounded up to 8: two chunks a worker; "
        "8 on the exact path)",
    )
    p.add_argument("--scheduler", default=None, help="Dask distributed scheduler address (e.g. tcp://host:8786)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes on this machine, each with single-threaded XLA on the CPU (default: the "
        "number of cores; 1 runs in this process)",
    )
    p.add_argument(
        "--mode",
        choices=("sequential", "shared", "vmap"),
        default=None,
        help="how a chunk runs (default: the configuration's [campaign] mode, else shared on a CPU, "
        "vmap on a GPU): shared (the scenarios with the same speed, irregularity and model "
        "parameters in shared-schedule batches, the rail evaluated once for the batch at the "
        "earthquake-free run's wheel positions, peaks within about 2e-4 of the exact path; a "
        "scenario whose wheelsets stray more than 0.2 m from them, or that drifts off the "
        "constraint, and scenarios without group mates run exactly: column schedule_offset_m; its "
        "program compiles about a minute longer), sequential (the exact path, one scenario after "
        "the other: the reference) or vmap (the exact path as one vectorised batch)",
    )
    p.add_argument(
        "--no-prefix-sharing",
        action="store_true",
        help="integrate every scenario from its start (otherwise scenarios with the same speed, "
        "irregularity and model parameters continue one earthquake-free run up to their arrival: "
        "the same results, to rounding)",
    )
    p.add_argument(
        "--allow-unsafe",
        action="store_true",
        help="run speeds at which the train's steady curving on the case's curve and cant already exceeds the "
        "derailment (0.8) or offload (0.6) limit or lifts a wheel (otherwise refused before compute, naming "
        "the speed, cant deficiency, steady Q/P and offload); a warning names them ([run] allow_unsafe)",
    )
    add_contact_option(p, applies_to="the whole campaign, as [model] contact (stored with its configuration)")
    p.add_argument("--example", action="store_true", help="print a small, documented example configuration")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print a summary object at the end")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    if args.example:
        from ..campaign import EXAMPLE_CONFIG

        print(EXAMPLE_CONFIG, end="")
        return 0
    if not args.config:
        raise VbiInputError("expected CONFIG.toml (or --example)", field="config")
    # the worker processes start before this process imports the campaign's code (they import it meanwhile;
    # `run_campaign` closes them, at once where it does not use them)
    from .._pool import close_pool, default_workers, started_pool

    workers = args.workers if args.workers is not None else default_workers()
    pool = started_pool(workers) if workers > 1 and not args.scheduler else None
    try:
        # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
        from ..campaign import counted_results, load_config, run_campaign, throughput_text

        cfg = load_config(args.config)
        if args.allow_unsafe:
            cfg = cfg.updated({"run": {"allow_unsafe": True}})
        if args.contact is not None:
            cfg = cfg.updated({"model": {"contact": args.contact}})
    except BaseException:
        if pool is not None:
            close_pool(pool)
        raise
    out = args.out or f"vbi_out/{cfg.campaign.name}"
    try:
        df = run_campaign(
            cfg,
            out,
            batch=args.batch,
            scheduler=args.scheduler,
            progress=not args.no_progress,
            workers=workers,
            mode=args.mode,
            share_prefix=not args.no_prefix_sharing,
            pool=pool,
            started=getattr(args, "started", None),
        )
    except KeyboardInterrupt:
        done, total = _finished(out)
        print(
            f"\nvbi-jax campaign: interrupted after {done} of {total} scenarios; rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    _, status = counted_results(df)
    flagged = df.loc[df["status"] != 0, "status_text"].value_counts() if len(df) else {}
    summary = {
        "out": out,
        "n_scenarios": int(len(df)),
        "n_failed": status["n_failed"],
        "n_flagged": int((df["status"] != 0).sum()) if len(df) else 0,
        "n_contact_loss": status["n_contact_loss"],
        "flagged": {str(k): int(v) for k, v in dict(flagged).items()},
        "throughput": df.attrs.get("throughput"),  # None: nothing was left to compute
    }
    if args.json:
        print(dumps(summary))
    else:
        print(
            f"campaign: {len(df)} scenarios in {out}/results ({summary['n_flagged']} flagged, "
            f"{status['n_failed'] + status['n_before_earthquake']} of them left out of the statistics, "
            f"{status['n_before_earthquake']} before the earthquake); `vbi-jax report {out}` for the statistics"
        )
        for why, k in summary["flagged"].items():
            print(f"  {k} x {why}")
        if summary["throughput"]:
            print(throughput_text(summary["throughput"]))
        else:
            print("throughput: nothing left to compute (every chunk was finished)")
    if len(df) and status["n_counted"] + status["n_before_earthquake"] == 0:  # rows before the earthquake ran
        print("vbi-jax campaign: no scenario could be run (see the reasons above)", file=sys.stderr)
        return 1
    return 0


def _finished(out) -> tuple:
    """(scenarios in the finished chunks, scenarios of the campaign) under `out` ("?" where unknown)."""
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..campaign import CampaignStore

    done = total = "?"
    try:
        store = CampaignStore(out)
        total = int(len(store.scenarios))
        done = int(sum(len(store.chunk(i)) for i in store.finished()))
    except Exception:  # noqa: BLE001  (interrupted before the store was written)
        pass
    return done, total
