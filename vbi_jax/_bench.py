"""Benchmarks of the paper's case (`vbi-jax bench`, `benchmarks/run.py`): compile and run time of one
scenario, campaign throughput against batch size, the SciPy BDF counterpart and diffrax Kvaerno5 on the same
equations, scaling with vehicles, modes and simulated time, and the arithmetic rate reached. Not part of
the test suite."""

from __future__ import annotations

import json
import math
import os
import resource
import time

import jax
import jax.numpy as jnp
import numpy as np


def _paper_system(n_vehicles=10, f_max=30.0, n_modes=None):
    from .coupled import build_coupled_system

    return build_coupled_system(n_vehicles=n_vehicles, f_max=None if n_modes else f_max, n_modes=n_modes)


def _motion():
    from .ground import synthetic_ground_motion

    return synthetic_ground_motion(seed=1, duration=30.0, dt=0.005, pga_horizontal=0.1 * 9.80665).with_arrival(-1.0)


def _timed(fn):
    tic = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - tic


def single_run(system, motion, t_end=None):
    """(compile_s, run_s, simulated_s) of one production run (the first call minus the second)."""
    from .coupled import simulate

    f = lambda: simulate(system, motion, t_end=t_end).peaks.derailment  # noqa: E731
    _, first = _timed(f)
    _, second = _timed(f)
    t1 = float(system.passage_time()) if t_end is None else float(t_end)
    return max(first - second, 0.0), second, t1 - float(system.start_time())


def throughput(batch: int, n_chunks: int = 2) -> dict:
    """Scenarios per minute of the campaign runner on the paper's case at `batch` (chunks after the first,
    which compiles), and the growth of the process's peak resident memory over the chunks (MiB)."""
    import pandas as pd

    from .campaign import prepare, run_chunk

    cfg = {"campaign": {"batch": batch}, "model": {"n_vehicles": 10, "f_max": 30.0},
           "ground": {"duration_s": 30.0, "dt": 0.005}, "scenarios": {"file": "-"}}
    n = batch * n_chunks
    scen = pd.DataFrame({"scenario_id": np.arange(n), "record": "synthetic", "seed": np.arange(n),
                         "pga_g": 0.1, "arrival_time_s": np.linspace(-4.0, 6.0, n), "speed_kmh": 120.0})
    inputs = prepare(cfg, scen)
    walls, rss = [], []
    for c in range(n_chunks):
        tic = time.perf_counter()
        run_chunk(scen.iloc[c * batch:(c + 1) * batch], inputs, batch=batch)
        walls.append(time.perf_counter() - tic)
        rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    warm = walls[1:] or walls
    return {"batch": batch, "chunk_wall_s": walls, "scenarios_per_minute": 60.0 * batch / float(np.mean(warm)),
            "peak_rss_mib": rss[-1], "peak_rss_growth_mib": rss[-1] - rss[0]}


def _flat_field(system, motion):
    """The coupled vector field on a flat state, jitted, and its Jacobian (for SciPy)."""
    from .coupled._simulate import _linearisation, _vector_field

    linear = _linearisation(system)
    n, m = system.n_vehicles, system.n_modes
    sizes = [n * 38, n * 38, m, m]

    def unflat(y):
        parts = jnp.split(y, np.cumsum(sizes)[:-1])
        return (parts[0].reshape(n, 38), parts[1].reshape(n, 38), parts[2], parts[3])

    def f(t, y):
        out = _vector_field(t, unflat(y), (system, motion, linear))
        return jnp.concatenate([o.reshape(-1) for o in out])

    return jax.jit(f), jax.jit(jax.jacfwd(f, argnums=1)), linear


def scipy_bdf(system, motion, window: float, rtol: float = 1e-4) -> dict:
    """SciPy `solve_ivp(method="BDF")` over `window` s from the start of the run, the right-hand side and
    its Jacobian evaluated through NumPy (jitted JAX functions called with NumPy arrays), tolerances on the
    production path's state scales; and the production path over the same window. Cost per simulated
    second of each, and the largest difference of the final vehicle state relative to its range."""
    from scipy.integrate import solve_ivp

    from .coupled import simulate
    from .coupled._simulate import _start, _state_scales

    f, jac, linear = _flat_field(system, motion)
    y0s = _start(system, linear, None)
    y0 = np.concatenate([np.asarray(x).reshape(-1) for x in (y0s.qv, y0s.qv_dot, y0s.qb, y0s.qb_dot)])
    scale = np.concatenate([np.asarray(s).reshape(-1) for s in _state_scales(system)])
    t0 = float(system.start_time())
    fun = lambda t, y: np.asarray(f(t, y))  # noqa: E731
    jfun = lambda t, y: np.asarray(jac(t, y))  # noqa: E731
    fun(t0, y0), jfun(t0, y0)  # compile outside the timing
    tic = time.perf_counter()
    sol = solve_ivp(fun, (t0, t0 + window), y0, method="BDF", jac=jfun, rtol=rtol, atol=rtol * scale)
    bdf = time.perf_counter() - tic
    r = simulate(system, motion, t_end=t0 + window)
    jax.block_until_ready(r.final_state.qv)
    tic = time.perf_counter()
    r = simulate(system, motion, t_end=t0 + window)
    jax.block_until_ready(r.final_state.qv)
    prod = time.perf_counter() - tic
    qv_b = sol.y[: system.n_vehicles * 38, -1]
    qv_p = np.asarray(r.final_state.qv).reshape(-1)
    diff = float(np.max(np.abs(qv_b - qv_p)) / max(np.max(np.abs(qv_p)), 1e-12))
    return {"window_s": window, "bdf_s": bdf, "bdf_steps": int(sol.t.size - 1), "bdf_rhs_calls": int(sol.nfev),
            "bdf_status": int(sol.status), "production_s": prod, "bdf_s_per_simulated_s": bdf / window,
            "production_s_per_simulated_s": prod / window, "speedup_vs_scipy_bdf": bdf / prod,
            "final_state_relative_difference": diff}


def kvaerno5(system, motion, window: float) -> dict:
    """diffrax Kvaerno5 (adaptive, dense Jacobian of the whole system: `simulate_reference`) over `window`."""
    from .coupled import simulate_reference

    t0 = float(system.start_time())
    f = lambda: simulate_reference(system, motion, t_end=t0 + window, rtol=1e-4, atol=1e-4, save_dt=1e-3)  # noqa
    # one call (a step of the 10-vehicle system costs about 1 s): the time includes its compilation
    res, wall = _timed(lambda: f())
    return {"window_s": window, "kvaerno5_s_including_compile": wall,
            "kvaerno5_steps": int(res.history["n_steps"]), "kvaerno5_s_per_simulated_s": wall / window}


def field_flops(system, motion) -> float:
    """XLA's count of floating-point operations of one evaluation of the coupled field."""
    f, _, _ = _flat_field(system, motion)
    n, m = system.n_vehicles, system.n_modes
    y = jnp.zeros(2 * 38 * n + 2 * m)
    cost = f.lower(0.0, y).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost.get("flops", float("nan")))


def _peak_gflops() -> float:
    """Nominal float64 peak of this machine: cores x clock x 16 (AVX2: two 4-wide FMA units)."""
    mhz = float("nan")
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("cpu MHz"):
                mhz = float(line.split(":")[1])
                break
    except OSError:
        pass
    return os.cpu_count() * mhz * 1e-3 * 16.0


def run_bench(quick: bool = False, batches=None, progress=print) -> dict:
    """The whole benchmark (see the module docstring); `quick`: single run and throughput at batch 1 and 4 on
    the paper's case, SciPy BDF and Kvaerno5 over 0.1 s (0.5 s in the full run), no scaling runs."""
    from .coupled import default_time_step

    out = {"quick": bool(quick), "device": jax.devices()[0].device_kind, "n_devices": jax.device_count()}
    system, motion = _paper_system(), _motion()
    out.update({"n_modes": int(system.n_modes), "n_vehicles": int(system.n_vehicles)})
    progress("single run (paper's case)")
    c, r, sim = single_run(system, motion)
    out.update({"compile_s": c, "single_run_s": r, "simulated_s": sim})
    dt = default_time_step(system)
    n_steps = math.ceil(sim / dt)
    flops = field_flops(system, motion)
    out.update({"n_steps": n_steps, "field_flops": flops,
                "achieved_gflops": 3 * n_steps * flops / r * 1e-9, "peak_gflops_nominal": _peak_gflops()})
    out["fraction_of_peak"] = out["achieved_gflops"] / out["peak_gflops_nominal"]
    batches = batches or ((1, 4) if quick else (1, 8, 32, 128))
    out["throughput"] = []
    for b in batches:
        progress(f"throughput at batch {b}")
        out["throughput"].append(throughput(b))
    best = max(out["throughput"], key=lambda x: x["scenarios_per_minute"])
    out.update({"scenarios_per_minute": best["scenarios_per_minute"], "best_batch": best["batch"]})
    window = 0.1 if quick else 0.5
    progress(f"SciPy BDF over {window} s")
    out["scipy_bdf"] = scipy_bdf(system, motion, window)
    out["speedup_vs_scipy_bdf"] = out["scipy_bdf"]["speedup_vs_scipy_bdf"]
    progress(f"Kvaerno5 over {window} s")
    out["kvaerno5"] = kvaerno5(system, motion, window)
    out["speedup_vs_kvaerno5"] = (out["kvaerno5"]["kvaerno5_s_per_simulated_s"]
                                  / out["scipy_bdf"]["production_s_per_simulated_s"])
    if not quick:
        for key, name, kw in (("scaling_vehicles", "n_vehicles", ({"n_vehicles": k} for k in (1, 5, 10, 20))),
                              ("scaling_modes", "n_modes", ({"n_modes": k} for k in (10, 30, 60, 120)))):
            out[key] = []
            for k in kw:
                progress(f"scaling: {k}")
                c, r, sim = single_run(_paper_system(**k), motion, t_end=6.0)
                out[key].append({name: k[name], "run_s": r, "compile_s": c, "simulated_s": sim})
        out["scaling_time"] = []
        for te in (2.0, 6.0, float(system.passage_time())):
            c, r, sim = single_run(system, motion, t_end=te)
            out["scaling_time"].append({"simulated_s": sim, "run_s": r})
    return out


def format_table(res: dict) -> str:
    lines = [f"paper's case: {res['n_vehicles']} vehicles, {res['n_modes']} modes, {res['simulated_s']:.2f} s "
             f"simulated, {res['n_steps']} RK4 steps ({res['device']})",
             f"  single run {res['single_run_s']:.2f} s after compile {res['compile_s']:.1f} s",
             f"  field: {res['field_flops'] / 1e6:.2f} MFLOP per evaluation; {res['achieved_gflops']:.2f} GFLOP/s = "
             f"{100 * res['fraction_of_peak']:.1f} % of the nominal {res['peak_gflops_nominal']:.0f} GFLOP/s"]
    for t in res["throughput"]:
        lines.append(f"  batch {t['batch']:4d}: {t['scenarios_per_minute']:.1f} scenarios/min, peak RSS "
                     f"{t['peak_rss_mib']:.0f} MiB (+{t['peak_rss_growth_mib']:.0f})")
    b, k = res["scipy_bdf"], res["kvaerno5"]
    lines.append(f"  over {b['window_s']} s: production {b['production_s_per_simulated_s']:.2f} s/s, SciPy BDF "
                 f"{b['bdf_s_per_simulated_s']:.1f} s/s ({b['bdf_steps']} steps), Kvaerno5 "
                 f"{k['kvaerno5_s_per_simulated_s']:.1f} s/s (with its compilation); speed-up {res['speedup_vs_scipy_bdf']:.0f}x (BDF), "
                 f"{res['speedup_vs_kvaerno5']:.0f}x (Kvaerno5); final-state difference BDF vs production "
                 f"{b['final_state_relative_difference']:.1e}")
    for key, name in (("scaling_vehicles", "n_vehicles"), ("scaling_modes", "n_modes"), ("scaling_time", "simulated_s")):
        for r in res.get(key, []):
            lines.append(f"  {key}: {name} = {r[name]:g}: {r['run_s']:.2f} s")
    return "\n".join(lines)


def dump(res: dict, path) -> None:
    with open(path, "w") as f:
        json.dump(res, f, indent=2, default=float)
