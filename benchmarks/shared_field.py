"""The shared-schedule field against the exact production field on the paper's case, single-threaded:
microseconds per call (and per member) of `shared_accelerations` at the given batch sizes against
`coupled_accelerations` at batch 1, then per member and evaluation inside the step loop with the
production observers (peaks and the EN 14363-style evaluation).

    taskset -c 1 python benchmarks/shared_field.py 8 17 33 [--refinement N]

`--refinement N`: the shared Schur solve's refinement steps (`REFINEMENT_STEPS`) for this run.
"""

import os
import sys
import time

if __name__ == "__main__":
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import jax.numpy as jnp

    from vbi_jax._bench import _motion, _paper_system
    from vbi_jax.coupled import run_en14363_setup, vehicle_linearisation
    from vbi_jax.coupled._shared import SharedRun, shared_accelerations, shared_start, shared_step
    from vbi_jax.coupled._simulate import start_state, production_observers
    from vbi_jax.coupled._system import coupled_accelerations
    from vbi_jax.integrate import ScanRungeKutta
    from vbi_jax.metrics import EN14363Evaluation
    from vbi_jax.vehicle._dofs import WHEELSET_X
    from vbi_jax.coupled import _shared

    argv = sys.argv[1:]
    if "--refinement" in argv:
        i = argv.index("--refinement")
        _shared.REFINEMENT_STEPS = int(argv[i + 1])
        del argv[i : i + 2]

    system, motion = _paper_system(), _motion()
    lin = jax.jit(vehicle_linearisation)(system)
    y = start_state(system, lin, None)
    t = 1.0

    def per_call(f, *a, n=100):
        jax.block_until_ready(f(*a))
        tic = time.perf_counter()
        for _ in range(n):
            r = f(*a)
        jax.block_until_ready(r)
        return (time.perf_counter() - tic) / n * 1e6

    exact = jax.jit(lambda y: coupled_accelerations(system, t, y, motion, lin))
    print(f"exact field, batch 1: {per_call(exact, y):.0f} us per call", flush=True)
    std = run_en14363_setup(system, 0.005, EN14363Evaluation())
    observers = production_observers(system, 20.0, std)
    n_loop = 100
    for b in [int(x) for x in argv] or [8, 17, 33]:
        Y = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (b,) + v.shape), y)
        M = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (b,) + v.shape), motion)
        field = jax.jit(lambda Y, M: shared_accelerations(system, t, Y, M, lin, Y.qv[0][:, WHEELSET_X]))
        us = per_call(field, Y, M, n=30)

        @jax.jit
        def loop(Y, M):
            run = SharedRun(system, M, lin, jnp.asarray(-1.8), jnp.asarray(0.005), ScanRungeKutta.rk4())
            c = shared_start(run, observers, Y)
            return jax.lax.fori_loop(0, n_loop, lambda i, c: shared_step(run, observers, c), c).state

        jax.block_until_ready(loop(Y, M))
        tic = time.perf_counter()
        jax.block_until_ready(loop(Y, M))
        step = (time.perf_counter() - tic) / n_loop
        print(
            f"shared field, batch {b}: {us:.0f} us per call, {us / b:.0f} per member; in the step loop "
            f"{step * 1e3:.2f} ms per step, {step / b / 4 * 1e6:.0f} us per member and evaluation",
            flush=True,
        )
