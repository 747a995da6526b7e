"""`vbi-jax demo`: the main job on embedded defaults (no files needed)."""

from __future__ import annotations

import json


def add_parser(sub):
    p = sub.add_parser(
        "demo",
        help="the main job on embedded defaults: reference bridge + synthetic ground motion",
        description="Runs on embedded defaults only (no input files): the reference bridge's modes, then the "
        "seismic analysis under the package's synthetic three-component ground motion (0.1 g horizontal), "
        "printing the key peaks and writing figures and tables to --out.",
    )
    p.add_argument("--out", default="vbi_out/demo", help="output folder (default: vbi_out/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic ground motion (default 0)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..ground import synthetic_ground_motion
    from ..studies import bridge_seismic_study, modes_study

    motion = synthetic_ground_motion(seed=args.seed)
    modes = modes_study(f"{args.out}/modes")
    seismic = bridge_seismic_study(f"{args.out}/bridge_seismic", motion=motion)
    summary = {
        "ground_motion": f"synthetic Clough-Penzien, seed {args.seed}",
        "pga_g": [float(p) / 9.80665 for p in motion.pga],
        "first_periods_effective_s": modes["periods_effective_s"][:3],
        "peak_midspan_vertical_mm": seismic["bridge_only_peak_midspan_vertical_mm"],
        "peak_midspan_radial_mm": seismic["bridge_only_peak_midspan_radial_mm"],
        "peak_midspan_vertical_mm_with_0.3Q": seismic["with_0.3Q_peak_midspan_vertical_mm"],
        "peak_midspan_radial_mm_with_0.3Q": seismic["with_0.3Q_peak_midspan_radial_mm"],
        "out": args.out,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print("vbi-jax demo: reference curved bridge (R = 750 m, 207 m), synthetic ground motion")
        for k, v in summary.items():
            print(f"  {k}: {v}")
    return 0
