"""Shared-schedule chunks of the paper's timing campaign at several batch sizes, single-threaded and pinned
to one core, as a campaign worker runs them: four chunks at evenly spaced places of a 512-scenario campaign
sorted by arrival (`vbi_jax._bench._paper_campaign`), each batch size compiled first on a quarter chunk;
prints each chunk's seconds, the mean seconds per scenario (the campaign's, as the chunks' cost falls about
linearly with their place) and the rows run again on the exact path (their first one compiles that program,
inside the timing).

    python benchmarks/shared_batch_size.py 16 32
"""

import os
import sys
import time

if __name__ == "__main__":
    os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from vbi_jax import _bench
    from vbi_jax.campaign import order_for_sharing, prepare
    from vbi_jax.campaign import _runner

    n = 512
    cfg, scen = _bench._paper_campaign(n, timing=True)
    scen = order_for_sharing(scen)
    inputs = prepare(cfg, scen)
    for batch in [int(x) for x in sys.argv[1:]] or [16, 32]:
        k = n // batch
        picks = [int((j + 0.5) * k / 4) for j in range(4)]
        args = (cfg, inputs.dt, inputs.n_steps, 1e-5, batch, inputs.en14363_size, "shared", True)
        tic = time.perf_counter()
        _runner._dask_chunk(scen.iloc[: batch // 4], *args)
        warm = time.perf_counter() - tic
        walls, again = [], 0
        for p in picks:
            tic = time.perf_counter()
            df = _runner._dask_chunk(scen.iloc[p * batch : (p + 1) * batch], *args)
            walls.append(time.perf_counter() - tic)
            again += int(np.nansum(df["schedule_run_again"]))
        per = sum(walls) / (4 * batch)
        print(
            f"batch {batch}: warm-up {warm:.1f} s, chunks {[round(w, 2) for w in walls]} s, {per:.3f} s per "
            f"scenario ({60 / per:.0f} a minute on one core); rows run again {again}",
            flush=True,
        )
