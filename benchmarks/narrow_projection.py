"""The rail's projection on a run's deck columns [q_B, q_B'] as matrix-vector products (the production
path since the fifth throughput session) against one narrow (rows x m) @ (m x 2) dot, on the paper's full
passage, in one process pinned to one core: both programs compiled (`jax.clear_caches()` between), then run
interleaved. Prints the wall times, the ratio of medians and the largest relative peak difference.

    python benchmarks/narrow_projection.py [repeats]
"""

import os
import sys
import time

if __name__ == "__main__":
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from vbi_jax import _jaxconfig

    _jaxconfig.pin_to_one_cpu(0)
    from vbi_jax._bench import _motion, _paper_system
    from vbi_jax.coupled import _rail, jitted_linearisation
    from vbi_jax.coupled import _simulate as S

    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    system, motion = _paper_system(), _motion()
    t0, dt = float(system.start_time()), S.default_time_step(system)
    n_steps = int(np.ceil((float(system.passage_time()) - t0) / dt - 1e-9))
    std = S.run_en14363_setup(system, dt, S.EN14363Evaluation())
    args = (
        system,
        motion,
        None,
        jnp.asarray(t0),
        jnp.asarray(dt),
        1,
        n_steps,
        S._solver("rk4"),
        jnp.asarray(1e-5),
        False,
        jitted_linearisation(system),
        jnp.asarray(jnp.inf),
        std,
    )
    static = (5, 6, 7, 9)
    dyn = [a for i, a in enumerate(args) if i not in static]
    progs, peaks, times = {}, {}, {}
    for narrow, name in ((0, "one dot"), (_rail._NARROW, "matrix-vector")):
        _rail._NARROW = narrow
        jax.clear_caches()
        progs[name] = jax.jit(lambda *a: S.production_run(*a), static_argnums=static).lower(*args).compile()
        peaks[name] = jax.block_until_ready(progs[name](*dyn)).peaks
        times[name] = []
    for _ in range(reps):
        for name, prog in progs.items():
            tic = time.perf_counter()
            jax.block_until_ready(prog(*dyn))
            times[name].append(time.perf_counter() - tic)
    for name, ts in times.items():
        print(f"{name}: {' '.join(f'{t:.3f}' for t in ts)} s (median {np.median(ts):.3f})")
    a, b = (jax.tree_util.tree_leaves(p) for p in peaks.values())
    diff = max(
        float(np.max(np.abs(np.asarray(x) - np.asarray(y)) / np.maximum(np.abs(np.asarray(x)), 1e-12)))
        for x, y in zip(a, b)
    )
    print(
        f"one dot / matrix-vector: {np.median(times['one dot']) / np.median(times['matrix-vector']):.3f}; "
        f"largest relative peak difference {diff:.1e}"
    )
