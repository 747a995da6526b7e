"""`vbi-jax bench`: the paper's case timed (compile, run, throughput, SciPy BDF and Kvaerno5 side by side)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .._json import dumps
from ._contact_option import add_contact_option


def add_parser(sub):
    p = sub.add_parser(
        "bench",
        help="benchmark the paper's case: compile and run time, campaign throughput, prefix sharing, SciPy BDF",
        description="Time one scenario of the paper's case (reference bridge, modes up to 30 Hz, 10 vehicles, the "
        "whole passage, a synthetic record): compilation and run (in this process with XLA's default threading, "
        "and in a single-threaded worker process, how campaigns run on a CPU), campaign throughput with "
        "--workers processes on full-passage scenarios (the exact path; and in the campaign's default mode, "
        "shared-schedule chunks of 32, with their largest peak difference from the exact path), a timing campaign "
        "(arrival times "
        "uniform over the passage, PGAs varied; two chunks of 32 per worker (16 --quick) from a campaign of 32 "
        "chunks sorted by arrival, each worker an "
        "equal share) in shared-schedule batches "
        "(the CPU default) and on the exact path with and without the shared earthquake-free runs, "
        "with the largest peak difference between the two paths, SciPy solve_ivp BDF (right-hand side "
        "through NumPy) over 4 s (2 s --quick), its cost read at growing windows (its cost per simulated second "
        "settles), and diffrax "
        "Kvaerno5 over 0.1 s on the same equations, scaling with vehicles, modes and simulated time, and the "
        "arithmetic rate reached. --quick: chunks of 4, BDF over 2 s, no scaling (about 5-6 minutes on 2 cores). "
        "--bridge FILE and --vehicle FILE time a user's bridge and vehicle instead, --contact profile the "
        "wheel-rail contact from the wheel and rail profiles.",
    )
    p.add_argument("--quick", action="store_true", help="the reduced run (about 6 minutes)")
    p.add_argument(
        "--batches",
        default=None,
        help="comma-separated chunk sizes (CPU default 1,4,8, quick 4; accelerators 1,8,32,128)",
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: the cores)")
    p.add_argument(
        "--bridge",
        metavar="FILE.toml",
        default=None,
        help="time this bridge instead (a BridgeSpec TOML or an imported FE model's TOML)",
    )
    p.add_argument(
        "--vehicle",
        metavar="FILE.toml",
        default=None,
        help="time this vehicle instead (a TOML of VehicleParameters' fields with an optional [contact] table)",
    )
    add_contact_option(p)
    p.add_argument("--out", default="vbi_out/bench.json", help="JSON file to write (default vbi_out/bench.json)")
    p.add_argument("--json", action="store_true", help="print the JSON object on standard output")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the harness imports JAX and the solver: not at `vbi-jax --help`, which builds every verb's parser
    from ..scenario import case_from_files
    from ._bench import dump, format_table, run_bench
    from ._bench_case import CASE_ENVIRONMENT

    case = case_from_files(args.bridge, args.vehicle, contact=args.contact)  # checked before any compute
    for key, path in (("bridge", args.bridge), ("vehicle", args.vehicle)):
        if path is not None:  # this process and the worker processes it spawns
            os.environ[CASE_ENVIRONMENT[key]] = str(Path(path).resolve())
    if args.contact is not None:
        os.environ[CASE_ENVIRONMENT["contact"]] = args.contact
    batches = tuple(int(x) for x in args.batches.split(",")) if args.batches else None
    say = (lambda m: print(m, file=sys.stderr)) if args.json else print
    say(f"bench case: {case.label(10)}")
    res = run_bench(quick=args.quick, batches=batches, progress=say, workers=args.workers)
    res["case"] = case.label()
    res["case_files"] = {k: str(v) for k, v in (("bridge", args.bridge), ("vehicle", args.vehicle)) if v}
    res["contact_model"] = case.contact_model
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    dump(res, args.out)
    if args.json:
        print(dumps(res))
    else:
        print(format_table(res))
        print(f"written {args.out}")
    return 0
