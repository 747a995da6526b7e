"""The paper's case (system, ground motion, campaign scenarios) and the measures of `vbi-jax bench` in one
process: a run's compile and run time, one evaluation of the vector field, XLA's and the minimum count of
its arithmetic, the throughput and compiled memory of the campaign's vmapped batches, and SciPy BDF and
diffrax Kvaerno5 on the same equations."""

from __future__ import annotations

import functools
import os
import resource
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from .._constants import GRAVITY
from ..campaign import prepare, run_chunk
from ..coupled import (
    CoupledState,
    StepGrid,
    coupled_accelerations,
    default_time_step,
    initial_state,
    jitted_linearisation,
    simulate,
    simulate_reference,
    state_scales,
)
from ..ground import synthetic_ground_motion
from ..integrate import ScanRungeKutta
from ..internal import CoupledField, production_run, start_state, vector_field
from ..scenario import InputCache, ModelConfig, model_case
from ..vehicle import N_DOF, N_WHEELS

#: SciPy BDF's first step (s): BDF's own choice, from a field that vanishes at steady curving, can let its
#: Newton iterations collapse the step
BDF_FIRST_STEP_S = 1e-3


#: `vbi-jax bench --bridge/--vehicle/--contact`: the environment variables that hold the bench case's files
#: (absolute paths) and contact model, read here and in the worker processes the bench spawns (they inherit
#: the environment)
CASE_ENVIRONMENT = {"bridge": "VBI_BENCH_BRIDGE", "vehicle": "VBI_BENCH_VEHICLE", "contact": "VBI_BENCH_CONTACT"}


def case_files() -> dict:
    """The bench case's `[model]` keys: {"bridge": path, "vehicle": path, "contact": model} as
    `CASE_ENVIRONMENT` names them (empty: the paper's case)."""
    return {k: os.environ[v] for k, v in CASE_ENVIRONMENT.items() if os.environ.get(v)}


def paper_system(n_vehicles: int = 10, f_max: float = 30.0, n_modes: int | None = None):
    """The paper's case: the reference bridge with `n_vehicles` vehicles (or the bridge, vehicle and contact
    model of `case_files`).

    **Arguments:**

    - `n_vehicles`: vehicles of the train.
    - `f_max`: the highest modal frequency kept (Hz), unless `n_modes` is given.
    - `n_modes`: the number of bridge modes kept (None: those up to `f_max`).

    **Returns:**

    The `CoupledSystem`.
    """
    case = model_case(ModelConfig(**case_files()))
    return case.coupled_system(n_vehicles=n_vehicles, f_max=None if n_modes else f_max, n_modes=n_modes)


@functools.cache
def default_paper_system():
    """`paper_system()`, built once per process."""
    return paper_system()


def paper_motion():
    """The benchmark's ground motion: a synthetic record of 30 s at 0.005 s, PGA 0.1 g, arriving at -1 s.

    **Returns:**

    The `GroundMotion`.
    """
    return synthetic_ground_motion(seed=1, duration=30.0, dt=0.005, pga_horizontal=0.1 * GRAVITY).with_arrival(-1.0)


#: the campaign of the paper's case the benchmark's configurations describe
PAPER_CAMPAIGN = {
    "model": {"n_vehicles": 10, "f_max": 30.0},
    "ground": {"duration_s": 30.0, "dt": 0.005},
    "scenarios": {"file": "-"},
}


def paper_campaign_tables() -> dict:
    """`PAPER_CAMPAIGN` with the bridge, vehicle and contact model of `case_files` in its `[model]`."""
    return {**PAPER_CAMPAIGN, "model": {**PAPER_CAMPAIGN["model"], **case_files()}}


def _scenarios(n: int, pga_g, arrival_time_s) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "scenario_id": np.arange(n),
            "record": "synthetic",
            "seed": np.arange(n),
            "pga_g": pga_g,
            "arrival_time_s": arrival_time_s,
            "speed_kmh": 120.0,
        }
    )


def throughput(batch: int, n_chunks: int = 2) -> dict:
    """Scenarios per minute of `run_chunk` in this process (vmapped batches) on full-passage scenarios of
    the paper's case.

    **Arguments:**

    - `batch`: scenarios per chunk.
    - `n_chunks`: chunks run, the first of which compiles.

    **Returns:**

    A dict: `batch`, `chunk_wall_s` (s, each chunk), `scenarios_per_minute` (the chunks after the first),
    `peak_rss_mib` (the process's peak resident memory, MiB) and `peak_rss_growth_mib` (its growth over the
    chunks).
    """
    cfg = {"campaign": {"batch": batch}, **paper_campaign_tables()}
    n = batch * n_chunks
    scen = _scenarios(n, 0.1, np.linspace(-4.0, 6.0, n))
    inputs = prepare(cfg, scen)
    walls, rss = [], []
    caches = InputCache()  # as `run_campaign`: the irregularity table is built once
    for c in range(n_chunks):
        tic = time.perf_counter()
        run_chunk(scen.iloc[c * batch : (c + 1) * batch], inputs, batch=batch, caches=caches)
        walls.append(time.perf_counter() - tic)
        rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    warm = walls[1:] or walls
    return {
        "batch": batch,
        "chunk_wall_s": walls,
        "scenarios_per_minute": 60.0 * batch / float(np.mean(warm)),
        "peak_rss_mib": rss[-1],
        "peak_rss_growth_mib": rss[-1] - rss[0],
    }


def paper_campaign(n: int, timing: bool, seed: int = 0) -> tuple[dict, pd.DataFrame]:
    """`n` scenarios of the paper's case, one speed (120 km/h) and irregularity sample.

    **Arguments:**

    - `n`: scenarios.
    - `timing`: a timing campaign (arrival times uniform over the passage, PGAs lognormal about 0.1 g);
      otherwise full-passage scenarios (arrival times over -4..6 s, PGA 0.1 g).
    - `seed`: the timing campaign's random draw.

    **Returns:**

    `(configuration, scenario table)`, for `vbi_jax.campaign.prepare`.
    """
    cfg = {"campaign": {"batch": 1}, **paper_campaign_tables()}
    rng = np.random.default_rng(seed)
    if timing:
        passage = float(default_paper_system().passage_time())
        arrival = rng.uniform(0.0, passage, n)
        pga = np.exp(np.log(0.1) + 0.5 * rng.standard_normal(n))
    else:
        arrival, pga = np.linspace(-4.0, 6.0, n), np.full(n, 0.1)
    return cfg, _scenarios(n, pga, arrival)


def _timed(fn):
    tic = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - tic


def single_run(system, motion, t_end=None) -> tuple[float, float, float]:
    """One production run (`simulate`) timed in this process.

    **Arguments:**

    - `system`, `motion`: the coupled system and its ground motion.
    - `t_end`: the run's end (s; None: the whole passage).

    **Returns:**

    `(compile_s, run_s, simulated_s)`: `run_s` the fastest of three calls after the first (timings here
    scatter from call to call, and the first calls after a compilation run slower), `compile_s` the first
    call's time less `run_s`, `simulated_s` the simulated time (s).
    """
    f = lambda: simulate(system, motion, t_end=t_end).peaks.derailment  # noqa: E731
    _, first = _timed(f)
    second = min(_timed(f)[1] for _ in range(3))
    t1 = float(system.passage_time()) if t_end is None else float(t_end)
    return max(first - second, 0.0), second, t1 - float(system.start_time())


def worker_single_run() -> dict:
    """`single_run` of the paper's case in this (worker) process, with the process's `XLA_FLAGS`."""
    c, r, sim = single_run(paper_system(), paper_motion())
    return {"compile_s": c, "run_s": r, "simulated_s": sim, "xla_flags": os.environ.get("XLA_FLAGS", "")}


def field_time(system=None, motion=None, n_loop: int = 200, rounds: int = 5) -> dict:
    """One evaluation of the production vector field (`coupled_accelerations`) timed in this process.

    The field runs inside one jitted loop of `n_loop` evaluations (no dispatch overhead; each evaluation's
    input is perturbed by the previous one's output, so that nothing is hoisted), at a state off steady
    curving (`perturbed_state`).

    **Arguments:**

    - `system`, `motion`: the coupled system and its ground motion (None: the paper's case).
    - `n_loop`: evaluations per loop.
    - `rounds`: timed runs of the loop.

    **Returns:**

    `{"after_us": microseconds per evaluation (the median over the rounds), "n_loop": n_loop}`.
    """
    system = default_paper_system() if system is None else system
    motion = paper_motion() if motion is None else motion
    linear = jitted_linearisation(system)
    y0 = initial_state(system, linear)
    state = perturbed_state(y0, jax.random.split(jax.random.PRNGKey(0), 2))
    t = jnp.asarray(0.7)

    def body(_, c):
        out = coupled_accelerations(
            system, t + 1e-30 * c, jax.tree_util.tree_map(lambda a: a + 1e-30 * c, state), motion, linear
        )
        return c + 1e-300 * sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(out))

    loop = jax.jit(lambda: jax.lax.fori_loop(0, n_loop, body, jnp.asarray(0.0)))
    jax.block_until_ready(loop())
    times = []
    for _ in range(rounds):
        tic = time.perf_counter()
        jax.block_until_ready(loop())
        times.append((time.perf_counter() - tic) / n_loop)
    return {"after_us": 1e6 * float(np.median(times)), "n_loop": n_loop}


def perturbed_state(y0, keys):
    """`y0` perturbed off steady curving (1 mm, 1 cm/s), so that the contact laws leave their steady point.

    **Arguments:**

    - `y0`: a `CoupledState`.
    - `keys`: two PRNG keys, for the vehicles' displacements and velocities.

    **Returns:**

    The perturbed `CoupledState` (the bridge's state as in `y0`).
    """
    return CoupledState(
        y0.qv + 1e-3 * jax.random.normal(keys[0], y0.qv.shape),
        1e-2 * jax.random.normal(keys[1], y0.qv.shape),
        y0.qb,
        y0.qb_dot,
    )


def _flat_field(system, motion):
    """The coupled vector field on a flat state, jitted, its Jacobian (for SciPy) and the linearisation."""
    linear = jitted_linearisation(system)
    n, m = system.n_vehicles, system.n_modes
    sizes = [n * N_DOF, n * N_DOF, m, m]

    def unflat(y):
        parts = jnp.split(y, np.cumsum(sizes)[:-1])
        return CoupledState(parts[0].reshape(n, N_DOF), parts[1].reshape(n, N_DOF), parts[2], parts[3])

    def f(t, y):
        out = vector_field(t, unflat(y), CoupledField(system, motion, linear))
        return jnp.concatenate([o.reshape(-1) for o in jax.tree_util.tree_leaves(out)])

    return jax.jit(f), jax.jit(jax.jacfwd(f, argnums=1)), linear


def scipy_bdf(
    system,
    motion,
    window: float,
    rtol: float = 1e-4,
    checkpoints=(0.25, 0.5, 1.0),
    production_s_per_simulated_s: float | None = None,
) -> dict:
    """SciPy `solve_ivp(method="BDF")` on the production path's equations against the production path.

    BDF runs `window` s from the start of the run, its right-hand side and Jacobian evaluated through NumPy
    (jitted JAX functions called with NumPy arrays), its tolerances `rtol` times the production path's state
    scales. One run's cost is read at each of `checkpoints` (s from the start) and at the window's end: the
    wall time up to BDF's first call at or past it. The production path runs the same window once in this
    process; the final vehicle states are compared relative to their range.

    **Arguments:**

    - `system`, `motion`: the coupled system and its ground motion (None: no earthquake).
    - `window`: simulated time (s).
    - `rtol`: BDF's relative tolerance.
    - `checkpoints`: where the cost is read (s).
    - `production_s_per_simulated_s`: the production path's cost per simulated second that the ratios use
      (its cost is proportional to the simulated time; None: this process's over the window).

    **Returns:**

    A dict: `bdf_s`, `bdf_steps`, `bdf_rhs_calls`, `bdf_jacobian_calls`, `bdf_status` of the whole window;
    `production_s` (this process, the window), `production_s_per_simulated_s_this_process`,
    `production_s_per_simulated_s` (the rate the ratios use); `bdf_s_per_simulated_s`; `speedup_vs_scipy_bdf`
    (BDF's cost over the production path's for as much simulated time; NaN where BDF failed),
    `speedup_vs_scipy_bdf_this_process` (over `production_s`); `bdf_marginal_s_per_simulated_s` (BDF's cost
    per simulated second over the window's second half, its start-up left out) and
    `speedup_vs_scipy_bdf_marginal` (its ratio); `final_state_relative_difference`; `windows` (per checkpoint:
    `window_s`, `bdf_s`, `bdf_steps`, `bdf_s_per_simulated_s`, `production_s_per_simulated_s`,
    `speedup_vs_scipy_bdf`).
    """
    f, jac, linear = _flat_field(system, motion)
    y0s = start_state(system, linear, None)
    y0 = np.concatenate([np.asarray(x).reshape(-1) for x in (y0s.qv, y0s.qv_dot, y0s.qb, y0s.qb_dot)])
    scale = np.concatenate([np.asarray(s).reshape(-1) for s in jax.tree_util.tree_leaves(state_scales(system))])
    t0 = float(system.start_time())
    calls = []  # (t, wall) of every right-hand side and Jacobian call

    # t as a Python float in every call: SciPy passes NumPy scalars, whose type (not weak) would compile both
    # functions again inside the timing
    def fun(t, y):
        calls.append((float(t), time.perf_counter()))
        return np.asarray(f(float(t), y))

    def jfun(t, y):
        calls.append((float(t), time.perf_counter()))
        return np.asarray(jac(float(t), y))

    fun(t0, y0), jfun(t0, y0)  # compile outside the timing
    calls.clear()
    start = time.perf_counter()
    sol = solve_ivp(
        fun, (t0, t0 + window), y0, method="BDF", jac=jfun, rtol=rtol, atol=rtol * scale, first_step=BDF_FIRST_STEP_S
    )
    bdf = time.perf_counter() - start
    r = simulate(system, motion, t_end=t0 + window)
    jax.block_until_ready(r.final_state.qv)
    tic = time.perf_counter()
    r = simulate(system, motion, t_end=t0 + window)
    jax.block_until_ready(r.final_state.qv)
    prod = time.perf_counter() - tic
    rate = prod / window if production_s_per_simulated_s is None else float(production_s_per_simulated_s)
    ok = sol.status == 0  # a failed BDF run stopped early: no ratio
    qv_b = sol.y[: system.n_vehicles * N_DOF, -1]
    qv_p = np.asarray(r.final_state.qv).reshape(-1)
    diff = float(np.max(np.abs(qv_b - qv_p)) / max(np.max(np.abs(qv_p)), 1e-12))
    t_calls = np.asarray([c[0] for c in calls]) - t0
    w_calls = np.asarray([c[1] for c in calls]) - start

    def cost(c):
        hit = np.nonzero(t_calls >= c - 1e-12)[0]
        return float(w_calls[hit[0]]) if hit.size and c < window else bdf

    def steps_to(c):
        return int(np.searchsorted(sol.t - t0, c - 1e-12))

    windows = []
    for c in sorted({float(x) for x in checkpoints if 0 < x < window} | {float(window)}):
        cs = cost(c)
        windows.append(
            {
                "window_s": c,
                "bdf_s": cs,
                "bdf_steps": steps_to(c),
                "bdf_s_per_simulated_s": cs / c,
                "production_s_per_simulated_s": rate,
                "speedup_vs_scipy_bdf": cs / (c * rate) if ok else float("nan"),
            }
        )
    half = cost(window / 2)
    marginal = (bdf - half) / (window / 2)
    return {
        "window_s": window,
        "bdf_s": bdf,
        "bdf_steps": int(sol.t.size - 1),
        "bdf_rhs_calls": int(sol.nfev),
        "bdf_jacobian_calls": int(sol.njev),
        "bdf_status": int(sol.status),
        "production_s": prod,
        "production_s_per_simulated_s_this_process": prod / window,
        "production_s_per_simulated_s": rate,
        "bdf_s_per_simulated_s": bdf / window,
        "speedup_vs_scipy_bdf": bdf / (window * rate) if ok else float("nan"),
        "speedup_vs_scipy_bdf_this_process": bdf / prod if ok else float("nan"),
        "bdf_marginal_s_per_simulated_s": marginal if ok else float("nan"),
        "speedup_vs_scipy_bdf_marginal": marginal / rate if ok else float("nan"),
        "final_state_relative_difference": diff,
        "windows": windows,
    }


def kvaerno5(system, motion, window: float) -> dict:
    """diffrax Kvaerno5 (adaptive, the dense Jacobian of the whole system: `simulate_reference`) timed over
    `window` s from the start of the run, in one call (its compilation included).

    **Arguments:**

    - `system`, `motion`: the coupled system and its ground motion.
    - `window`: simulated time (s).

    **Returns:**

    A dict: `window_s`, `kvaerno5_s_including_compile`, `kvaerno5_steps`, `kvaerno5_s_per_simulated_s`.
    """
    t0 = float(system.start_time())
    f = lambda: simulate_reference(system, motion, t_end=t0 + window, rtol=1e-4, atol=1e-4, save_dt=1e-3)  # noqa
    res, wall = _timed(lambda: f())
    return {
        "window_s": window,
        "kvaerno5_s_including_compile": wall,
        "kvaerno5_steps": int(res.history["n_steps"]),
        "kvaerno5_s_per_simulated_s": wall / window,
    }


def field_flops(system, motion) -> float:
    """XLA's count of the floating-point operations of one evaluation of the coupled field.

    **Arguments:**

    - `system`, `motion`: the coupled system and its ground motion.

    **Returns:**

    The count (NaN where XLA gives none).
    """
    f, _, _ = _flat_field(system, motion)
    n, m = system.n_vehicles, system.n_modes
    y = jnp.zeros(2 * N_DOF * n + 2 * m)
    cost = f.lower(0.0, y).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost.get("flops", float("nan")))


def _cpuinfo(prefix: str) -> str:
    """The value of the first /proc/cpuinfo line starting with `prefix` ("" where there is none)."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith(prefix):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _flops_per_cycle() -> int:
    """float64 flops per cycle and core from the CPU's vector units: 32 with AVX-512 (two 8-wide FMA units),
    16 with AVX2 and FMA, 4 otherwise."""
    words = set(_cpuinfo("flags").split())
    return 32 if "avx512f" in words else 16 if {"avx2", "fma"} <= words else 4


def peak_gflops() -> float:
    """The nominal float64 peak of this machine (GFLOP/s): cores x clock x flops per cycle."""
    mhz = float(_cpuinfo("cpu MHz") or "nan")
    return os.cpu_count() * mhz * 1e-3 * _flops_per_cycle()


def dgemm_gflops(n: int = 1500, repeat: int = 3) -> float:
    """What a large float64 matrix product (`n` x `n`, NumPy's BLAS) reaches here (GFLOP/s): the practical
    peak."""
    a, b = np.random.default_rng(0).random((2, n, n))
    a @ b
    tic = time.perf_counter()
    for _ in range(repeat):
        a @ b
    return repeat * 2.0 * n**3 / (time.perf_counter() - tic) * 1e-9


def minimum_flops(n_vehicles: int, n_modes: int, n_passes: int = 2) -> dict:
    """An estimate of the floating-point operations one evaluation of the coupled field needs at minimum.

    Multiply-adds count as 2. What any method on these equations must do: the rail's modal vectors under
    every wheel (Y, N, T from a degree-5 polynomial per element, and the projections of Y, N and their two
    arc-length derivatives on q_B and q_B'), the Schur complement G = blockdiag(W^T M^-1 W) + W_B W_B^T
    (symmetric), its Cholesky factorisation, per pass the two triangular solves, M^-1 times the forces, the
    deck's reactions and modal accelerations; the linear suspension forces K q + C q'; the per-wheel contact
    (about 300 flops a wheel for creepages, Hertz-Kalker-Shen-Hedrick-Elkins saturation, flange, per pass).

    **Arguments:**

    - `n_vehicles`: 38-DOF vehicles, 8 wheels each.
    - `n_modes`: bridge modes.
    - `n_passes`: solves of the contact (the creep forces depend on the normal force).

    **Returns:**

    The count of each part (`rail_modal_vectors`, `schur_complement`, `cholesky`, `linear_suspension`,
    `mass_inverse_forces`, `normal_force_solves`, `wheel_contact`) and their `total`.
    """
    w, m, d = N_WHEELS * n_vehicles, n_modes, N_DOF
    parts = {
        "rail_modal_vectors": 2 * w * 6 * 3 * m + 2 * w * 6 * 2 * m * 2,
        "schur_complement": w * w * m + 2 * n_vehicles * (8 * 8 * 5 + d * 8 * 5),
        "cholesky": w**3 / 3.0,
        "linear_suspension": 2 * n_vehicles * 2 * d * d,
        "mass_inverse_forces": 2 * n_vehicles * d * d + n_passes * 2 * n_vehicles * d * 20,
        "normal_force_solves": n_passes * (2 * w * w + 2 * w * m * 3 + 2 * n_vehicles * d * 8),
        "wheel_contact": n_passes * 300 * w + 200 * w,
    }
    parts["total"] = float(sum(parts.values()))
    return parts


@eqx.filter_jit
def _batch_program(systems, motions, linears, t0, t_stop, dt, n_steps, solver, drift_tolerance):
    """The campaign's batch program of the exact path: `production_run` vmapped over the scenarios."""

    def scenario_run(system, motion, linear, start, stop):
        grid = StepGrid(start, dt, n_steps)
        res = production_run(
            CoupledField(system, motion, linear), grid, solver, t_stop=stop, drift_tolerance=drift_tolerance
        )
        return (
            res.peaks,
            res.status,
            res.contact_loss_time,
            res.contact_loss_vehicle_time,
            res.contact_loss_wheel,
            res.en14363,
        )

    return jax.vmap(scenario_run)(systems, motions, linears, t0, t_stop)


def _stack(items):
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *items)


def batch_memory(batch: int, n_steps: int, system=None, motion=None) -> dict:
    """The memory of the campaign's batch program (XLA's buffer assignment), compiled without running.

    **Arguments:**

    - `batch`: scenarios of the batch (each the same `system` and `motion`).
    - `n_steps`: fixed steps of the run.
    - `system`, `motion`: the coupled system and its ground motion (None: the paper's case).

    **Returns:**

    A dict: `batch`, `n_steps`, `argument_bytes`, `output_bytes`, `temp_bytes` and their sum per scenario,
    `per_scenario_mib`.
    """
    system = paper_system() if system is None else system
    motion = paper_motion() if motion is None else motion
    S, M = _stack([system] * batch), _stack([motion] * batch)
    L = _stack([jitted_linearisation(system)] * batch)
    t0 = jnp.full(batch, float(system.start_time()))
    ts = jnp.full(batch, float(system.passage_time()))
    dt = jnp.asarray(default_time_step(system))
    lowered = _batch_program.lower(S, M, L, t0, ts, dt, int(n_steps), ScanRungeKutta.rk4(), jnp.asarray(1e-5))
    mem = lowered.compile().compiled.memory_analysis()
    out = {
        "batch": batch,
        "n_steps": int(n_steps),
        "argument_bytes": int(mem.argument_size_in_bytes),
        "output_bytes": int(mem.output_size_in_bytes),
        "temp_bytes": int(mem.temp_size_in_bytes),
    }
    out["per_scenario_mib"] = (out["argument_bytes"] + out["output_bytes"] + out["temp_bytes"]) / batch / 2**20
    return out
