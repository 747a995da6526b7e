"""XLA:CPU compiler options on the paper's production run, compared in one process: the same program
(`production_run` with the arguments `simulate` gives it) compiled once per option set, the runs interleaved,
single-threaded. Flags in `XLA_FLAGS` apply to a whole process, so comparing two processes side by side
mixes the machine's scatter (up to 1.6x here) into the ratio; per-executable `compiler_options` do not.

    taskset -c 1 python benchmarks/xla_options.py '{"xla_cpu_experimental_ynn_fusion_type": ""}' ...

Each argument is a JSON object of options (an option XLA does not know is reported and skipped); the first
row is XLA's defaults. Prints each program's compile time, its largest relative peak difference from the
defaults' program and the median and fastest of `--rounds` (default 5) runs.
"""

import json
import os
import sys
import time

if __name__ == "__main__":
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax
    import numpy as np

    from vbi_jax._verbs._bench_case import paper_motion, paper_system
    from vbi_jax.coupled import _simulate, simulate

    argv = sys.argv[1:]
    rounds = 5
    if "--rounds" in argv:
        i = argv.index("--rounds")
        rounds = int(argv[i + 1])
        del argv[i : i + 2]
    option_sets = [{}] + [json.loads(a) for a in argv]

    # the arguments `simulate` passes to the jitted production run, taken from one call of it
    system, motion = paper_system(), paper_motion()
    captured = {}
    run = _simulate.production_run

    class Captured(Exception):
        pass

    def capture(*args, **kwargs):  # stops `simulate` before it compiles anything
        captured.update(args=args, kwargs=kwargs)
        raise Captured

    _simulate.production_run = capture
    try:
        simulate(system, motion)
    except Captured:
        pass
    finally:
        _simulate.production_run = run
    args, kwargs = captured["args"], captured["kwargs"]
    lowered = run.lower(*args, **kwargs)

    programs = []
    for opts in option_sets:
        tic = time.perf_counter()
        try:
            exe = lowered.compile(compiler_options=opts)
        except Exception as e:  # noqa: BLE001 - an unknown option: report and go on
            print(f"skipped {json.dumps(opts)}: {str(e).splitlines()[0][:120]}", flush=True)
            continue
        programs.append((opts, exe))
        print(f"compiled {json.dumps(opts)} in {time.perf_counter() - tic:.1f} s", flush=True)

    def peaks(exe):
        return np.concatenate(
            [
                np.ravel(np.asarray(x, float))
                for x in jax.tree_util.tree_leaves(jax.block_until_ready(exe(*args, **kwargs)).peaks)
            ]
        )

    ref = peaks(programs[0][1])
    ok = np.isfinite(ref)
    times = {i: [] for i in range(len(programs))}
    diffs = [float(np.max(np.abs(peaks(e)[ok] - ref[ok]) / np.maximum(np.abs(ref[ok]), 1e-12))) for _, e in programs]
    for _ in range(rounds):
        for i, (_, exe) in enumerate(programs):
            tic = time.perf_counter()
            jax.block_until_ready(exe(*args, **kwargs))
            times[i].append(time.perf_counter() - tic)
    base = float(np.median(times[0]))
    for i, (opts, _) in enumerate(programs):
        med = float(np.median(times[i]))
        print(
            f"{json.dumps(opts) or '{}'}: median {med:.3f} s (fastest {min(times[i]):.3f} s), "
            f"{base / med:.3f}x the defaults, peaks within {diffs[i]:.1e}",
            flush=True,
        )
