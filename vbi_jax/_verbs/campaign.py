"""`vbi-jax campaign CONFIG.toml`: a vectorised Monte Carlo / grid campaign, resumable, into a Parquet dataset."""

from __future__ import annotations

import json


def add_parser(sub):
    p = sub.add_parser(
        "campaign",
        help="run (or resume) a campaign of coupled scenarios into DIR/results/ (Parquet)",
        description="Run the scenarios of CONFIG.toml (explicit table, grid or Monte Carlo / Latin hypercube "
        "sample over record, PGA or scale, incidence, arrival time, speed, irregularity seed and model "
        "parameters) through the coupled solver, vmapped in chunks of --batch scenarios, sharded over the local "
        "devices, or on a Dask cluster with --scheduler. Each finished chunk is written atomically to "
        "DIR/results/; rerunning the same command resumes. --example prints a small configuration that runs "
        "as it is.",
    )
    p.add_argument("config", nargs="?", help="campaign configuration (TOML)")
    p.add_argument("--out", default=None, help="output folder (default: vbi_out/<campaign name>)")
    p.add_argument("--batch", type=int, default=None, help="scenarios per chunk (default: the config's)")
    p.add_argument("--scheduler", default=None, help="Dask distributed scheduler address (e.g. tcp://host:8786)")
    p.add_argument("--example", action="store_true", help="print a small, documented example configuration")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print a summary object at the end")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from .._errors import VbiInputError
    from ..campaign import EXAMPLE_CONFIG, load_config, run_campaign

    if args.example:
        print(EXAMPLE_CONFIG, end="")
        return 0
    if not args.config:
        raise VbiInputError("expected CONFIG.toml (or --example)", field="config")
    cfg = load_config(args.config)
    out = args.out or f"vbi_out/{cfg['campaign'].get('name', 'campaign')}"
    df = run_campaign(cfg, out, batch=args.batch, scheduler=args.scheduler, progress=not args.no_progress)
    n_failed = int((df["status"] != 0).sum()) if len(df) else 0
    summary = {"out": out, "n_scenarios": int(len(df)), "n_failed": n_failed}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"campaign: {len(df)} scenarios in {out}/results ({n_failed} flagged); "
              f"`vbi-jax report {out}` for the statistics")
    return 0
