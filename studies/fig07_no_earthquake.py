"""Figures 7-8 of the paper: 10 vehicles at 120 km/h over the reference bridge, no earthquake (effective
stiffness; pass `uncracked` as the second argument for the other case).

    python studies/fig07_no_earthquake.py [OUT_DIR] [STIFFNESS]
"""

import json
import sys

from vbi_jax.studies import no_earthquake_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/no-earthquake"
    stiffness = sys.argv[2] if len(sys.argv) > 2 else "effective"
    print(json.dumps(no_earthquake_study(out, stiffness=stiffness), indent=2, default=float))
