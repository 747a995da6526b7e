"""Gradients on the paper's case (reference bridge, 10 vehicles at 120 km/h, modes up to 30 Hz, synthetic
0.1 g arriving 1 s before the first axle enters the deck): forward mode against central differences on the
same function, reverse mode against forward mode, and the cost of a gradient relative to a forward solve.
About 15 minutes on 2 cores.

    python studies/sensitivity_paper.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import paper_gradient_check

if __name__ == "__main__":
    s = paper_gradient_check(sys.argv[1] if len(sys.argv) > 1 else "vbi_out/sensitivity")
    cols = ("measure", "parameter", "value", "gradient", "finite_difference", "relative_error", "reverse_gradient")
    for r in s["rows"]:
        print("  ".join(f"{r[c]:.6g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    print(json.dumps({k: v for k, v in s.items() if k != "rows"}, indent=2, default=float))
