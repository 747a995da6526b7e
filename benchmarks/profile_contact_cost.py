"""The profile contact model's run time against the knife-edge model's, in one process, on two paths:

- `--path embankment` (default): one vehicle on the embankment of the reference curve (R = 750 m, cant 0.105,
  120 km/h, the German low-level irregularity of seed 0), 3 s in 1 ms RK4 steps (the `vbi-jax study
  embankment` run);
- `--path coupled`: the paper's no-earthquake case (`vbi-jax study no-earthquake`: 10 vehicles at 120 km/h
  over the reference bridge, effective stiffness, modes to 30 Hz, irregularity seed 0, the production path's
  5 ms RK4 steps from the settling run to the last axle off the deck), the bridge's system built once and the
  train's vehicle swapped.

S1002 wheels on 60E1 rails at 1:40 against the paper's knife edge. Each model compiled once, then the runs
interleaved, `--rounds` of each; the ratio is of the medians.

    python benchmarks/profile_contact_cost.py [--path embankment|coupled] [--rounds 3] [--duration 3.0]

On a shared 2-core CPU, `--path coupled --rounds 3`: knife edge 1.96 s, profile 2.82 s a passage (after
14 s and 25 s for the first call, compilation included), ratio 1.44.
"""

from __future__ import annotations

import argparse
import json
import time

import equinox as eqx
import jax
import numpy as np

from vbi_jax.coupled import simulate
from vbi_jax.scenario import Case
from vbi_jax.track import Track, sample_irregularity
from vbi_jax.vehicle import Train, VehicleParameters, simulate_embankment, with_profile_contact

#: the embankment run's peaks reported beside the times
EMBANKMENT_PEAKS = (
    "derailment_factor",
    "derailment_factor_en14363",
    "offload_factor",
    "car_acc_lateral",
    "min_wheel_load",
)


def embankment_runs(models: dict, duration: float):
    """A function running model `name` on the embankment: () -> (seconds, its peaks)."""
    irregularity = sample_irregularity(0, spectrum="low", n_terms=256, wavelength_min=1.0, wavelength_max=80.0)
    track = Track.curve(750.0, 0.105, irregularity=irregularity)

    def run(name):
        train = Train.make(models[name], n_vehicles=1, speed=120.0 / 3.6)
        start = time.perf_counter()
        h = simulate_embankment(train, track, duration=duration, dt=1e-3, save_every=2, heading_reference_s=0.0)
        return time.perf_counter() - start, {k: h["peaks"][k] for k in EMBANKMENT_PEAKS}

    return run


def coupled_runs(models: dict):
    """A function running model `name` through the paper's no-earthquake case: () -> (seconds, its peaks)."""
    knife = Case().coupled_system(n_vehicles=10, f_max=30.0, irregularity_seed=0)
    systems = {name: eqx.tree_at(lambda s: s.train.vehicle, knife, params) for name, params in models.items()}

    def run(name):
        start = time.perf_counter()
        res = simulate(systems[name], None, save_every=2)
        jax.block_until_ready(res.status)
        elapsed = time.perf_counter() - start
        pk = res.peaks
        peaks = {
            "derailment_factor": float(np.max(pk.derailment)),
            "offload_factor": float(np.max(pk.offload)),
            "min_wheel_load_kN": float(np.min(pk.min_wheel_load)) / 1e3,
            "car_acc_lateral": float(np.max(pk.car_acc_lateral)),
            "car_acc_vertical": float(np.max(pk.car_acc_vertical)),
            "midspan_radial_mm": 1e3 * max(abs(float(pk.midspan_radial_max)), abs(float(pk.midspan_radial_min))),
            "max_constraint_residual_m": float(pk.max_gap),
            "status": int(res.status),
        }
        return elapsed, peaks

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--path", choices=("embankment", "coupled"), default="embankment")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=3.0, help="the embankment run's duration (s)")
    args = parser.parse_args()
    start = time.perf_counter()
    profile = with_profile_contact(VehicleParameters())
    setup = time.perf_counter() - start
    models = {"knife-edge": VehicleParameters(), "profile": profile}
    run = embankment_runs(models, args.duration) if args.path == "embankment" else coupled_runs(models)
    first = {name: run(name)[0] for name in models}  # compile and run
    times = {name: [] for name in models}
    peaks = {}
    for _ in range(args.rounds):
        for name in models:
            elapsed, peaks[name] = run(name)
            times[name].append(elapsed)
    median = {name: float(np.median(t)) for name, t in times.items()}
    out = {
        "path": args.path,
        "profile_table_setup_s": setup,
        "first_call_s": first,
        "run_s_median": median,
        "run_s": times,
        "ratio_profile_to_knife_edge": median["profile"] / median["knife-edge"],
        "peaks": peaks,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
