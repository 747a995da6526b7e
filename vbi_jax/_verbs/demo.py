"""`vbi-jax demo`: the main job on embedded defaults (no files needed): the coupled seismic run."""

from __future__ import annotations

import time

from .._constants import GRAVITY
from .._errors import VbiInputError
from .._json import dumps
from ._contact_option import add_contact_option


def add_parser(sub):
    p = sub.add_parser(
        "demo",
        help="the main job on embedded defaults: 10 vehicles at 120 km/h on the reference bridge under "
        "synthetic ground motion",
        description="Runs on embedded defaults only (no input files): the coupled train-bridge-earthquake "
        "analysis of the reference curved bridge (effective stiffness, modes up to 30 Hz) with 10 CRH380A-type "
        "vehicles at 120 km/h, the earthquake (the package's synthetic three-component Clough-Penzien motion, "
        "0.1 g horizontal) striking as the first axle enters the deck. Prints the peaks beside the limits they "
        "are checked against and writes histories, deformed shapes and figures to --out; with --conventional "
        "also the bridge-only analyses with and without 0.3 Q_k (the damping effect of the train). "
        "--bridge FILE and --vehicle FILE run a user's bridge and vehicle instead, --contact profile the "
        "wheel-rail contact from the wheel and rail profiles.",
    )
    p.add_argument("--out", default="vbi_out/demo", help="output folder (default: vbi_out/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic ground motion (default 0)")
    p.add_argument(
        "--pga", type=float, default=0.1, help="horizontal PGA of the synthetic motion, g, in (0, 2] (default 0.1)"
    )
    p.add_argument("--vehicles", type=int, default=10, help="number of vehicles (default 10)")
    p.add_argument("--speed", type=float, default=120.0, help="train speed, km/h, in (0, 500] (default 120)")
    p.add_argument(
        "--bridge",
        metavar="FILE.toml",
        default=None,
        help="the bridge: a BridgeSpec TOML or an imported FE model's TOML (default: the reference bridge)",
    )
    p.add_argument(
        "--vehicle",
        metavar="FILE.toml",
        default=None,
        help="the vehicle: a TOML of VehicleParameters' fields with an optional [contact] table (the contact "
        "model, its profiles and geometry; docs/configuration.md) (default: the CRH380A-type set)",
    )
    add_contact_option(p)
    p.add_argument("--conventional", action="store_true", help="also run the bridge-only analyses (0 and 0.3 Q_k)")
    p.add_argument(
        "--allow-unsafe",
        action="store_true",
        help="run a speed at which the train's steady curving on the curve already exceeds the derailment "
        "(0.8) or offload (0.6) limit or lifts a wheel (otherwise refused before compute with the cant "
        "deficiency, steady Q/P and offload); a warning gives the same figures",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress display (on stderr) while it works")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackages load here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..ground import synthetic_ground_motion
    from ..scenario import MAX_PGA_G, MAX_SPEED_KMH, case_from_files, check_steady_curving
    from ..studies import coupled_seismic_study

    # the campaign's ranges, checked before any compute
    if args.vehicles < 1:
        raise VbiInputError(f"expected --vehicles >= 1, got {args.vehicles}", field="--vehicles")
    if not 0.0 < args.pga <= MAX_PGA_G:
        raise VbiInputError(f"expected a PGA in (0, {MAX_PGA_G:g}] g, got {args.pga:g} g", field="--pga")
    if not 0.0 < args.speed <= MAX_SPEED_KMH:
        raise VbiInputError(
            f"expected a speed in (0, {MAX_SPEED_KMH:g}] km/h, got {args.speed:g} km/h", field="--speed"
        )
    # checked before any compute
    case = case_from_files(args.bridge, args.vehicle, speed_kmh=args.speed, contact=args.contact)
    # the train's steady curving at the speed, before compute: a run that starts beyond a limit is refused
    check_steady_curving(
        case.bridge.spec,
        [args.speed],
        vehicle=case.vehicle_parameters(),
        allow_unsafe=args.allow_unsafe,
        field="--speed",
    )
    t0 = time.perf_counter()
    motion = synthetic_ground_motion(seed=args.seed, pga_horizontal=args.pga * GRAVITY)
    s = coupled_seismic_study(
        args.out,
        motion=motion,
        case=case,
        speed_kmh=args.speed,
        n_vehicles=args.vehicles,
        conventional=args.conventional,
        progress=not args.no_progress,
    )
    summary = demo_summary(s, args, time.perf_counter() - t0, case.label(s["n_vehicles"]))
    if args.json:
        print(dumps(summary))
    else:
        print("\n".join(demo_lines(summary)))
    return 0


#: the demo's peaks beside their limits: label, the study's summary key (the same in summary.json and in
#: the demo's JSON), the `SafetyLimits` field, unit, the key that says where (a wheel, or a vehicle)
CHECKS = (
    ("peak derailment factor Q/P", "peak_derailment_factor", "derailment_factor", "", "peak_derailment_factor_where"),
    ("peak offload factor dP/P0", "peak_offload_factor", "offload_factor", "", "peak_offload_factor_where"),
    (
        "peak car-body acceleration, vertical",
        "peak_carbody_acc_vertical_ms2",
        "car_body_acc_vertical",
        "m/s2",
        "peak_carbody_acc_vertical_vehicle",
    ),
    (
        "peak car-body acceleration, lateral",
        "peak_carbody_acc_lateral_ms2",
        "car_body_acc_lateral",
        "m/s2",
        "peak_carbody_acc_lateral_vehicle",
    ),
)

#: the bridge's peaks and the run's health: label, the study's summary key, unit, format
BRIDGE_LINES = (
    ("peak midspan vertical displacement", "peak_midspan_vertical_mm", "mm", ".3g"),
    ("peak midspan radial displacement", "peak_midspan_radial_mm", "mm", ".3g"),
    ("peak deck vertical displacement", "peak_deck_vertical_mm", "mm", ".3g"),
    ("largest wheel-rail constraint residual", "max_constraint_residual_m", "m", ".2g"),
)


def demo_summary(s: dict, args, total_wall_s: float, case_label: str) -> dict:
    """The demo's summary from the study's (`coupled_seismic_study`, what it writes to summary.json): every
    value under the study's key, each check's value the train's peak that summary.json holds.

    Arguments:
        s: the study's summary.
        args: the demo's parsed arguments (seed, pga, speed, out).
        total_wall_s: the demo's wall time (s).
        case_label: the case's line (`vbi_jax.Case.label`: the train, its speed and the bridge).

    Returns:
        The summary (a dict, as `--json` prints it)."""
    # the subpackage loads here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..metrics import SafetyLimits

    lim = SafetyLimits()
    n = s["n_vehicles"]
    checks = []
    for name, key, limit, unit, where_key in CHECKS:
        where = s.get(where_key)
        where = f"vehicle {where}" if isinstance(where, int) else str(where)
        value, bound = float(s[key]), float(getattr(lim, limit))
        checks.append(
            {
                "metric": f"{name}, {where} (of {_vehicles(n)})",
                "key": key,
                "value": value,
                "limit": bound,
                "unit": unit,
                "exceeded": bool(value > bound),
            }
        )
    summary = {
        "case": case_label,
        "ground_motion": f"synthetic Clough-Penzien, seed {args.seed}, PGA {args.pga} g horizontal",
        "n_vehicles": n,
        "n_modes": s["n_modes"],
        "speed_kmh": args.speed,
        "checks": checks,
        **{key: s[key] for _, key, _, _ in BRIDGE_LINES},
        "status": s["status"],
        "run_wall_time_s": s["wall_time_s"],
        "total_wall_time_s": total_wall_s,
        "out": args.out,
    }
    if "total_amplitude_mm" in s:
        summary["total_amplitude_midspan_mm"] = s["total_amplitude_mm"]
    return summary


def demo_lines(summary: dict) -> list[str]:
    """The demo's printed report of `demo_summary`'s summary: formatted lines, each value with its unit.

    Arguments:
        summary: `demo_summary`'s summary.

    Returns:
        The lines (str)."""
    lines = [f"vbi-jax demo: {summary['case']}, {summary['n_modes']} modes, {summary['ground_motion']}"]
    for c in summary["checks"]:
        flag = "EXCEEDED" if c["exceeded"] else "ok"
        unit = f" {c['unit']}" if c["unit"] else ""
        lines.append(f"  {c['metric']}: {c['value']:.3f}{unit} (limit {c['limit']:g}) {flag}")
    for label, key, unit, fmt in BRIDGE_LINES:
        lines.append(f"  {label}: {summary[key]:{fmt}} {unit}")
    lines.append(f"  status: {summary['status']}")
    lines.append(
        f"  wall time: {summary['total_wall_time_s']:.1f} s (run incl. compilation {summary['run_wall_time_s']:.1f} s)"
    )
    lines.append(f"  figures and tables: {summary['out']} (summary.json: the same peaks under the same keys)")
    return lines


def _vehicles(n: int) -> str:
    """The count with its noun: 1 vehicle, 10 vehicles."""
    return f"{n} vehicle" + ("" if n == 1 else "s")
