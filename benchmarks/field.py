"""Time one evaluation of the coupled vector field (the linearised-vehicle production path) against the
reference implementation it restructures, in the same process, and print their largest relative difference:
`vbi_jax._bench.field_before_after` (what `vbi-jax bench` reports) on the system chosen here.

    taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false" \\
        JAX_PLATFORMS=cpu python benchmarks/field.py [--small] [--calls 2000] [--loop 200] [--rounds 10]

Default: the paper's case, `build_coupled_system()` (reference bridge, 10 vehicles, modes to 30 Hz); `--small`:
2 vehicles on a coarse bridge with 6 modes. At a state perturbed from steady curving under a ground motion,
the two implementations interleaved in `--rounds` rounds so that a load change on the machine hits both alike:
medians (us per evaluation) of `--calls` calls of the jitted field alone (`block_until_ready` after each), and
per evaluation inside one jitted loop of `--loop` evaluations (no dispatch overhead; each evaluation's input
perturbed by the previous one's output so that nothing is hoisted).
"""

from __future__ import annotations

import argparse
import time

import vbi_jax  # noqa: F401  (float64)
from vbi_jax._bench import field_before_after
from vbi_jax.bridge import BridgeSpec
from vbi_jax.coupled import build_coupled_system
from vbi_jax.ground import synthetic_ground_motion


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--loop", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=10)
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.small:
        system = build_coupled_system(
            BridgeSpec(max_deck_element=6.0, pier_elements=4), n_vehicles=2, n_modes=6, approach_length=15.0
        )
    else:
        system = build_coupled_system()
    print(
        f"system: {system.n_vehicles} vehicles, {system.n_modes} modes, "
        f"{system.rail_table.inv_h.shape[0]} table elements (built in {time.perf_counter() - t0:.0f} s)"
    )
    motion = synthetic_ground_motion(seed=2, duration=8.0).without_metadata()
    r = field_before_after(system, motion, n_loop=args.loop, rounds=args.rounds, calls=args.calls)
    print(f"max relative difference (qvdd, qbdd, every aux field): {r['max_relative_difference']:.2e}")
    for k in ("before", "after"):
        print(f"{k:>10}: {r[f'{k}_call_us']:8.1f} us per evaluation (one call each)")
    print(f"speed-up: {r['before_call_us'] / r['after_call_us']:.2f}x")
    for k in ("before", "after"):
        print(f"{k:>10}: {r[f'{k}_us']:8.1f} us per evaluation inside a loop of {args.loop}")
    print(f"speed-up: {r['speedup']:.2f}x")


if __name__ == "__main__":
    main()
