"""Reference path against production path on the paper's case (the reference bridge with the modes up to
30 Hz, 120 km/h, the earthquake under way), with a tolerance study of the reference path.

The reference path (adaptive Kvaerno5 under a PID controller, the dense Jacobian of the whole system at every
step) costs about 1 s per step for the 10-vehicle system (858 states) on 2 cores, so the study runs the
window in which the leading vehicle enters and crosses the first part of the deck, from `t_start` (default
-0.3 s) to `t_end` (default 0.9 s), and with the leading vehicle only (`n_vehicles=1`, 174 states): the
vehicles interact only through the deck, and the second one (25 m behind at 120 km/h) reaches it at
0.75 s, so up to 0.9 s only its first wheelset is on the deck; with `n_vehicles=10` the same study runs the
whole train (patience). Both paths start at `t_start` from the same state (the production
path's settling run on the approach), and their peaks over t >= 0 are compared; each reference tolerance
is also compared with the next tighter one (the convergence of the reference itself).

With `exact_vehicle` (default) the study also runs the reference with the exact nonlinear vehicle model
(diffrax's explicit Tsit5 at rtol = atol = `exact_tolerance`: the implicit solver would compile the exact
model's Jacobian for many minutes), and the production step with the exact vehicle, and compares the
histories at every production step: production against the exact-vehicle reference is the linearisation
and the integrator together, the exact vehicle at the production step against it the integrator alone.
The study then pins its process to one core before its first computation (its wall times are
single-core): XLA:CPU has been seen to hang on the exact-vehicle Tsit5 program on two cores.
"""

from __future__ import annotations

import os
import time
import warnings

import diffrax as dfx
import jax
import numpy as np

from .._jaxconfig import pin_to_one_cpu
from ..bridge import BridgeSpec
from ..coupled import (
    VehicleModel,
    build_coupled_system,
    default_time_step,
    history_differences,
    simulate,
    simulate_reference,
)
from ..ground import synthetic_ground_motion
from ._common import out_dir, write_json

_PEAKS = {
    "derailment_factor": lambda p: float(np.max(p.derailment)),
    "offload_factor": lambda p: float(np.max(p.offload)),
    "car1_acc_vertical_ms2": lambda p: float(p.car_acc_vertical[0]),
    "car1_acc_lateral_ms2": lambda p: float(p.car_acc_lateral[0]),
    "midspan_vertical_amplitude_mm": lambda p: 1e3 * float(p.midspan_vertical_max - p.midspan_vertical_min),
    "midspan_radial_amplitude_mm": lambda p: 1e3 * float(p.midspan_radial_max - p.midspan_radial_min),
    "deck_vertical_mm": lambda p: 1e3 * float(p.deck_vertical),
}


def _peaks(res) -> dict:
    return {k: f(res.peaks) for k, f in _PEAKS.items()}


def reference_vs_production_study(
    out="vbi_out/paths",
    *,
    n_vehicles: int = 1,
    t_start: float = -0.3,
    t_end: float = 0.9,
    t_eq: float = -1.0,
    seed: int = 0,
    tolerances=(1e-4, 1e-5),
    tolerance: float = 0.02,
    spec: BridgeSpec | None = None,
    exact_vehicle: bool = True,
    exact_tolerance: float = 1e-8,
    plot: bool = True,
) -> dict:
    """Run the production path (defaults: RK4, 5 ms) from the start of the settling run to `t_end` (s), and the
    reference path at each of `tolerances` (rtol = atol on the scaled state) from the production state at
    `t_start` (s) to `t_end`, on the paper's bridge under the synthetic motion (`seed`, 0.1 g) arriving at
    `t_eq` (s). Writes `paths.json`; the summary holds the peaks of each path, their relative differences,
    wall times, step counts and whether every peak agrees within `tolerance` (relative); with
    `exact_vehicle`, `exact_vehicle` holds the exact-vehicle reference's peaks and each history signal's
    largest difference over its reference peak (`history_errors`), for the production path and for the
    exact vehicle at the production step."""
    del plot
    if exact_vehicle:
        _one_core_for_the_exact_reference()
    d = out_dir(out)
    system = build_coupled_system(spec, n_vehicles=n_vehicles)
    motion = synthetic_ground_motion(seed=seed).without_metadata().with_arrival(t_eq)
    t0 = time.perf_counter()
    prod = simulate(system, motion, t_end=t_end)
    jax.block_until_ready(prod.status)
    wall_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    prod = simulate(system, motion, t_end=t_end)
    jax.block_until_ready(prod.status)
    wall_prod = time.perf_counter() - t0
    # the common starting state: the production run up to t_start (on its step grid)
    dt = default_time_step(system)
    ts0 = float(system.start_time())
    n_a = int(np.ceil((t_start - ts0) / dt - 1e-9))
    t_a = ts0 + n_a * dt
    start = simulate(system, motion, t_end=t_a).final_state
    summary = {
        "n_vehicles": n_vehicles,
        "n_modes": system.n_modes,
        "window_s": [t_a, t_end],
        "t_eq_s": t_eq,
        "production": {
            "peaks": _peaks(prod),
            "wall_s": wall_prod,
            "wall_with_compile_s": wall_first,
            "status": int(prod.status),
            "dt_s": dt,
        },
        "reference": [],
    }
    ref_peaks = None
    for tol in tolerances:
        t0 = time.perf_counter()
        ref = simulate_reference(system, motion, t_end=t_end, rtol=tol, atol=tol, initial=start, t_start=t_a)
        jax.block_until_ready(ref.status)
        wall = time.perf_counter() - t0
        pk = _peaks(ref)
        entry = {
            "rtol": tol,
            "atol": tol,
            "peaks": pk,
            "wall_s": wall,
            "n_steps": int(ref.history["n_steps"]),
            "status": int(ref.status),
        }
        if ref_peaks is not None:
            entry["relative_change_vs_previous_tolerance"] = {
                k: abs(pk[k] - ref_peaks[k]) / abs(ref_peaks[k]) for k in pk
            }
        summary["reference"].append(entry)
        ref_peaks = pk
        write_json(d / "paths.json", summary)
    rel = {k: abs(summary["production"]["peaks"][k] - ref_peaks[k]) / abs(ref_peaks[k]) for k in ref_peaks}
    summary["production_vs_tightest_reference"] = rel
    summary["max_relative_difference"] = max(rel.values())
    summary["agree_within_tolerance"] = bool(max(rel.values()) <= tolerance)
    summary["tolerance"] = tolerance
    if exact_vehicle:
        summary["exact_vehicle"] = _exact_vehicle_comparison(system, motion, start, t_a, t_end, dt, exact_tolerance)
    write_json(d / "paths.json", summary)
    return summary


def _one_core_for_the_exact_reference():
    """Pin this process to one CPU before its first computation: on two or more cores XLA:CPU can leave
    the exact-vehicle Tsit5 program waiting with every thread idle; pinned, it completes. Warns where the
    process cannot be pinned."""
    if hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) > 1 and pin_to_one_cpu(0) is None:
        warnings.warn(
            "the exact-vehicle reference runs in a process on several cores, where XLA:CPU has been seen "
            "to hang on it; run the study in a fresh process (it pins itself to one core) or pass "
            "exact_vehicle=False",
            RuntimeWarning,
            stacklevel=3,
        )


def _exact_vehicle_comparison(system, motion, start, t_a, t_end, dt, tol) -> dict:
    """Production (linearised vehicle) and production-step exact-vehicle runs from `start` at `t_a`, every
    step in their history, against the exact-vehicle Tsit5 reference saved on the same steps."""
    out = {"rtol": tol, "atol": tol, "solver": "tsit5"}
    t0 = time.perf_counter()
    ref = simulate_reference(
        system,
        motion,
        t_end=t_end,
        rtol=tol,
        atol=tol,
        save_dt=dt,
        initial=start,
        t_start=t_a,
        solver=dfx.Tsit5(),
        vehicle_model=VehicleModel.EXACT,
        en14363_evaluation=None,
    )
    jax.block_until_ready(ref.status)
    out |= {
        "wall_s": time.perf_counter() - t0,
        "n_steps": int(ref.history["n_steps"]),
        "status": int(ref.status),
        "peaks": _peaks(ref),
    }
    for name, model in (
        ("production", VehicleModel.LINEARISED),
        ("exact_vehicle_at_production_step", VehicleModel.EXACT),
    ):
        run = simulate(
            system,
            motion,
            t_end=t_end,
            initial=start,
            t_start=t_a,
            save_every=1,
            vehicle_model=model,
            en14363_evaluation=None,
        )
        pk = _peaks(run)
        out[name] = {
            "status": int(run.status),
            "history_errors": history_differences(run, ref),
            "peak_relative_differences": {k: abs(pk[k] - out["peaks"][k]) / abs(out["peaks"][k]) for k in pk},
        }
    return out
