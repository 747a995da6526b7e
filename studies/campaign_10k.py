"""A 10,000-scenario Monte Carlo timing campaign on a reduced model (1 vehicle, modes up to 15 Hz, 6 m deck
elements, 120 km/h, the whole passage), to show the campaign machinery at scale: one compilation, flat
memory from chunk to chunk, resumable, the estimator's convergence with sample size. The paper's
10-vehicle case runs through the same code (`studies/timing_campaign.py`), about 30 times slower per
scenario on 2 cores.

    python studies/campaign_10k.py [OUT_DIR] [N] [BATCH]     # defaults: vbi_out/campaign_10k 10000 64

Rerunning the command resumes an interrupted campaign. Writes OUT_DIR/summary_10k.json.
"""

import json
import sys
from pathlib import Path

import numpy as np

from vbi_jax.campaign import convergence_curve
from vbi_jax.studies import timing_campaign_study

if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "vbi_out/campaign_10k")
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 10_000
    batch = int(sys.argv[3]) if len(sys.argv) > 3 else 64
    s = timing_campaign_study(
        out,
        n=n,
        batch=batch,
        n_vehicles=1,
        f_max=15.0,
        speed_kmh=120.0,
        max_deck_element=6.0,
        duration_s=20.0,
        arrival_range=(-4.0, 6.0),
    )
    timing = [json.loads(x) for x in (out / "campaign" / "timing.jsonl").read_text().splitlines()]
    rss = np.array([t.get("rss_mib", np.nan) for t in timing])
    import pandas as pd

    df = pd.read_parquet(out / "campaign" / "results")
    df = df.sort_values("scenario_id")
    qp = df.filter(regex="^derailment_v").max(axis=1).to_numpy()
    conv = convergence_curve((qp > 0.5).astype(float), n_points=12)
    summary = {k: v for k, v in s.items() if k != "exceedance"}
    summary.update(
        {
            "n_chunks_timed": len(timing),
            "rss_mib_after_first_chunk": float(rss[0]) if rss.size else None,
            "rss_mib_last": float(rss[-1]) if rss.size else None,
            "rss_mib_growth_after_chunk_2": float(np.nanmax(rss[1:]) - rss[1]) if rss.size > 2 else None,
            "p_derailment_gt_0.5_convergence": conv.to_dict(orient="records"),
        }
    )
    (out / "summary_10k.json").write_text(json.dumps(summary, indent=2, default=float))
    print(json.dumps(summary, indent=2, default=float))
