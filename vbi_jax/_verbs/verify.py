"""`vbi-jax verify [CASE ...] [--alpha A] [--json]`: run the verification suite, print computed vs reference."""

from __future__ import annotations

import json
import math

from .._errors import VbiInputError


#: the built-in cases, here so that `--help` need not import the package (tested equal to the registry)
CASE_NAMES = (
    "moving-force",
    "fryba-series",
    "sprung-mass",
    "integrators",
    "frequencies",
    "large-radius",
    "dt-convergence",
    "mode-convergence",
    "coupled-static",
    "coupled-paths",
    "creepage-inclined-rail",
    "creepage-translating-rail",
    "creepage-deck-slope",
    "gravity-car-sway",
    "gravity-load-transfer",
    "coupled-fryba",
    "coupled-vehicle-mass",
)


def add_parser(sub):
    p = sub.add_parser(
        "verify",
        help="run the verification cases (known answers) and report pass/fail",
        description="Run the verification cases (closed forms, published values, conservation laws and second "
        "methods, their reference values built into the package) with the project's own solver and print, "
        "per checked quantity, the computed value, the reference value, the error and the "
        "tolerance (relative unless the reference is 0). Exit status 1 when a check fails. "
        "Cases: " + ", ".join(CASE_NAMES) + ". "
        "`vbi-jax verify moving-force --alpha A` runs the moving force at speed parameter A = c / c_cr: "
        "peak midspan deflection during the passage over the static one, against Fryba's series "
        "(31 modes).",
    )
    p.add_argument("cases", nargs="*", metavar="CASE", help="cases to run (default: all)")
    p.add_argument(
        "--alpha",
        type=float,
        default=None,
        metavar="A",
        help="speed parameter c / c_cr for the moving-force case (reference: Fryba's series)",
    )
    p.add_argument(
        "--json", action="store_true", help="print a JSON list of {case, computed, reference, tolerance, passed}"
    )
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..verify import moving_force_case, registered_cases, run_case

    if not args.cases and args.alpha is not None:
        args.cases = ["moving-force"]
    names = list(args.cases) or list(registered_cases())
    unknown = [n for n in names if n not in registered_cases()]
    if unknown:
        raise VbiInputError(f"unknown case(s) {unknown} (have {', '.join(registered_cases())})", field="CASE")
    records = []
    if args.alpha is not None:
        if names != ["moving-force"]:
            raise VbiInputError(
                "--alpha applies to the moving-force case alone: `vbi-jax verify moving-force --alpha A`",
                field="--alpha",
            )
        if not (math.isfinite(args.alpha) and args.alpha > 0):
            raise VbiInputError(f"expected A > 0, got {args.alpha}", field="--alpha")
        records = [dict_of(r, "moving-force") for r in moving_force_case([args.alpha], reference="series")]
    else:
        for n in names:
            records += [dict_of(r, n) for r in run_case(n)]
    failed = [r for r in records if not r["passed"]]
    if args.json:
        keys = ("case", "computed", "reference", "tolerance", "passed")
        print(json.dumps([{k: r[k] for k in keys} for r in records], indent=1))
    else:
        w = max(len(r["case"]) for r in records) if records else 10
        print(f"{'case':<{w}}  {'computed':>13} {'reference':>13} {'error':>10} {'tolerance':>10}  result")
        for r in records:
            kind = "rel" if r["relative"] else "abs"
            unit = "" if r["unit"] == "-" else f" {r['unit']}"
            print(
                f"{r['case']:<{w}}  {r['computed']:13.6g} {r['reference']:13.6g} {r['error']:10.2e} "
                f"{r['tolerance']:10.1e}  {'pass' if r['passed'] else 'FAIL'} ({kind}){unit}"
            )
        print(
            f"{len(records) - len(failed)} of {len(records)} checks passed"
            + (f"; failed: {', '.join(r['case'] for r in failed)}" if failed else "")
        )
    return 1 if failed else 0


def dict_of(record, group: str) -> dict:
    return {
        "case": record.case,
        "computed": float(record.computed),
        "reference": float(record.reference),
        "tolerance": float(record.tolerance),
        "passed": bool(record.passed),
        "error": float(record.error),
        "relative": bool(record.relative),
        "unit": record.unit,
        "group": group,
    }
