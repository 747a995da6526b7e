"""One evaluation of the coupled field of the paper's case (reference bridge, modes to 30 Hz, 10 vehicles at
120 km/h, the bench's synthetic record): the production field (one scenario) and a shared-schedule batch's
field (`--batch` members), each inside one jitted loop of evaluations (every input perturbed by the previous
output, so that nothing is hoisted), the linearised vehicle passed as an argument as in a run. The minimum
over `--rounds` timed loops, in microseconds an evaluation; `--out` writes the outputs at one state (an
`.npz`, one array per leaf) to compare two versions of the field.

Run it as the campaign's workers run: one core, one XLA thread, -O2 (their `XLA_FLAGS`), and compare
versions in alternating processes (this machine's speed drifts by 5-10 % between processes):

    XLA_FLAGS="--xla_backend_optimization_level=2 --xla_cpu_multi_thread_eigen=false" \\
        taskset -c 1 python benchmarks/field_cost.py [--batch 32] [--rounds 15] [--out field.npz]

On a 2-core AMD EPYC: production field 78 us, shared batch of 32 850 us.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from vbi_jax._verbs._bench_case import default_paper_system, paper_motion, perturbed_state
from vbi_jax.coupled import coupled_accelerations, initial_state, jitted_linearisation
from vbi_jax.coupled import shared_accelerations, shared_positions


def _loop_time(body, linear, n_loop: int, rounds: int) -> float:
    """The minimum over `rounds` of one jitted loop of `n_loop` evaluations, microseconds an evaluation."""
    loop = jax.jit(lambda lin: jax.lax.fori_loop(0, n_loop, lambda i, c: body(c, lin), jnp.asarray(0.0)))
    jax.block_until_ready(loop(linear))
    times = []
    for _ in range(rounds):
        tic = time.perf_counter()
        jax.block_until_ready(loop(linear))
        times.append((time.perf_counter() - tic) / n_loop)
    return 1e6 * min(times)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=32, help="members of the shared batch (default 32)")
    ap.add_argument("--rounds", type=int, default=15, help="timed loops of each field (default 15)")
    ap.add_argument("--out", default=None, help="an .npz for the shared field's outputs at one state")
    args = ap.parse_args(argv)

    system, motion = default_paper_system(), paper_motion()
    linear = jitted_linearisation(system)
    y0 = initial_state(system, linear)
    B = args.batch
    keys = jax.random.split(jax.random.PRNGKey(0), 2 * B).reshape(B, 2, 2)
    states = jax.vmap(lambda k: perturbed_state(y0, k))(keys)
    motions = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[motion] * B)
    t = jnp.asarray(0.7)

    def nudge(tree, c):
        return jax.tree_util.tree_map(lambda a: a + 1e-30 * c, tree)

    def total(out):
        return 1e-300 * sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(out))

    def production(c, lin):
        one = jax.tree_util.tree_map(lambda a: a[0], states)
        return c + total(coupled_accelerations(system, t + 1e-30 * c, nudge(one, c), motion, lin))

    def shared(c, lin):
        st = nudge(states, c)
        return c + total(shared_accelerations(system, t + 1e-30 * c, st, motions, lin, shared_positions(st.qv)))

    res = {
        "production_us": _loop_time(production, linear, 200, args.rounds),
        "shared_us": _loop_time(shared, linear, 40, args.rounds),
        "batch": B,
    }
    if args.out:
        field = jax.jit(lambda st, lin: shared_accelerations(system, t, st, motions, lin, shared_positions(st.qv)))
        np.savez(args.out, *[np.asarray(x) for x in jax.tree_util.tree_leaves(field(states, linear))])
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
