"""A whole timing campaign of the paper's case through `run_campaign` (the campaign verb's code path):
`N` scenarios (`paper_campaign` of `vbi-jax bench`: arrival times uniform over the passage, PGAs lognormal about
0.1 g), chunks of `BATCH`, 2 worker processes, the CPU default mode (shared-schedule batches, prefixes
shared). Prints the end-to-end rate (set-up and compilation included), the rate after the first two chunks
(from the chunks' completion times in OUT/timing.jsonl) and the rows run again on the exact path.

    python benchmarks/timing_campaign_run.py 1024 vbi_out/timing_run 32
"""

import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from vbi_jax._verbs._bench_case import paper_campaign
from vbi_jax.campaign import CampaignConfig, run_campaign


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "vbi_out/timing_run")
    batch = int(sys.argv[3]) if len(sys.argv) > 3 else 32
    shutil.rmtree(out, ignore_errors=True)
    cfg, scen = paper_campaign(n, timing=True)
    src = out.parent / (out.name + "_inputs")
    src.mkdir(parents=True, exist_ok=True)
    scen.to_csv(src / "scenarios.csv", index=False)
    cfg["scenarios"] = {"file": str((src / "scenarios.csv").resolve())}
    tic = time.perf_counter()
    res = run_campaign(CampaignConfig.from_tables(cfg, base_dir=str(src)), out, batch=batch, workers=2, progress=False)
    wall = time.perf_counter() - tic
    log = sorted((json.loads(line) for line in open(out / "timing.jsonl")), key=lambda r: r["wall_s"])
    after = sum(r["n_scenarios"] for r in log[2:])
    print(
        json.dumps(
            {
                "n": n,
                "batch": batch,
                "wall_s": wall,
                "per_minute_end_to_end": 60 * n / wall,
                "per_minute_after_two_chunks": 60 * after / (log[-1]["wall_s"] - log[1]["wall_s"]),
                "rows_run_again_exact": float(np.nansum(res["schedule_run_again"])),
                "status_not_ok": int((res["status"] != 0).sum()),
            }
        )
    )


if __name__ == "__main__":
    main()
