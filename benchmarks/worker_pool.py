"""Two campaign chunks of the paper's timing campaign at the same time, one per worker of a 2-worker pool,
with the workers pinned (each on a core of its own, one XLA pool thread, single-threaded OpenBLAS: the
default) or not (`--no-pin`: the workers as they were before the fix). Each pair runs twice, the first
time to load or compile the program; prints each chunk's seconds in its worker, the worker's CPUs, and
the wall time of the pair.

    python benchmarks/worker_pool.py                  # shared-schedule batches, pinned workers
    python benchmarks/worker_pool.py --no-pin         # the same, workers free
    python benchmarks/worker_pool.py --mode sequential
"""

import argparse
import os
import time

os.environ.setdefault("JAX_PLATFORMS", "cpu")

from vbi_jax.campaign import _runner  # noqa: E402


def timed(*args):
    tic = time.perf_counter()
    out = _runner._dask_chunk(*args)
    return time.perf_counter() - tic, (os.getpid(), sorted(os.sched_getaffinity(0))), out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="shared", choices=["shared", "sequential"])
    ap.add_argument("--no-pin", action="store_true", help="leave the workers unpinned, with threaded BLAS")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--chunks", type=int, nargs=2, default=(9, 22), help="which chunks of the 32 (sorted by arrival)")
    a = ap.parse_args()
    from vbi_jax import _bench
    from vbi_jax.campaign import order_for_sharing, prepare
    from vbi_jax.cli import enable_compilation_cache

    enable_compilation_cache()
    cfg, scen = _bench._paper_campaign(32 * a.batch, timing=True)
    scen = order_for_sharing(scen)
    inputs = prepare(cfg, scen)
    args = (cfg, inputs.dt, inputs.n_steps, 1e-5, a.batch, inputs.en14363_size, a.mode, True)
    with _runner.worker_pool(2, pin=not a.no_pin) as pool:
        for rnd in ("first (loads or compiles)", "second"):
            tic = time.perf_counter()
            futs = [pool.submit(timed, scen.iloc[p * a.batch : (p + 1) * a.batch], *args) for p in a.chunks]
            for p, f in zip(a.chunks, futs):
                w, (pid, cpus), _ = f.result()
                print(f"{rnd}: chunk {p}: {w:.1f} s in worker {pid} on CPUs {cpus}", flush=True)
            print(f"{rnd}: {time.perf_counter() - tic:.1f} s for the pair", flush=True)
