"""Figures 10-11 of the paper: the conventional bridge-only seismic analysis (effective stiffness), without
and with EC8's 0.3 Q_k traffic mass, under the paper's record or its stand-in (see
`vbi_jax.studies.paper_record`: the K-NET Chiba M4.2 record scaled to the Nakagawa PGAs when
../shared/records exists, a synthetic record otherwise).

    python studies/fig10_bridge_seismic.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import bridge_seismic_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/bridge_seismic"
    print(json.dumps(bridge_seismic_study(out), indent=2))
