"""Monte Carlo timing campaign on the paper's case (10 vehicles, reference bridge, 120 km/h): uniformly
distributed earthquake arrival times, records from ../shared/records plus the synthetic generator, lognormal
PGAs; exceedance probabilities with Wilson intervals and the throughput. Resumable.

    python studies/timing_campaign.py [OUT_DIR] [N] [BATCH]
"""

import json
import sys

from vbi_jax.studies import timing_campaign_study

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "vbi_out/timing"
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 64
    batch = int(sys.argv[3]) if len(sys.argv) > 3 else 8
    s = timing_campaign_study(out, n=n, batch=batch)
    print(json.dumps({k: v for k, v in s.items() if k != "exceedance"}, indent=2, default=float))
