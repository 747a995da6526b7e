"""`vbi-jax bench`: the paper's case timed (compile, run, throughput, SciPy BDF and Kvaerno5 side by side)."""

from __future__ import annotations

import json
import sys


def add_parser(sub):
    p = sub.add_parser(
        "bench",
        help="benchmark the paper's case: compile and run time, throughput against batch size, SciPy BDF",
        description="Time one scenario of the paper's case (reference bridge, modes up to 30 Hz, 10 vehicles, the "
        "whole passage, a synthetic record): compilation and run, campaign throughput at batch sizes 1, 8, 32, "
        "128 with the peak memory, SciPy solve_ivp BDF (right-hand side through NumPy) and diffrax Kvaerno5 on "
        "the same equations over a window (cost per simulated second), scaling with vehicles, modes and "
        "simulated time, and the arithmetic rate reached. --quick: batch sizes 1 and 4, a 0.1 s window, no "
        "scaling (under 5 minutes on 2 cores).",
    )
    p.add_argument("--quick", action="store_true", help="the reduced run (under 5 minutes)")
    p.add_argument("--batches", default=None, help="comma-separated batch sizes (default 1,8,32,128; quick 1,4)")
    p.add_argument("--out", default="vbi_out/bench.json", help="JSON file to write (default vbi_out/bench.json)")
    p.add_argument("--json", action="store_true", help="print the JSON object on standard output")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from pathlib import Path

    from .._bench import dump, format_table, run_bench

    batches = tuple(int(x) for x in args.batches.split(",")) if args.batches else None
    say = (lambda m: print(m, file=sys.stderr)) if args.json else print
    res = run_bench(quick=args.quick, batches=batches, progress=say)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    dump(res, args.out)
    if args.json:
        print(json.dumps(res, default=float))
    else:
        print(format_table(res))
        print(f"written {args.out}")
    return 0
