"""Figures 14 and 15 of the paper: per record of the suite (../shared/records, each scaled to 0.1 g, plus
synthetic records), the deck midpoint's total vibration amplitude by three approaches and the peak
derailment and offload factors of vehicles 1, 5 and 10.

    python studies/fig14_15_record_suite.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import record_suite_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/record-suite"
    print(json.dumps(record_suite_study(out), indent=2, default=float))
