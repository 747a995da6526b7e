"""The harness of `vbi-jax bench`: the paper's case timed on this machine. `run_bench` gathers every figure
(the measures in one process from `_bench_case`; campaign throughput on the campaign's worker pool, here)
in one JSON-ready dict; `format_table` prints it."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ..campaign import default_batch, default_mode, default_workers, order_for_sharing, prepare, run_worker_chunk
from ..campaign import worker_pool
from ..coupled import default_time_step
from ._bench_case import (
    batch_memory,
    default_paper_system,
    dgemm_gflops,
    field_flops,
    field_time,
    kvaerno5,
    minimum_flops,
    paper_campaign,
    paper_motion,
    paper_system,
    peak_gflops,
    scipy_bdf,
    single_run,
    throughput,
    worker_single_run,
)


def _chunks_in_turn(chunks, *args) -> tuple[list, list]:
    """`chunks` (row slices) run one after the other in this (worker) process as `run_campaign` runs each
    (`run_worker_chunk` with `args`): (their results tables, the seconds each took)."""
    frames, seconds = [], []
    for rows in chunks:
        tic = time.perf_counter()
        frames.append(run_worker_chunk(rows, *args))
        seconds.append(time.perf_counter() - tic)
    return frames, seconds


def balanced_shares(n_chunks: int, workers: int) -> list[list[int]]:
    """The chunk indices each worker runs, one after the other: chunk j with chunk n_chunks - 1 - j, the
    pairs dealt round the workers.

    For chunks sampled at evenly spaced places of a campaign sorted by arrival (a chunk's cost falls about
    linearly with its place: the later the arrival, the shorter the run after it), every worker gets the same
    work, as in a long campaign whose many chunks keep every worker busy.

    **Arguments:**

    - `n_chunks`: chunks, numbered in the campaign's order.
    - `workers`: worker processes.

    **Returns:**

    One list of chunk indices per worker (fewer lists where there are fewer pairs than workers).
    """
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
    """Scenarios per minute of `n` scenarios of the paper's case (`paper_campaign`) run as the campaign runs
    them on `workers` processes of `pool` (`vbi_jax.campaign.worker_pool`).

    **Arguments:**

    - `pool`, `workers`: the worker pool and its processes.
    - `batch`: scenarios per chunk.
    - `n`: scenarios.
    - `timing`: a timing campaign (`paper_campaign`).
    - `share`: the earthquake-free run shared (prefix sharing).
    - `warm`: one chunk per worker first (compilation), outside the timing.
    - `mode`: the chunks' execution mode (`vbi_jax.campaign.run_chunk`: `"sequential"`, the exact path one
      scenario after the other, or `"shared"`, shared-schedule batches).
    - `of`: the `n` scenarios are the chunks at evenly spaced places of a campaign of `of` scenarios, sorted
      by arrival as the campaign stores them (each chunk's arrivals lie close together, as in a large
      campaign, and the chunks' mean cost is the campaign's), or those of its chunks numbered `picks`.
    - `picks`: the chunks of the campaign of `of` scenarios run.
    - `balanced`: each worker runs its `balanced_shares` of the chunks one after the other (a timing
      campaign's chunks differ in cost); otherwise each chunk is a task of the pool.
    - `rows`: only the first that many rows of each chunk (padded to `batch`: the padding takes no step).

    **Returns:**

    A dict: the arguments (`workers`, `batch`, `n_scenarios`, `of_campaign`, `picks`, `timing_campaign`,
    `prefix_sharing`, `mode`, `balanced`), `wall_s`, `scenarios_per_minute`, `chunk_s` (each chunk's
    seconds in its worker) and `frames` (the chunks' results tables).
    """
    cfg, scen = paper_campaign(of or n, timing)
    scen = order_for_sharing(scen)
    if of:
        k, m = of // batch, n // batch
        picks = picks if picks is not None else [int((j + 0.5) * k / m) for j in range(m)]
        scen = pd.concat([scen.iloc[p * batch : (p + 1) * batch] for p in picks], ignore_index=True)
    inputs = prepare(cfg, scen)
    args = (cfg, inputs.dt, inputs.n_steps, 1e-5, batch, inputs.en14363_size, mode, share)
    if warm:  # a quarter chunk of the same compiled shape (the smallest that a chunk runs shared)
        for f in [pool.submit(run_worker_chunk, scen.iloc[: max(batch // 4, 2)], *args) for _ in range(workers)]:
            f.result()
        if mode == "shared":  # and the exact program of the same shape that rows run again on
            ex = args[:6] + ("sequential", share)
            for f in [pool.submit(run_worker_chunk, scen.iloc[:2], *ex) for _ in range(workers)]:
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


def campaign_figures(pool, workers: int, quick: bool, batches, progress) -> dict:
    """The campaign figures of `run_bench` on a CPU's worker pool (the keys of `run_bench` from `throughput`
    to `full_passage_default_mode_scenarios_per_minute`).

    **Arguments:**

    - `pool`, `workers`: the worker pool (`vbi_jax.campaign.worker_pool`) and its processes.
    - `quick`: the reduced run (chunks of 4, the exact path's timing chunks half as wide as the shared ones,
      4 rows of each chunk without prefix sharing, one full-passage chunk a worker).
    - `batches`: the chunk sizes of `throughput` (None: 1, 4, 8; 4 with `quick`).
    - `progress`: called with a line of text before each measure.

    **Returns:**

    The figures, keyed as in `run_bench`'s result.
    """
    out = {"throughput": []}
    for b in batches or ((4,) if quick else (1, 4, 8)):
        progress(f"throughput: {workers} workers, chunks of {b}, full-passage scenarios, no prefix sharing")
        t = campaign_throughput(pool, workers, b, 2 * workers * b, timing=False, share=False)
        t.pop("frames")
        out["throughput"].append(t)
    # shared batches in the campaign verb's default chunks for a campaign of 1024 (`default_batch`), the exact
    # path in chunks half as wide (--quick; the first halves of the shared chunks) or as wide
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
    exact = campaign_throughput(pool, workers, nb, m * nb, timing=True, share=True, of=of, picks=epicks, balanced=True)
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
    # (the shared batches' warm-up also compiles the exact program that their rows run again on)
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
    out["timing_campaign_scenarios_per_minute"] = sched["scenarios_per_minute"]
    out["timing_campaign_shared_scenarios_per_minute"] = sched["scenarios_per_minute"]
    out["timing_campaign_exact_scenarios_per_minute"] = exact["scenarios_per_minute"]
    out["shared_schedule_speedup"] = sched["scenarios_per_minute"] / exact["scenarios_per_minute"]
    # the samples differ in size: a ratio of rates
    out["prefix_speedup"] = exact["scenarios_per_minute"] / plain["scenarios_per_minute"]
    out["prefix_peak_difference"] = _peak_difference(pd.concat(exact["frames"]), pd.concat(plain["frames"]))
    out["shared_schedule_peak_error"] = _peak_difference(sf, pd.concat(exact["frames"]))
    # full passages in the campaign verb's default mode and chunks (the programs the timing campaign
    # compiled), prefixes not shared: one chunk a worker (--quick; two otherwise); the exact path on the first
    # 4 rows of each chunk for the peaks' difference
    mode = default_mode(jax.default_backend())
    nf = default_batch(mode, 1024, workers)
    n_full = workers * nf * (1 if quick else 2)
    progress(
        f"full-passage scenarios as the campaign runs them by default ({mode}, chunks of {nf}), "
        f"no prefix sharing; the exact path on 4 rows of each chunk"
    )
    full = campaign_throughput(pool, workers, nf, n_full, timing=False, share=False, mode=mode, warm=nf != ns)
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
    return out


def run_bench(quick: bool = False, batches=None, progress=print, workers: int | None = None) -> dict:
    """The whole benchmark of the paper's case (`default_paper_system`, `paper_motion`).

    On a CPU the campaign figures are measured the way `vbi-jax campaign` runs by default: `workers`
    single-threaded processes, chunks run one after the other in each; on an accelerator, vmapped batches in
    this process.

    **Arguments:**

    - `quick`: the reduced run (CPU chunks of 4, timing chunks of 16, BDF over 2 s, two memory cases, no
      scaling runs).
    - `batches`: the chunk sizes of the throughput figures (None: CPU 1, 4, 8, quick 4; accelerators 1, 8, 32,
      128, quick 1, 4).
    - `progress`: called with a line of text before each measure.
    - `workers`: worker processes on a CPU (None: `vbi_jax.campaign.default_workers()`).

    **Returns:**

    A dict (times in s, rates in scenarios per minute, memory in MiB or bytes):

    - `quick`, `device`, `n_devices`, `workers`, `xla_flags_workers`: the run and the machine;
    - `n_modes`, `n_vehicles`, `simulated_s`, `n_steps`: the case, the whole passage, its RK4 steps;
    - `compile_s_multithreaded`, `single_run_s_multithreaded`: one run in this process (`single_run`);
    - `compile_s`, `single_run_s`: the same in a single-threaded worker (how campaigns run on a CPU);
    - `field_before_after`: `after_us`, microseconds per evaluation of the production field (`field_time`);
    - `field_flops`: XLA's count of one field evaluation; `minimum_field_flops`, `minimum_flops_parts`: the
      minimum (`minimum_flops`); `evaluations_per_step`: 4 (3 RK4 stages and the step's end);
    - `achieved_gflops`, `achieved_gflops_minimum_count`: the rate of the single-threaded run by either count;
    - `peak_gflops_nominal`, `dgemm_gflops`, `fraction_of_peak`: the machine's nominal and practical peaks and
      the achieved rate's fraction of the nominal one;
    - `gflops_needed_for_2s_run`, `gflops_needed_for_100_per_minute`: the minimum count's rate for those
      targets;
    - `throughput`: full-passage scenarios at each batch (`campaign_throughput`; on accelerators `throughput`);
    - `timing_campaign`, `timing_campaign_shared`, `timing_campaign_without_prefix`: a timing campaign on the
      exact path with prefix sharing, in shared-schedule batches, and on the exact path without prefix sharing
      (`campaign_figures`);
    - `timing_campaign_scenarios_per_minute`, `timing_campaign_shared_scenarios_per_minute`: the shared
      batches' rate (the CPU default); `timing_campaign_exact_scenarios_per_minute`: the exact path's;
    - `shared_schedule_speedup`, `prefix_speedup`: the shared batches' rate over the exact path's, and the
      exact path's with prefix sharing over without;
    - `prefix_peak_difference`, `shared_schedule_peak_error`: the largest relative peak differences of the
      exact path without prefix sharing and of the shared batches from the exact path with it;
    - `full_passage_default_mode`, `full_passage_default_mode_scenarios_per_minute`: full passages in the
      campaign's default mode and chunks, with `peak_error` from the exact path;
    - `scenarios_per_minute`, `best_batch`: the best of `throughput`;
    - `production_s_per_simulated_s_whole_run`: `single_run_s` per simulated second;
    - `scipy_bdf`, `scipy_bdf_windows`: SciPy BDF (`scipy_bdf`) over 4 s (2 s quick) and at each checkpoint;
    - `speedup_vs_scipy_bdf`, `bdf_marginal_s_per_simulated_s`, `speedup_vs_scipy_bdf_marginal`: from
      `scipy_bdf`;
    - `kvaerno5`, `speedup_vs_kvaerno5`: diffrax Kvaerno5 over 0.1 s (`kvaerno5`) and its cost per simulated
      second over the production path's;
    - `memory`: `batch_memory` at batch 1 (and 8) and 500 steps or the whole passage;
    - `scaling_vehicles`, `scaling_modes`, `scaling_time` (not quick): run time against vehicles, modes (6 s
      simulated) and simulated time.
    """
    workers = default_workers() if workers is None else int(workers)
    out = {
        "quick": bool(quick),
        "device": jax.devices()[0].device_kind,
        "n_devices": jax.device_count(),
        "workers": workers,
        "xla_flags_workers": "",
    }
    system, motion = default_paper_system(), paper_motion()
    out.update({"n_modes": int(system.n_modes), "n_vehicles": int(system.n_vehicles)})
    progress("single run (paper's case), this process, XLA's default threading")
    c, r, sim = single_run(system, motion)
    out.update({"compile_s_multithreaded": c, "single_run_s_multithreaded": r, "simulated_s": sim})
    cpu = jax.default_backend() == "cpu"
    pool = worker_pool(workers) if cpu else None
    try:
        if cpu:
            progress("single run in a single-threaded worker process (how campaigns run on a CPU)")
            w = pool.submit(worker_single_run).result()
            out.update({"compile_s": w["compile_s"], "single_run_s": w["run_s"], "xla_flags_workers": w["xla_flags"]})
            progress("one evaluation of the production field (single-threaded worker)")
            out["field_before_after"] = pool.submit(field_time).result()
        else:
            out.update({"compile_s": c, "single_run_s": r})
            out["field_before_after"] = field_time(system, motion)
        dt = default_time_step(system)
        n_steps = math.ceil(sim / dt)
        flops = field_flops(system, motion)
        minimum = minimum_flops(system.n_vehicles, system.n_modes)
        r1 = out["single_run_s"]
        out.update(
            {
                "n_steps": n_steps,
                "field_flops": flops,
                "minimum_field_flops": minimum["total"],
                "minimum_flops_parts": minimum,
                "evaluations_per_step": 4,
                "achieved_gflops": 4 * n_steps * flops / r1 * 1e-9,
                "achieved_gflops_minimum_count": 4 * n_steps * minimum["total"] / r1 * 1e-9,
                "peak_gflops_nominal": peak_gflops(),
                "dgemm_gflops": dgemm_gflops(),
            }
        )
        out["fraction_of_peak"] = out["achieved_gflops"] / out["peak_gflops_nominal"]
        out["gflops_needed_for_2s_run"] = 4 * n_steps * minimum["total"] / 2.0 * 1e-9
        out["gflops_needed_for_100_per_minute"] = 4 * n_steps * minimum["total"] * 100 / 60.0 * 1e-9
        if cpu:
            out.update(campaign_figures(pool, workers, quick, batches, progress))
        else:
            out["throughput"] = []
            for b in batches or ((1, 4) if quick else (1, 8, 32, 128)):
                progress(f"throughput at batch {b} (vmapped)")
                out["throughput"].append(throughput(b))
    finally:
        if pool is not None:
            pool.shutdown()
    best = max(out["throughput"], key=lambda x: x["scenarios_per_minute"])
    out.update({"scenarios_per_minute": best["scenarios_per_minute"], "best_batch": best["batch"]})
    # one BDF run, its cost read at growing windows (its Jacobians fall in its first steps, and its steps
    # shorten once the record arrives); the production path's cost at its rate over the whole passage, run as
    # campaigns run it, which is also the rate of the Kvaerno5 ratio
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
                c, r, sim = single_run(paper_system(**k), motion, t_end=6.0)
                out[key].append({name: k[name], "run_s": r, "compile_s": c, "simulated_s": sim})
        out["scaling_time"] = []
        for te in (2.0, 6.0, float(system.passage_time())):
            c, r, sim = single_run(system, motion, t_end=te)
            out["scaling_time"].append({"simulated_s": sim, "run_s": r})
    return out


def format_table(res: dict) -> str:
    """`run_bench`'s result as lines of text.

    **Arguments:**

    - `res`: the result of `run_bench`.

    **Returns:**

    The table, one figure or group of figures a line.
    """
    files = ", ".join(Path(f).name for f in res.get("case_files", {}).values())  # `vbi-jax bench --bridge ...`
    title = f"case {files}" if files else "paper's case"
    lines = [
        f"{title}: {res['n_vehicles']} vehicles, {res['n_modes']} modes, {res['simulated_s']:.2f} s "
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
    fe = res.get("field_before_after")
    if fe:
        lines.append(f"  field: {fe['after_us']:.0f} us per evaluation")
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
    """Write `run_bench`'s result `res` to the JSON file `path`."""
    with open(path, "w") as f:
        json.dump(res, f, indent=2, default=float)
