"""Benchmarks of the paper's case (`vbi-jax bench`, `benchmarks/run.py`): compile and run time of one
scenario, campaign throughput against batch size, full passages as the campaign runs them by default, a
timing campaign in shared-schedule batches and on the exact path, the SciPy BDF counterpart and diffrax Kvaerno5 on the
same
equations, scaling with vehicles, modes and simulated time, and the arithmetic rate reached. Not part of
the test suite."""

from __future__ import annotations

from ._constants import GRAVITY

import json
import math
import os
import resource
import time

from . import _jaxconfig  # noqa: F401  (float64 before any array)
import jax
import jax.numpy as jnp
import numpy as np


def _paper_system(n_vehicles=10, f_max=30.0, n_modes=None):
    from .coupled import build_coupled_system

    return build_coupled_system(n_vehicles=n_vehicles, f_max=None if n_modes else f_max, n_modes=n_modes)


def _motion():
    from .ground import synthetic_ground_motion

    return synthetic_ground_motion(seed=1, duration=30.0, dt=0.005, pga_horizontal=0.1 * GRAVITY).with_arrival(-1.0)


def _timed(fn):
    tic = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - tic


def single_run(system, motion, t_end=None):
    """(compile_s, run_s, simulated_s) of one production run: run_s the fastest of three calls after the first
    (this machine's timings scatter by 10-20 % from call to call, and the first calls after a compilation
    run up to 1.6x slower), compile_s the first call minus run_s."""
    from .coupled import simulate

    f = lambda: simulate(system, motion, t_end=t_end).peaks.derailment  # noqa: E731
    _, first = _timed(f)
    second = min(_timed(f)[1] for _ in range(3))
    t1 = float(system.passage_time()) if t_end is None else float(t_end)
    return max(first - second, 0.0), second, t1 - float(system.start_time())


def throughput(batch: int, n_chunks: int = 2) -> dict:
    """Scenarios per minute of the campaign runner on the paper's case at `batch` (chunks after the first,
    which compiles), and the growth of the process's peak resident memory over the chunks (MiB)."""
    import pandas as pd

    from .campaign import prepare, run_chunk
    from .scenario import InputCache

    cfg = {
        "campaign": {"batch": batch},
        "model": {"n_vehicles": 10, "f_max": 30.0},
        "ground": {"duration_s": 30.0, "dt": 0.005},
        "scenarios": {"file": "-"},
    }
    n = batch * n_chunks
    scen = pd.DataFrame(
        {
            "scenario_id": np.arange(n),
            "record": "synthetic",
            "seed": np.arange(n),
            "pga_g": 0.1,
            "arrival_time_s": np.linspace(-4.0, 6.0, n),
            "speed_kmh": 120.0,
        }
    )
    inputs = prepare(cfg, scen)
    walls, rss = [], []
    caches = InputCache()  # as `run_campaign`: the irregularity table (2-3 s of NumPy set-up) is built once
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


def _worker_single_run() -> dict:
    """`single_run` of the paper's case in this (worker) process."""
    c, r, sim = single_run(_paper_system(), _motion())
    return {"compile_s": c, "run_s": r, "simulated_s": sim, "xla_flags": os.environ.get("XLA_FLAGS", "")}


def field_before_after(system=None, motion=None, n_loop: int = 200, rounds: int = 5, calls: int = 0) -> dict:
    """One evaluation of the production field (`coupled_accelerations`, the lean restructuring) against the
    field before it (`_coupled_accelerations_reference`), in this process, inside one jitted loop of `n_loop`
    evaluations each (no dispatch overhead; each input perturbed by the previous output so nothing is
    hoisted), the two interleaved in `rounds`: microseconds per evaluation (median) and their largest
    relative difference over every output. `calls` > 0: also the median of that many calls of each jitted
    field alone (`block_until_ready` after each, dispatch included), in the same rounds (`before_call_us`,
    `after_call_us`)."""
    from .coupled import initial_state, jitted_linearisation
    from .coupled._system import _coupled_accelerations_reference, coupled_accelerations

    system = _paper_system_cached() if system is None else system
    motion = _motion() if motion is None else motion
    linear = jitted_linearisation(system)
    y0 = initial_state(system, linear)
    k = jax.random.split(jax.random.PRNGKey(0), 2)
    state = _perturbed_state(y0, k)
    t = jnp.asarray(0.7)
    fns = {"before": _coupled_accelerations_reference, "after": coupled_accelerations}
    fields = {n: jax.jit(lambda st, f=f: f(system, t, st, motion, linear)) for n, f in fns.items()}
    outs = {n: jax.block_until_ready(g(state)) for n, g in fields.items()}
    la, lb = jax.tree_util.tree_leaves(outs["after"]), jax.tree_util.tree_leaves(outs["before"])
    diff = max(float(jnp.max(jnp.abs(x - y)) / jnp.maximum(jnp.max(jnp.abs(y)), 1e-300)) for x, y in zip(la, lb))

    def looped(f):
        def body(_, c):
            out = f(system, t + 1e-30 * c, jax.tree_util.tree_map(lambda a: a + 1e-30 * c, state), motion, linear)
            return c + 1e-300 * sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(out))

        return jax.jit(lambda: jax.lax.fori_loop(0, n_loop, body, jnp.asarray(0.0)))

    loops = {n: looped(f) for n, f in fns.items()}
    for g in loops.values():
        jax.block_until_ready(g())
    times = {n: [] for n in loops}
    for _ in range(rounds):
        for n, g in loops.items():
            tic = time.perf_counter()
            jax.block_until_ready(g())
            times[n].append((time.perf_counter() - tic) / n_loop)
    med = {n: 1e6 * float(np.median(v)) for n, v in times.items()}
    out = {
        "before_us": med["before"],
        "after_us": med["after"],
        "speedup": med["before"] / med["after"],
        "max_relative_difference": diff,
        "n_loop": n_loop,
    }
    if calls > 0:
        per_call = {n: [] for n in fields}
        for _ in range(rounds):
            for n, g in fields.items():
                for _ in range(max(calls // rounds, 1)):
                    tic = time.perf_counter()
                    jax.block_until_ready(g(state))
                    per_call[n].append(time.perf_counter() - tic)
        out.update({f"{n}_call_us": 1e6 * float(np.median(v)) for n, v in per_call.items()})
        out["calls"] = calls
    return out


def _perturbed_state(y0, keys):
    """`y0` perturbed off steady curving (1 mm, 1 cm/s), so that the contact laws leave their steady point."""
    from .coupled import CoupledState

    return CoupledState(
        y0.qv + 1e-3 * jax.random.normal(keys[0], y0.qv.shape),
        1e-2 * jax.random.normal(keys[1], y0.qv.shape),
        y0.qb,
        y0.qb_dot,
    )


def _worker_field_before_after() -> dict:
    return field_before_after()


def _paper_campaign(n: int, timing: bool, seed: int = 0):
    """(configuration, scenario table) of `n` scenarios of the paper's case: full-passage scenarios (arrival
    times over -4..6 s, PGA 0.1 g) or, `timing`, a timing campaign (arrival times uniform over the passage,
    PGAs lognormal about 0.1 g), one speed and irregularity sample."""
    import pandas as pd

    cfg = {
        "campaign": {"batch": 1},
        "model": {"n_vehicles": 10, "f_max": 30.0},
        "ground": {"duration_s": 30.0, "dt": 0.005},
        "scenarios": {"file": "-"},
    }
    rng = np.random.default_rng(seed)
    if timing:
        passage = float(_paper_system_cached().passage_time())
        arrival = rng.uniform(0.0, passage, n)
        pga = np.exp(np.log(0.1) + 0.5 * rng.standard_normal(n))
    else:
        arrival, pga = np.linspace(-4.0, 6.0, n), np.full(n, 0.1)
    scen = pd.DataFrame(
        {
            "scenario_id": np.arange(n),
            "record": "synthetic",
            "seed": np.arange(n),
            "pga_g": pga,
            "arrival_time_s": arrival,
            "speed_kmh": 120.0,
        }
    )
    return cfg, scen


_SYSTEM = []


def _paper_system_cached():
    if not _SYSTEM:
        _SYSTEM.append(_paper_system())
    return _SYSTEM[0]


def _chunks_in_turn(chunks, *args) -> tuple[list, list]:
    """`chunks` (row slices) run one after the other in this (worker) process as `run_campaign` runs each
    (`_dask_chunk` with `args`): (their results tables, the seconds each took)."""
    from .campaign._runner import _dask_chunk

    frames, seconds = [], []
    for rows in chunks:
        tic = time.perf_counter()
        frames.append(_dask_chunk(rows, *args))
        seconds.append(time.perf_counter() - tic)
    return frames, seconds


def balanced_shares(n_chunks: int, workers: int) -> list[list[int]]:
    """The chunk indices each worker runs, one after the other: chunk j with chunk n_chunks - 1 - j, the
    pairs dealt round the workers. For chunks sampled at evenly spaced places of a campaign sorted by arrival
    (a chunk's cost falls about linearly with its place: the later the arrival, the shorter the run after
    it), every worker gets the same work, as in a long campaign whose many chunks keep every worker busy."""
    pairs = [[j, n_chunks - 1 - j] if j != n_chunks - 1 - j else [j] for j in range((n_chunks + 1) // 2)]
    shares = [[] for _ in range(min(workers, len(pairs)))]
    for i, pr in enumerate(pairs):
        shares[i % len(shares)].extend(pr)
    return shares


def campaign_throughput(
    pool,
    workers: int,
    batch: int,
    n: int,
    timing: bool,
    share: bool,
    warm: bool = True,
    mode: str = "sequential",
    of: int | None = None,
    picks: list[int] | None = None,
    balanced: bool = False,
    rows: int | None = None,
) -> dict:
    """Scenarios per minute of `n` scenarios of the paper's case (`_paper_campaign`) run as the campaign
    runs them on `workers` processes of `pool` (`vbi_jax.campaign.worker_pool`): chunks of `batch`
    scenarios in `mode` (`vbi_jax.campaign.run_chunk`: `"sequential"`, the exact path one scenario after the
    other, or `"shared"`, shared-schedule batches), the earthquake-free run shared when `share`. `of`: the
    `n` scenarios are the chunks at evenly spaced places of a campaign of `of` scenarios (sorted by arrival
    as the campaign stores them: each chunk's arrivals lie close together, as in a large campaign, and the
    chunks' mean cost is the campaign's), or those of its chunks numbered `picks`. `balanced`: each worker
    runs its `balanced_shares` of the chunks one after the other (a timing campaign's chunks differ in
    cost: a few of them, one per worker, would time the slowest chunk); otherwise each chunk is a task of
    the pool. `rows`: only the first that many rows of each chunk (padded to `batch`: the padding takes no
    step). `warm`: one chunk per worker first (compilation), outside the timing. Returns the wall time,
    scenarios per minute, each chunk's seconds (`chunk_s`, in the worker) and the results tables (`frames`)."""
    import pandas as pd

    from .campaign import order_for_sharing, prepare
    from .campaign._runner import _dask_chunk

    cfg, scen = _paper_campaign(of or n, timing)
    scen = order_for_sharing(scen)
    if of:
        k, m = of // batch, n // batch
        picks = picks if picks is not None else [int((j + 0.5) * k / m) for j in range(m)]
        scen = pd.concat([scen.iloc[p * batch : (p + 1) * batch] for p in picks], ignore_index=True)
    inputs = prepare(cfg, scen)
    args = (cfg, inputs.dt, inputs.n_steps, 1e-5, batch, inputs.en14363_size, mode, share)
    if warm:  # a quarter chunk of the same compiled shape (the smallest that a chunk runs shared)
        for f in [pool.submit(_dask_chunk, scen.iloc[: max(batch // 4, 2)], *args) for _ in range(workers)]:
            f.result()
        if mode == "shared":  # and the exact program of the same shape that rows run again on
            ex = args[:6] + ("sequential", share)
            for f in [pool.submit(_dask_chunk, scen.iloc[:2], *ex) for _ in range(workers)]:
                f.result()
    chunks = [scen.iloc[i : i + batch].iloc[:rows] for i in range(0, len(scen), batch)]
    n = sum(len(c) for c in chunks)
    shares = balanced_shares(len(chunks), workers) if balanced else [[i] for i in range(len(chunks))]
    tic = time.perf_counter()
    futs = [pool.submit(_chunks_in_turn, [chunks[i] for i in sh], *args) for sh in shares]
    done = [f.result() for f in futs]
    wall = time.perf_counter() - tic
    frames, seconds = [None] * len(chunks), [None] * len(chunks)
    for sh, (fr, sec) in zip(shares, done):
        for i, f, t in zip(sh, fr, sec):
            frames[i], seconds[i] = f, t
    return {
        "workers": workers,
        "batch": batch,
        "n_scenarios": n,
        "of_campaign": of,
        "picks": picks,
        "timing_campaign": timing,
        "prefix_sharing": share,
        "mode": mode,
        "balanced": balanced,
        "wall_s": wall,
        "chunk_s": seconds,
        "scenarios_per_minute": 60.0 * n / wall,
        "frames": frames,
    }


def _peak_difference(a, b) -> float:
    """Largest relative difference of the peak columns of two results tables over their common scenarios."""
    cols = [c for c in a.columns if c.startswith(("derailment_v", "offload_v", "car_acc_", "midspan_", "deck_"))]
    common = np.intersect1d(a["scenario_id"], b["scenario_id"])
    if not len(common):
        raise ValueError("the two results tables have no scenario in common")
    a = a[a["scenario_id"].isin(common)].sort_values("scenario_id")[cols].to_numpy(float)
    b = b[b["scenario_id"].isin(common)].sort_values("scenario_id")[cols].to_numpy(float)
    scale = np.maximum(np.abs(b).max(axis=0), 1e-12)
    return float(np.nanmax(np.abs(a - b) / scale))


def _flat_field(system, motion):
    """The coupled vector field on a flat state, jitted, and its Jacobian (for SciPy)."""
    from .coupled import CoupledState
    from .coupled._simulate import jitted_linearisation, vector_field

    linear = jitted_linearisation(system)
    n, m = system.n_vehicles, system.n_modes
    sizes = [n * 38, n * 38, m, m]

    def unflat(y):
        parts = jnp.split(y, np.cumsum(sizes)[:-1])
        return CoupledState(parts[0].reshape(n, 38), parts[1].reshape(n, 38), parts[2], parts[3])

    def f(t, y):
        out = vector_field(t, unflat(y), (system, motion, linear))
        return jnp.concatenate([o.reshape(-1) for o in jax.tree_util.tree_leaves(out)])

    return jax.jit(f), jax.jit(jax.jacfwd(f, argnums=1)), linear


#: SciPy BDF's first step (s)
BDF_FIRST_STEP_S = 1e-3


def scipy_bdf(
    system,
    motion,
    window: float,
    rtol: float = 1e-4,
    checkpoints=(0.25, 0.5, 1.0),
    production_s_per_simulated_s: float | None = None,
) -> dict:
    """SciPy `solve_ivp(method="BDF")` over `window` s from the start of the run, the right-hand side and
    its Jacobian evaluated through NumPy (jitted JAX functions called with NumPy arrays), tolerances on the
    production path's state scales, in one run whose cost is read at each of `checkpoints` (s from the
    start, and the window's end): the wall time up to its first call at or past it. The production path
    runs the same window once in this process (`production_s`; the final vehicle states compared relative
    to their range). The ratio over each window is BDF's cost there over the production path's for as much
    simulated time at `production_s_per_simulated_s` (the fixed step's cost is proportional to the
    simulated time; default this process's rate over the window); `bdf_marginal_s_per_simulated_s`: BDF's
    cost per simulated second over the window's second half, its start-up (the Jacobians of its first
    steps) left out, and `speedup_vs_scipy_bdf_marginal` its ratio."""
    from scipy.integrate import solve_ivp

    from .coupled import simulate
    from .coupled._simulate import start_state, _state_scales

    f, jac, linear = _flat_field(system, motion)
    y0s = start_state(system, linear, None)
    y0 = np.concatenate([np.asarray(x).reshape(-1) for x in (y0s.qv, y0s.qv_dot, y0s.qb, y0s.qb_dot)])
    scale = np.concatenate([np.asarray(s).reshape(-1) for s in jax.tree_util.tree_leaves(_state_scales(system))])
    t0 = float(system.start_time())
    calls = []  # (t, wall) of every right-hand side and Jacobian call

    # t as a Python float in every call: SciPy passes NumPy scalars, whose type (not weak) would compile both
    # functions again inside the timing (3-5 s each for the paper's case, which the earlier windows included)
    def fun(t, y):
        calls.append((float(t), time.perf_counter()))
        return np.asarray(f(float(t), y))

    def jfun(t, y):
        calls.append((float(t), time.perf_counter()))
        return np.asarray(jac(float(t), y))

    fun(t0, y0), jfun(t0, y0)  # compile outside the timing
    calls.clear()
    start = time.perf_counter()
    # BDF's own first step, chosen from a field that vanishes at steady curving (|f| ~ 1e-13), once set it
    # on a path whose Newton iterations collapsed the step to 1e-14 s after 2 ms (a round-off change of the
    # linearisation was enough); from 1 ms it runs the windows in the same number of steps as before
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
    qv_b = sol.y[: system.n_vehicles * 38, -1]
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
    """diffrax Kvaerno5 (adaptive, dense Jacobian of the whole system: `simulate_reference`) over `window`."""
    from .coupled import simulate_reference

    t0 = float(system.start_time())
    f = lambda: simulate_reference(system, motion, t_end=t0 + window, rtol=1e-4, atol=1e-4, save_dt=1e-3)  # noqa
    # one call (a step of the 10-vehicle system costs about 1 s): the time includes its compilation
    res, wall = _timed(lambda: f())
    return {
        "window_s": window,
        "kvaerno5_s_including_compile": wall,
        "kvaerno5_steps": int(res.history["n_steps"]),
        "kvaerno5_s_per_simulated_s": wall / window,
    }


def field_flops(system, motion) -> float:
    """XLA's count of floating-point operations of one evaluation of the coupled field."""
    f, _, _ = _flat_field(system, motion)
    n, m = system.n_vehicles, system.n_modes
    y = jnp.zeros(2 * 38 * n + 2 * m)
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


def _peak_gflops() -> float:
    """Nominal float64 peak of this machine: cores x clock x flops per cycle (`_flops_per_cycle`)."""
    mhz = float(_cpuinfo("cpu MHz") or "nan")
    return os.cpu_count() * mhz * 1e-3 * _flops_per_cycle()


def _dgemm_gflops(n: int = 1500, repeat: int = 3) -> float:
    """What a large float64 matrix product reaches here (NumPy's BLAS, GFLOP/s): the practical peak."""
    a, b = np.random.default_rng(0).random((2, n, n))
    a @ b
    tic = time.perf_counter()
    for _ in range(repeat):
        a @ b
    return repeat * 2.0 * n**3 / (time.perf_counter() - tic) * 1e-9


def minimum_flops(n_vehicles: int, n_modes: int, n_passes: int = 2) -> dict:
    """An estimate of the floating-point operations one evaluation of the coupled field needs at minimum
    (multiply-adds counted as 2), with its parts, for `n_vehicles` 38-DOF vehicles (8 wheels each) and
    `n_modes` bridge modes; the contact solve runs `n_passes` times (the creep forces depend on the normal
    force). What any method on these equations must do: the rail's modal vectors under every wheel
    (Y, N, T from a degree-5 polynomial per element, and the projections of Y, N and their two arc-length
    derivatives on q_B and q_B'), the Schur complement G = blockdiag(W^T M^-1 W) + W_B W_B^T (symmetric),
    its Cholesky factorisation, per pass the two triangular solves, M^-1 times the forces, the deck's
    reactions and modal accelerations; the linear suspension forces K q + C q'; the per-wheel contact
    (about 300 flops a wheel for creepages, Hertz-Kalker-Shen-Hedrick-Elkins saturation, flange, per pass).
    Per RK4 step the production path evaluates the field 4 times (3 stages and the step's end)."""
    w, m, d = 8 * n_vehicles, n_modes, 38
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


def batch_memory(batch: int, n_steps: int, system=None, motion=None) -> dict:
    """Memory of the compiled campaign program at `batch` and `n_steps` steps (XLA's buffer assignment,
    bytes): arguments, outputs, temporaries; per scenario. Compiles without running."""
    from .campaign._runner import _linearise_batch, _run_batch, _stack
    from .coupled import default_time_step
    from .integrate import ScanRungeKutta

    system = _paper_system() if system is None else system
    motion = _motion() if motion is None else motion
    S, M = _stack([system] * batch), _stack([motion] * batch)
    L = _linearise_batch(S)
    t0 = jnp.full(batch, float(system.start_time()))
    ts = jnp.full(batch, float(system.passage_time()))
    dt = jnp.asarray(default_time_step(system))
    comp = _run_batch.lower(S, M, L, t0, ts, dt, int(n_steps), ScanRungeKutta.rk4(), jnp.asarray(1e-5)).compile()
    mem = comp.compiled.memory_analysis()
    out = {
        "batch": batch,
        "n_steps": int(n_steps),
        "argument_bytes": int(mem.argument_size_in_bytes),
        "output_bytes": int(mem.output_size_in_bytes),
        "temp_bytes": int(mem.temp_size_in_bytes),
    }
    out["per_scenario_mib"] = (out["argument_bytes"] + out["output_bytes"] + out["temp_bytes"]) / batch / 2**20
    return out


def run_bench(quick: bool = False, batches=None, progress=print, workers: int | None = None) -> dict:
    """The whole benchmark (see the module docstring). On a CPU the campaign figures are measured the way
    `vbi-jax campaign` runs by default: `workers` single-threaded processes (default: the cores), chunks run
    sequentially. `quick`: batch 4 only, timing chunks of 16, BDF over 2 s, no scaling runs (about 5-6
    minutes on 2 cores)."""
    import pandas as pd

    from .campaign import default_batch, default_mode, default_workers, worker_pool
    from .coupled import default_time_step

    workers = default_workers() if workers is None else int(workers)
    out = {
        "quick": bool(quick),
        "device": jax.devices()[0].device_kind,
        "n_devices": jax.device_count(),
        "workers": workers,
        "xla_flags_workers": "",
    }
    system, motion = _paper_system_cached(), _motion()
    out.update({"n_modes": int(system.n_modes), "n_vehicles": int(system.n_vehicles)})
    progress("single run (paper's case), this process, XLA's default threading")
    c, r, sim = single_run(system, motion)
    out.update({"compile_s_multithreaded": c, "single_run_s_multithreaded": r, "simulated_s": sim})
    cpu = jax.default_backend() == "cpu"
    pool = worker_pool(workers) if cpu else None
    try:
        if cpu:
            progress("single run in a single-threaded worker process (how campaigns run on a CPU)")
            w = pool.submit(_worker_single_run).result()
            out.update({"compile_s": w["compile_s"], "single_run_s": w["run_s"], "xla_flags_workers": w["xla_flags"]})
            progress("the field before and after the lean restructuring (single-threaded worker)")
            out["field_before_after"] = pool.submit(_worker_field_before_after).result()
        else:
            out.update({"compile_s": c, "single_run_s": r})
            out["field_before_after"] = field_before_after(system, motion)
        dt = default_time_step(system)
        n_steps = math.ceil(sim / dt)
        flops = field_flops(system, motion)
        minimum = minimum_flops(system.n_vehicles, system.n_modes)
        r1 = out["single_run_s"]
        # 4 evaluations per step: 3 RK4 stages and the one at the step's end (also the next step's first stage)
        out.update(
            {
                "n_steps": n_steps,
                "field_flops": flops,
                "minimum_field_flops": minimum["total"],
                "minimum_flops_parts": minimum,
                "evaluations_per_step": 4,
                "achieved_gflops": 4 * n_steps * flops / r1 * 1e-9,
                "achieved_gflops_minimum_count": 4 * n_steps * minimum["total"] / r1 * 1e-9,
                "peak_gflops_nominal": _peak_gflops(),
                "dgemm_gflops": _dgemm_gflops(),
            }
        )
        out["fraction_of_peak"] = out["achieved_gflops"] / out["peak_gflops_nominal"]
        out["gflops_needed_for_2s_run"] = 4 * n_steps * minimum["total"] / 2.0 * 1e-9
        out["gflops_needed_for_100_per_minute"] = 4 * n_steps * minimum["total"] * 100 / 60.0 * 1e-9
        out["throughput"] = []
        if cpu:
            batches = batches or ((4,) if quick else (1, 4, 8))
            for b in batches:
                progress(f"throughput: {workers} workers, chunks of {b}, full-passage scenarios, no prefix sharing")
                t = campaign_throughput(pool, workers, b, 2 * workers * b, timing=False, share=False)
                t.pop("frames")
                out["throughput"].append(t)
            # shared batches in the campaign verb's default chunks for a campaign of 1024 (`default_batch`: 32;
            # per scenario about 1.3x cheaper than 16 on the paper's case), the exact path in chunks of 16
            # (--quick; they are the first halves of the shared chunks) or as wide as the shared ones
            of = 1024
            ns = default_batch("shared", of, workers)
            nb = ns // 2 if quick else ns
            m = 2 * workers
            spicks = [int((j + 0.5) * (of // ns) / m) for j in range(m)]
            epicks = [p * (ns // nb) for p in spicks]
            progress(
                f"timing campaign: {workers} workers, {m} chunks from a campaign of {of} sorted by arrival "
                f"(arrival times over the passage), each worker running an equal share: the exact path with "
                f"and without prefix sharing (chunks of {nb}), and shared-schedule batches (the default; "
                f"chunks of {ns})"
            )
            # (the shared batches' warm-up also compiles the exact program that their rows run again on)
            exact = campaign_throughput(
                pool, workers, nb, m * nb, timing=True, share=True, of=of, picks=epicks, balanced=True
            )
            # without prefixes every scenario costs a whole passage: a chunk a worker, its first rows (--quick 4)
            plain = campaign_throughput(
                pool,
                workers,
                nb,
                m * nb,
                timing=True,
                share=False,
                warm=False,
                of=of,
                picks=epicks[::2],
                rows=4 if quick else None,
            )
            sched = campaign_throughput(
                pool, workers, ns, m * ns, timing=True, share=True, mode="shared", of=of, picks=spicks, balanced=True
            )
            for key, t in (
                ("timing_campaign", exact),
                ("timing_campaign_shared", sched),
                ("timing_campaign_without_prefix", plain),
            ):
                out[key] = {k: v for k, v in t.items() if k != "frames"}
            sf = pd.concat(sched["frames"])
            out["timing_campaign_shared"]["rows_run_again_exact"] = int(np.nansum(sf["schedule_run_again"]))
            out["timing_campaign_shared"]["largest_schedule_offset_m"] = float(sf["schedule_offset_m"].max())
            # as the campaign verb runs it by default on a CPU (shared-schedule batches, prefixes shared, all cores)
            out["timing_campaign_scenarios_per_minute"] = sched["scenarios_per_minute"]
            out["timing_campaign_shared_scenarios_per_minute"] = sched["scenarios_per_minute"]
            out["timing_campaign_exact_scenarios_per_minute"] = exact["scenarios_per_minute"]
            out["shared_schedule_speedup"] = sched["scenarios_per_minute"] / exact["scenarios_per_minute"]
            # time per scenario without sharing over with it (the samples differ in size: rates)
            out["prefix_speedup"] = exact["scenarios_per_minute"] / plain["scenarios_per_minute"]
            out["prefix_peak_difference"] = _peak_difference(pd.concat(exact["frames"]), pd.concat(plain["frames"]))
            out["shared_schedule_peak_error"] = _peak_difference(sf, pd.concat(exact["frames"]))
            # full-passage scenarios as the campaign verb runs them by default here (`default_mode()`: shared-
            # schedule batches in its default chunks, the programs the timing campaign compiled), prefixes not
            # shared: one chunk a worker (--quick; two otherwise), and the exact path on the first 4 rows of
            # each chunk for the peaks' difference
            nf = default_batch(default_mode(), 1024, workers)
            n_full = workers * nf * (1 if quick else 2)
            progress(
                f"full-passage scenarios as the campaign runs them by default ({default_mode()}, chunks of {nf}), "
                f"no prefix sharing; the exact path on 4 rows of each chunk"
            )
            full = campaign_throughput(
                pool, workers, nf, n_full, timing=False, share=False, mode=default_mode(), warm=nf != ns
            )
            check = campaign_throughput(
                pool,
                workers,
                4,
                4 * (n_full // nf),
                timing=False,
                share=False,
                of=n_full,
                picks=[j * (nf // 4) for j in range(n_full // nf)],
                warm=False,
            )
            ff = pd.concat(full.pop("frames"))
            full.update(
                rows_run_again_exact=int(np.nansum(ff["schedule_run_again"])),
                peak_error=_peak_difference(ff, pd.concat(check.pop("frames"))),
            )
            out["full_passage_default_mode"] = full
            out["full_passage_default_mode_scenarios_per_minute"] = full["scenarios_per_minute"]
        else:
            batches = batches or ((1, 4) if quick else (1, 8, 32, 128))
            for b in batches:
                progress(f"throughput at batch {b} (vmapped)")
                out["throughput"].append(throughput(b))
    finally:
        if pool is not None:
            pool.shutdown()
    best = max(out["throughput"], key=lambda x: x["scenarios_per_minute"])
    out.update({"scenarios_per_minute": best["scenarios_per_minute"], "best_batch": best["batch"]})
    # one BDF run, its cost read at growing windows (its Jacobians fall in its first steps, and its steps
    # shorten once the record arrives, 0.8 s into the window); the production path's cost at its rate over
    # the whole passage, run as campaigns run it (the single-threaded worker's `single_run_s`), which is also
    # the rate the Kvaerno5 ratio below uses
    window = 2.0 if quick else 4.0
    out["production_s_per_simulated_s_whole_run"] = out["single_run_s"] / out["simulated_s"]
    progress(f"SciPy BDF over {window} s (its cost read at 0.25, 0.5, 1 ... s)")
    bdf = scipy_bdf(
        system,
        motion,
        window,
        checkpoints=(0.25, 0.5, 1.0, 2.0),
        production_s_per_simulated_s=out["production_s_per_simulated_s_whole_run"],
    )
    out["scipy_bdf_windows"] = bdf.pop("windows")
    out["scipy_bdf"] = bdf
    # the ratio over the whole window, and over its second half (BDF's start-up left out: the settled ratio)
    out["speedup_vs_scipy_bdf"] = bdf["speedup_vs_scipy_bdf"]
    out["bdf_marginal_s_per_simulated_s"] = bdf["bdf_marginal_s_per_simulated_s"]
    out["speedup_vs_scipy_bdf_marginal"] = bdf["speedup_vs_scipy_bdf_marginal"]
    kw = 0.1
    progress(f"Kvaerno5 over {kw} s")
    out["kvaerno5"] = kvaerno5(system, motion, kw)
    out["speedup_vs_kvaerno5"] = (
        out["kvaerno5"]["kvaerno5_s_per_simulated_s"] / out["scipy_bdf"]["production_s_per_simulated_s"]
    )
    progress("memory of a batch against the step count")
    mem_cases = ((1, 500), (1, n_steps)) if quick else ((1, 500), (1, n_steps), (8, 500), (8, n_steps))
    out["memory"] = [batch_memory(b, k, system, motion) for b, k in mem_cases]
    if not quick:
        for key, name, kw in (
            ("scaling_vehicles", "n_vehicles", ({"n_vehicles": k} for k in (1, 5, 10, 20))),
            ("scaling_modes", "n_modes", ({"n_modes": k} for k in (10, 30, 60, 120))),
        ):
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
    lines = [
        f"paper's case: {res['n_vehicles']} vehicles, {res['n_modes']} modes, {res['simulated_s']:.2f} s "
        f"simulated, {res['n_steps']} RK4 steps ({res['device']})",
        f"  single run {res['single_run_s']:.2f} s after compile {res['compile_s']:.1f} s (single-threaded worker; "
        f"{res['single_run_s_multithreaded']:.2f} s with XLA's default threading)",
        f"  field: {res['field_flops'] / 1e6:.2f} MFLOP per evaluation; {res['achieved_gflops']:.2f} GFLOP/s = "
        f"{100 * res['fraction_of_peak']:.1f} % of the nominal {res['peak_gflops_nominal']:.0f} GFLOP/s "
        f"(large dgemm here: {res['dgemm_gflops']:.0f})",
        f"  minimum arithmetic {res['minimum_field_flops'] / 1e6:.2f} MFLOP per evaluation, 4 per step: the "
        f"targets need {res['gflops_needed_for_2s_run']:.1f} GFLOP/s (2 s run) and "
        f"{res['gflops_needed_for_100_per_minute']:.1f} GFLOP/s (100 scenarios/min) sustained",
    ]
    fb = res.get("field_before_after")
    if fb:
        lines.append(
            f"  field: {fb['before_us']:.0f} us per evaluation before the lean restructuring, "
            f"{fb['after_us']:.0f} us after ({fb['speedup']:.2f}x; equal to {fb['max_relative_difference']:.1e})"
        )
    for t in res["throughput"]:
        if "workers" in t:
            lines.append(
                f"  {t['workers']} workers, chunks of {t['batch']}: {t['scenarios_per_minute']:.1f} "
                "scenarios/min (full passages, no prefix sharing)"
            )
        else:
            lines.append(
                f"  batch {t['batch']:4d}: {t['scenarios_per_minute']:.1f} scenarios/min, peak RSS "
                f"{t['peak_rss_mib']:.0f} MiB (+{t['peak_rss_growth_mib']:.0f})"
            )
    fp = res.get("full_passage_default_mode")
    if fp:
        lines.append(
            f"  the same full passages as the campaign runs them by default ({fp['mode']}, chunks of "
            f"{fp['batch']}): {fp['scenarios_per_minute']:.1f} scenarios/min, peaks within "
            f"{fp['peak_error']:.1e} of the exact path ({fp['rows_run_again_exact']} rows run again on it)"
        )
    if "prefix_speedup" in res:
        lines.append(
            f"  timing campaign (arrivals over the passage): {res['timing_campaign_scenarios_per_minute']:.1f} "
            f"scenarios/min in shared-schedule batches (the default; {res['shared_schedule_speedup']:.2f}x the "
            f"exact path, peaks within {res['shared_schedule_peak_error']:.1e} of it); the exact path "
            f"{res['timing_campaign_exact_scenarios_per_minute']:.1f} scenarios/min with prefixes shared "
            f"({res['prefix_speedup']:.2f}x over without, peaks equal to {res['prefix_peak_difference']:.1e})"
        )
    for w in res.get("scipy_bdf_windows", []):
        lines.append(f"  SciPy BDF over {w['window_s']} s: {w['speedup_vs_scipy_bdf']:.0f}x slower than production")
    if "speedup_vs_scipy_bdf_marginal" in res:
        lines.append(
            f"  SciPy BDF over the second half of its run: {res['bdf_marginal_s_per_simulated_s']:.2f} s per "
            f"simulated s, {res['speedup_vs_scipy_bdf_marginal']:.0f}x the production path's (the settled ratio)"
        )
    b, k = res["scipy_bdf"], res["kvaerno5"]
    lines.append(
        f"  over {b['window_s']} s (BDF), {k['window_s']} s (Kvaerno5): production "
        f"{b['production_s_per_simulated_s']:.2f} s/s, SciPy BDF "
        f"{b['bdf_s_per_simulated_s']:.1f} s/s ({b['bdf_steps']} steps), Kvaerno5 "
        f"{k['kvaerno5_s_per_simulated_s']:.1f} s/s (with its compilation); speed-up "
        f"{res['speedup_vs_scipy_bdf']:.0f}x (BDF), "
        f"{res['speedup_vs_kvaerno5']:.0f}x (Kvaerno5); final-state difference BDF vs production "
        f"{b['final_state_relative_difference']:.1e}"
    )
    for mm in res.get("memory", []):
        lines.append(
            f"  memory: batch {mm['batch']:3d}, {mm['n_steps']:5d} steps: {mm['per_scenario_mib']:.2f} MiB "
            f"per scenario (temporaries {mm['temp_bytes'] / 2**20:.1f} MiB)"
        )
    for key, name in (
        ("scaling_vehicles", "n_vehicles"),
        ("scaling_modes", "n_modes"),
        ("scaling_time", "simulated_s"),
    ):
        for r in res.get(key, []):
            lines.append(f"  {key}: {name} = {r[name]:g}: {r['run_s']:.2f} s")
    return "\n".join(lines)


def dump(res: dict, path) -> None:
    with open(path, "w") as f:
        json.dump(res, f, indent=2, default=float)
