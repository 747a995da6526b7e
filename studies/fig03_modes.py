"""Figure 3 of the paper: the first six modes of the reference bridge, uncracked and effective stiffness.

python studies/fig03_modes.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import modes_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/modes"
    print(json.dumps(modes_study(out), indent=2))
