"""Figures 14 and 15 of the paper: per record of the paper's Table I as ../shared/records holds it (each at
its recorded amplitude, plus synthetic records at 0.1 g), the deck midpoint's total vibration amplitude by
three approaches and the peak car-body accelerations and derailment and offload factors of vehicles 1, 5
and 10. `vbi_jax.studies.record_suite_study(pga_g=0.1)` scales every record to one PGA instead.

    python studies/fig14_15_record_suite.py [OUT_DIR]
"""

import json
import sys

from vbi_jax.studies import record_suite_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/record-suite"
    print(json.dumps(record_suite_study(out), indent=2, default=float))
