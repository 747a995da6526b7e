"""Figures 12, 13 and 16 of the paper: the coupled seismic analysis, the earthquake striking as the first
vehicle enters the deck, with the conventional bridge-only analysis beside it.

    python studies/fig12_coupled_seismic.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import coupled_seismic_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/coupled-seismic"
    print(json.dumps(coupled_seismic_study(out), indent=2, default=float))
