"""Derailment and offload risk against speed (80 to 300 km/h) with its gradient, and the damping and car-body
mass sensitivities, on a reduced model (1 vehicle, modes up to 15 Hz) under synthetic 0.1 g records at four
arrival times per speed. Writes speed_sweep.csv, speed_sweep_scenarios.csv and risk_vs_speed.png.

    python studies/sensitivity_speed.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import speed_sweep_study

if __name__ == "__main__":
    s = speed_sweep_study(sys.argv[1] if len(sys.argv) > 1 else "vbi_out/sensitivity")
    keep = [
        "speed_kmh",
        "mean_ks_derailment",
        "mean_d_derailment__d_speed_kmh",
        "p_smooth_derailment",
        "dp_smooth_derailment__d_speed_kmh",
        "mean_ks_offload",
        "mean_d_offload__d_speed_kmh",
        "mean_d_derailment__d_secondary_damping_scale",
        "mean_d_midspan_radial__d_car_mass_scale",
    ]
    for r in s["table"]:
        print("  ".join(f"{k}={r[k]:.4g}" for k in keep))
    print(json.dumps({k: v for k, v in s.items() if k != "table"}, default=float))
