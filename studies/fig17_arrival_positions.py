"""Figure 17 of the paper: the earthquake striking at 11 positions of the train over the passage (the K-NET
stand-in record at 0.11 g), peak derailment and offload factors of vehicles 1, 5 and 10.

    python studies/fig17_arrival_positions.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import arrival_positions_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/arrival-positions"
    print(json.dumps(arrival_positions_study(out), indent=2, default=float))
