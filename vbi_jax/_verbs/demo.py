"""`vbi-jax demo`: the main job on embedded defaults (no files needed): the coupled seismic run."""

from __future__ import annotations

import time

from .._constants import GRAVITY
from .._errors import VbiInputError
from .._json import dumps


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
        "--bridge FILE and --vehicle FILE run a user's bridge and vehicle instead.",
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
        help="the vehicle: a TOML of VehicleParameters' fields (default: the CRH380A-type set)",
    )
    p.add_argument("--conventional", action="store_true", help="also run the bridge-only analyses (0 and 0.3 Q_k)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress display (on stderr) while it works")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    # the subpackages load here, not at the top: `vbi-jax --help` imports every verb and stays JAX-free
    from ..ground import synthetic_ground_motion
    from ..metrics import SafetyLimits
    from ..scenario import MAX_PGA_G, MAX_SPEED_KMH, case_from_files
    from ..studies import coupled_seismic_study, wheel_name

    # the campaign's ranges, checked before any compute
    if args.vehicles < 1:
        raise VbiInputError(f"expected --vehicles >= 1, got {args.vehicles}", field="--vehicles")
    if not 0.0 < args.pga <= MAX_PGA_G:
        raise VbiInputError(f"expected a PGA in (0, {MAX_PGA_G:g}] g, got {args.pga:g} g", field="--pga")
    if not 0.0 < args.speed <= MAX_SPEED_KMH:
        raise VbiInputError(
            f"expected a speed in (0, {MAX_SPEED_KMH:g}] km/h, got {args.speed:g} km/h", field="--speed"
        )
    case = case_from_files(args.bridge, args.vehicle, speed_kmh=args.speed)  # checked before any compute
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
    lim = SafetyLimits()

    def worst(key):  # every limit over every vehicle (each vehicle's value its worst wheel's), naming which
        values = [float(v) for v in s[key]]
        i = max(range(len(values)), key=lambda j: values[j] if values[j] == values[j] else float("-inf"))
        return values[i], i + 1

    checks = []
    for name, key, limit, unit in (
        ("peak derailment factor Q/P", "peak_derailment_factor_per_vehicle", lim.derailment_factor, ""),
        ("peak offload factor dP/P0", "peak_offload_factor_per_vehicle", lim.offload_factor, ""),
        (
            "peak car-body acceleration, vertical",
            "peak_carbody_acc_vertical_all_ms2",
            lim.car_body_acc_vertical,
            "m/s2",
        ),
        ("peak car-body acceleration, lateral", "peak_carbody_acc_lateral_all_ms2", lim.car_body_acc_lateral, "m/s2"),
    ):
        v, veh = worst(key)
        where = f"vehicle {veh} of {len(s[key])}"
        factor = key.split("_factor")[0].replace("peak_", "") if "_factor_" in key else None
        if factor and f"peak_{factor}_factor_wheel" in s:  # the wheel, too (its vehicle is the worst one's)
            where = (
                wheel_name(s[f"peak_{factor}_factor_vehicle"], s[f"peak_{factor}_factor_wheel"])
                + f" (of {len(s[key])} vehicles)"
            )
        checks.append((f"{name}, {where}", v, float(limit), unit))
    summary = {
        "case": case.label(),
        "ground_motion": f"synthetic Clough-Penzien, seed {args.seed}, PGA {args.pga} g horizontal",
        "n_vehicles": s["n_vehicles"],
        "n_modes": s["n_modes"],
        "speed_kmh": args.speed,
        "checks": [{"metric": m, "value": v, "limit": L, "unit": u, "exceeded": bool(v > L)} for m, v, L, u in checks],
        "peak_midspan_vertical_mm": s["peak_midspan_vertical_mm"],
        "peak_midspan_radial_mm": s["peak_midspan_radial_mm"],
        "peak_deck_vertical_mm": s["peak_deck_vertical_mm"],
        "max_constraint_residual_m": s["max_constraint_residual_m"],
        "status": s["status"],
        "run_wall_time_s": s["wall_time_s"],
        "total_wall_time_s": time.perf_counter() - t0,
        "out": args.out,
    }
    if "total_amplitude_mm" in s:
        summary["total_amplitude_midspan_mm"] = s["total_amplitude_mm"]
    if args.json:
        print(dumps(summary))
    else:
        print(f"vbi-jax demo: {case.label(s['n_vehicles'])}, {s['n_modes']} modes, {summary['ground_motion']}")
        for c in summary["checks"]:
            flag = "EXCEEDED" if c["exceeded"] else "ok"
            print(f"  {c['metric']}: {c['value']:.3f} {c['unit']} (limit {c['limit']:g}) {flag}")
        for k in (
            "peak_midspan_vertical_mm",
            "peak_midspan_radial_mm",
            "peak_deck_vertical_mm",
            "max_constraint_residual_m",
            "status",
        ):
            v = summary[k]
            print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")  # meaningful digits
        print(f"  wall time: {summary['total_wall_time_s']:.1f} s (run incl. compilation {s['wall_time_s']:.1f} s)")
        print(f"  figures and tables: {args.out}")
    return 0
