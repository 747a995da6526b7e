"""Whole campaign chunks of the paper's timing campaign, single-threaded, as a campaign worker runs them:
the exact path (prefixes shared) against shared-schedule batches at the given schedule tolerances (m), on
five chunks of `batch` scenarios at evenly spaced places of a campaign of 32 chunks sorted by arrival
(`vbi_jax._bench._paper_campaign`: arrival times uniform over the passage, PGAs lognormal about 0.1 g).
Each path runs once to compile, then once timed; prints the seconds per chunk, the rows run again on the
exact path, the largest schedule offset and the largest relative peak difference from the exact path.

    taskset -c 1 python benchmarks/shared_chunks.py 16 0.1 0.3
"""

import os
import sys
import time

if __name__ == "__main__":
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import pandas as pd

    jax.config.update("jax_enable_x64", True)
    from vbi_jax import _bench
    from vbi_jax.campaign import order_for_sharing, prepare
    from vbi_jax.campaign import _runner

    batch = int(sys.argv[1]) if len(sys.argv) > 1 else 16
    tolerances = [float(x) for x in sys.argv[2:]] or [_runner.SCHEDULE_TOLERANCE_M]
    cfg, scen = _bench._paper_campaign(32 * batch, timing=True)
    scen = order_for_sharing(scen)
    inputs = prepare(cfg, scen)
    picks = [3, 9, 16, 22, 28]

    def run(mode):
        args = (cfg, inputs.dt, inputs.n_steps, 1e-5, batch, inputs.en14363_size, mode, True)
        frames, walls = [], []
        for p in picks:
            tic = time.perf_counter()
            frames.append(_runner._dask_chunk(scen.iloc[p * batch : (p + 1) * batch], *args))
            walls.append(time.perf_counter() - tic)
        return pd.concat(frames), walls

    run("sequential")
    exact, te = run("sequential")
    print(f"exact path: {sum(te):.2f} s ({', '.join(f'{w:.2f}' for w in te)})", flush=True)
    for i, tol in enumerate(tolerances):
        _runner.SCHEDULE_TOLERANCE_M = tol
        if i == 0:
            run("shared")
        shared, ts = run("shared")
        print(
            f"shared batches, tolerance {tol} m: {sum(ts):.2f} s ({', '.join(f'{w:.2f}' for w in ts)}), "
            f"{sum(te) / sum(ts):.2f}x; rows run again exactly {int((shared.schedule_offset_m > tol).sum())} "
            f"of {len(shared)}, largest offset {shared.schedule_offset_m.max():.3f} m, largest peak difference "
            f"{_bench._peak_difference(shared, exact):.1e}",
            flush=True,
        )
