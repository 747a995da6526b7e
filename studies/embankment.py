"""The train on the embankment: one vehicle at 120 km/h on the curved, canted embankment, with and without
irregularities, with and without ground shaking (a record from ../shared/records when present, the
synthetic generator otherwise), plus the headline numbers (static wheel load, balance speed, curving
forces, hunting speed, peak Q/P and offload).

    python studies/embankment.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import embankment_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/embankment"
    print(json.dumps(embankment_study(out), indent=2, default=float))
