"""Reference path (adaptive Kvaerno5, PID controller) against the production path (RK4, 5 ms) on the paper's
bridge, over the window of the leading vehicle's entry, with the reference's tolerance study. Slow (about
20 minutes on 2 cores).

    python studies/reference_vs_production.py [OUT_DIR] [T_END]
"""

import json
import sys

from vbi_jax.studies import reference_vs_production_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/paths"
    t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 0.9
    print(json.dumps(reference_vs_production_study(out, t_end=t_end), indent=2, default=float))
