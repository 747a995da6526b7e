"""The deck under a shared-schedule member's wheels: `member_deck` (the shared element's quintic evaluated
at the member's wheels, with the jumps at a node between; the code since the sixth throughput session)
against the second-order Taylor step it replaced, on the paper's case, in one process pinned to one core.

1. The shared field at batch `b` (default 17) on the deck state of an exact run at t = 4.95 s under shaking,
   the members' wheelsets moved by up to +-0.1 m: both programs compiled (`jax.clear_caches()` between),
   then run interleaved; microseconds per evaluation, their ratio, and the largest wheel-load difference.
2. With `--drift`: the member of the bench's timing campaign 0.179 m from the schedule (chunk 15, row 8)
   and its neighbour at 0.065 m (row 3), as a shared batch with each deck: their largest constraint
   residual `max_gap` (m; the exact path's 8.65e-7 and 1.06e-6), against the drift tolerance 1e-5 m.

    python benchmarks/shared_deck.py [b] [--drift]
"""

import os
import sys
import time

if __name__ == "__main__":
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from vbi_jax import _jaxconfig

    _jaxconfig.pin_to_one_cpu(0)
    from vbi_jax import _bench
    from vbi_jax.coupled import _shared, jitted_linearisation, simulate
    from vbi_jax.coupled._rail import rail_nodal_contact
    from vbi_jax.vehicle import dofs

    def second_order_deck(system, s_shared, Q, ds):
        """The deck as before: r, r', r'' at the shared position, a second-order Taylor step to the wheels."""
        B = ds.shape[0]
        rc = rail_nodal_contact(system.rail_table, s_shared * system.deck_scale, system.deck_scale, Q)
        p = jnp.moveaxis(rc.proj.reshape(rc.proj.shape[:-1] + (B, 2)), -2, 0)
        d = ds[..., dofs.WHEELSET_OF_WHEEL, None, None]
        p0, p1, p2 = p[:, :, :, 0], p[:, :, :, 1], p[:, :, :, 2]
        return rc, jnp.stack([p0 + d * (p1 + 0.5 * d * p2), p1 + d * p2, p2], axis=3)

    decks = {"second-order step": second_order_deck, "member_deck": _shared.member_deck}
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    b = int(args[0]) if args else 17
    system, motion = _bench._paper_system(), _bench._motion()
    lin = jitted_linearisation(system)
    y0 = simulate(system, motion, t_end=4.95, en14363_evaluation=None).final_state
    t = jnp.asarray(4.95)
    rng = np.random.default_rng(0)
    M = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (b,) + v.shape), motion)
    Y = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (b,) + v.shape) + 0.0, y0)
    shift = jnp.asarray(rng.uniform(-0.1, 0.1, (b, 1, 1)))
    Y = eqx.tree_at(lambda y: y.qv, Y, Y.qv.at[:, :, dofs.WHEELSET_X].add(shift).at[0].set(y0.qv))
    K = 20

    def loop(s, tt, Y, M, lin):
        def body(i, Y):
            qvdd, qbdd, _ = _shared.shared_accelerations(s, tt, Y, M, lin, _shared.shared_positions(Y.qv))
            return eqx.tree_at(lambda y: (y.qv_dot, y.qb_dot), Y, (Y.qv_dot + 1e-9 * qvdd, Y.qb_dot + 1e-9 * qbdd))

        return jax.lax.fori_loop(0, K, body, Y)

    progs, loads = {}, {}
    for name, deck in decks.items():
        _shared.member_deck = deck
        jax.clear_caches()
        progs[name] = jax.jit(loop).lower(system, t, Y, M, lin).compile()
        one = jax.jit(
            lambda s, tt, Y, M, lin: _shared.shared_accelerations(s, tt, Y, M, lin, _shared.shared_positions(Y.qv))
        )
        loads[name] = np.asarray(one(system, t, Y, M, lin)[2].P)
    times = {name: [] for name in progs}
    for _ in range(8):
        for name, prog in progs.items():
            tic = time.perf_counter()
            for _ in range(5):
                out = prog(system, t, Y, M, lin)
            jax.block_until_ready(out)
            times[name].append((time.perf_counter() - tic) / 5 / K * 1e6)
    for name, ts in times.items():
        print(f"{name}: median {np.median(ts):.0f} us per evaluation of the batch of {b} (min {min(ts):.0f})")
    names = list(decks)
    print(
        f"member_deck / second-order step: {np.median(times[names[1]]) / np.median(times[names[0]]):.3f}; "
        f"largest wheel-load difference {np.max(np.abs(loads[names[0]] - loads[names[1]])):.2f} N "
        f"(member 0, on its own positions: {np.max(np.abs(loads[names[0]][0] - loads[names[1]][0])):.1e} N)"
    )

    if "--drift" in sys.argv:
        from vbi_jax.campaign import _runner, order_for_sharing, prepare
        from vbi_jax.coupled import simulate_shared

        cfg, scen = _bench._paper_campaign(32 * 16, timing=True)
        scen = order_for_sharing(scen)
        inputs = prepare(cfg, scen)
        sub = scen.iloc[15 * 16 : 16 * 16]
        caches = _runner.InputCache()
        rows = [_runner.scenario_inputs(sub.iloc[i], inputs, caches) for i in (8, 3)]
        mot = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[r.motion for r in rows])
        for name, deck in decks.items():
            _shared.member_deck = deck
            jax.clear_caches()
            res, off = simulate_shared(rows[0].system, mot)
            print(f"{name}: max_gap {np.asarray(res.peaks.max_gap)} m at offsets {np.asarray(off)} m")
