"""A 10,000-scenario Monte Carlo timing campaign of the paper's case: the reference bridge, 10 vehicles at
120 km/h, modes up to 30 Hz, the earthquake arriving uniformly over the passage (0 to 13.5 s after the first
axle enters the deck), the record drawn from the recorded suite (../shared/records, plus the synthetic
generator) at a lognormal PGA. It shows the campaign
at scale (one compilation per program, flat memory from chunk to chunk, resumable) and the estimator's
convergence with sample size. About half an hour on 2 cores (a 1,000-scenario campaign takes about 3
minutes).

    python studies/campaign_10k.py [OUT_DIR] [N] [BATCH]     # defaults: vbi_out/campaign_10k 10000 64

Rerunning the command resumes an interrupted campaign. Writes OUT_DIR/summary_10k.json and
OUT_DIR/convergence_10k_{derailment,offload}.png (the train-level exceedance probabilities against the number
of scenarios, with their Wilson 95 % intervals).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from vbi_jax.campaign import DEFAULT_LIMITS, convergence_curve, counted_results, plot_convergence
from vbi_jax.studies import timing_campaign_study

if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "vbi_out/campaign_10k")
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 10_000
    batch = int(sys.argv[3]) if len(sys.argv) > 3 else 64
    s = timing_campaign_study(out, n=n, batch=batch, n_vehicles=10, f_max=30.0, arrival_range=(0.0, 13.5))
    timing = [json.loads(x) for x in (out / "campaign" / "timing.jsonl").read_text().splitlines()]
    rss = np.array([t.get("rss_mib", np.nan) for t in timing])
    df = pd.read_parquet(out / "campaign" / "results").sort_values("scenario_id")
    counted, info = counted_results(df)
    curves = {}
    for metric in ("derailment", "offload"):
        limit = DEFAULT_LIMITS[metric]
        train = counted.filter(regex=f"^{metric}_v\\d+$").max(axis=1)
        curve = convergence_curve((train > limit).astype(float), n_points=16)
        curves[f"p_train_{metric}_gt_{limit:g}"] = curve.to_dict(orient="records")
        plot_convergence(
            curve,
            out / f"convergence_10k_{metric}.png",
            title=f"P(train {metric} factor > {limit:g}), Wilson 95 % interval",
        )
    summary = {k: v for k, v in s.items() if k != "exceedance"}
    summary.update(
        {
            "n_counted": info["n_counted"],
            "n_chunks_timed": len(timing),
            "rss_mib_after_first_chunk": float(rss[0]) if rss.size else None,
            "rss_mib_last": float(rss[-1]) if rss.size else None,
            "rss_mib_growth_after_chunk_2": float(np.nanmax(rss[1:]) - rss[1]) if rss.size > 2 else None,
            "convergence": curves,
        }
    )
    (out / "summary_10k.json").write_text(json.dumps(summary, indent=2, default=float))
    print(json.dumps({k: v for k, v in summary.items() if k != "convergence"}, indent=2, default=float))
