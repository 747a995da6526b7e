"""The JAX programs a campaign chunk runs: a vmapped batch of production runs (`_run_batch`), the scenarios one
after the other with their earthquake-free runs shared (`_run_sequential`), and the stacking (`_stack`) and
sharding over local devices (`_shard`) of their inputs (the vehicle linearisations come from
`vbi_jax.coupled.jitted_linearisation`, one unbatched call per distinct system). Each returns a
`SimulationResult` with a leading axis over the scenarios, without final states.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..coupled import PeakWindow, StepGrid
from ..internal import CoupledField, Run, drive_keeping, production_observers, production_result, production_run
from ..internal import start, start_state


def _summary(res):
    """A chunk's result without the final state (not a results column)."""
    return eqx.tree_at(lambda r: r.final_state, res, None, is_leaf=lambda x: x is None)


def _scenario_run(
    system, motion, linear, t0, t_stop, dt, n_steps, solver, drift_tolerance, en14363=None, window=PeakWindow()
):
    """One scenario's production run (`production_run`, fixed-step RK4 from `t0` (s), `n_steps` static; the
    vehicles' peaks over their `window`)."""
    field = CoupledField(system, motion, linear)
    res = production_run(
        field,
        StepGrid(t0, dt, n_steps),
        solver,
        t_stop=t_stop,
        drift_tolerance=drift_tolerance,
        en14363=en14363,
        window=window,
    )
    return _summary(res)


@eqx.filter_jit
def _run_batch(
    systems,
    motions,
    linears,
    t0,
    t_stop,
    dt,
    n_steps,
    solver,
    drift_tolerance,
    en14363_setups=None,
    window=PeakWindow(),
):
    """The exact path as one vmapped batch (every array argument with a leading scenario axis but `dt`)."""
    return jax.vmap(
        lambda s, m, lin, a, b, sd: _scenario_run(s, m, lin, a, b, dt, n_steps, solver, drift_tolerance, sd, window)
    )(systems, motions, linears, t0, t_stop, en14363_setups)


@eqx.filter_jit
def _run_sequential(
    systems,
    motions,
    linears,
    t0,
    t_stop,
    dt,
    n_steps,
    solver,
    drift_tolerance,
    en14363_setups,
    quiet,
    shared,
    active,
    window=PeakWindow(),
):
    """The scenarios of a chunk one after the other (`lax.scan`, each at batch 1), the earthquake-free part
    of each run shared: scenario i starts from the previous scenario's carry after its `quiet[i - 1]`
    earthquake-free steps when `shared[i]` (same system, quiet[i] >= quiet[i - 1]), else from its own start;
    it is driven to its `quiet[i]` steps (`quiet_steps`: its motion is exactly zero before them, so that carry
    is the earthquake-free run's), which it keeps for the next scenario, then on to `n_steps` with its ground
    motion. The observers (peaks, flags, EN 14363's windows) ride in the carry, so every scenario's result
    equals its full run's (the vehicles' peaks over their `window`). Step counts are traced
    (`drive(until=...)`): one program for every arrival time. A scenario not `active` (the padding of a short
    chunk) takes no step."""

    def body(prev, x):
        s, m, lin, a, b, sd, kq, same, act = x
        observers = production_observers(s, b, sd, drift_tolerance, window)
        run = Run(CoupledField(s, m, lin), a, dt, solver)
        fresh = start(run, observers, start_state(s, lin, None), lazy=True)
        carry = jax.tree_util.tree_map(lambda p, f: jnp.where(same, p, f), prev, fresh)
        k_end = jnp.where(act, n_steps, 0)
        quiet_carry, end = drive_keeping(run, observers, carry, until=k_end, keep=kq)
        return quiet_carry, _summary(production_result(run, observers, end))

    def first(x):
        return jax.tree_util.tree_map(lambda v: v[0], x)

    s0, m0, lin0, a0, b0, sd0 = first((systems, motions, linears, t0, t_stop, en14363_setups))
    obs0 = production_observers(s0, b0, sd0, drift_tolerance, window)
    run0 = Run(CoupledField(s0, m0, lin0), a0, dt, solver)
    shape = jax.eval_shape(lambda: start(run0, obs0, start_state(s0, lin0, None), lazy=True))
    init = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shape)  # never used: shared[0] is False
    _, res = jax.lax.scan(body, init, (systems, motions, linears, t0, t_stop, en14363_setups, quiet, shared, active))
    return res


#: the smallest leaf (elements) whose stack of one repeated array `_stack` keeps for its next call
REPEATED_LEAF_SIZE = 4096

#: per call site of `_stack`, the stacks of repeated leaves it made last: {(id(leaf), n): (leaf, stacked)}
_REPEATED: dict = {}


def _stack(items, slot=None):
    """The items' leaves stacked on a leading axis (in NumPy, then `jax.device_put`: `jnp.stack` and
    `jnp.asarray` would compile a program for every leaf shape in every worker), each strongly typed: a leaf
    made from a Python scalar is weakly typed, and the same chunk would otherwise build another program
    (another persistent-cache key) depending on whether its inputs were read or taken from the `InputCache`
    (the values are the same).

    With a `slot` (the call site's name), a large leaf that is one array in every item (a group's rail table
    and modes in every row of an exact-path call) is stacked once and taken again by the slot's next call
    while it is the same array: a worker's exact-path calls of one group stacked 32 copies of a 7 MB system
    each (a rerun's inputs: 0.3 s stacked anew, 0.1 s kept). Only the slot's last call's stacks are kept (the leaf with
    its stack, so that its id stays its own)."""
    if slot is None:
        return jax.tree_util.tree_map(lambda *x: jax.device_put(np.stack([np.asarray(v) for v in x])), *items)
    last, kept = _REPEATED.get(slot, {}), {}

    def stack(*x):
        first = x[0]
        if getattr(first, "size", 0) >= REPEATED_LEAF_SIZE and all(v is first for v in x[1:]):
            key = (id(first), len(x))
            hit = last.get(key)
            if hit is None or hit[0] is not first:
                one = np.asarray(first)
                hit = (first, jax.device_put(np.repeat(one[None], len(x), axis=0)))
            kept[key] = hit
            return hit[1]
        return jax.device_put(np.stack([np.asarray(v) for v in x]))

    out = jax.tree_util.tree_map(stack, *items)
    _REPEATED[slot] = kept
    return out


def _shard(tree, n_dev):
    if n_dev <= 1:
        return tree
    mesh = Mesh(np.array(jax.local_devices()), ("batch",))
    sh = NamedSharding(mesh, PartitionSpec("batch"))
    return jax.tree_util.tree_map(lambda x: jax.device_put(x, sh) if getattr(x, "ndim", 0) >= 1 else x, tree)
