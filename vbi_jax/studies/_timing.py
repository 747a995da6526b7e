"""The Monte Carlo timing campaign on the paper's case: uniformly distributed earthquake arrival times (and
records, PGAs), exceedance probabilities with Wilson intervals, exceedance against arrival time and PGA,
and the campaign throughput (scenarios per minute after compilation)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..campaign import campaign_report, run_campaign, sample_scenarios
from ..scenario import check_records
from ._common import contact_key, find_records_dir, out_dir, write_json


def timing_campaign_study(
    out="vbi_out/timing",
    *,
    n: int = 64,
    batch: int = 8,
    n_vehicles: int = 10,
    f_max: float = 30.0,
    records=None,
    arrival_range=(-8.0, 12.0),
    pga_median_g: float = 0.1,
    pga_beta: float = 0.5,
    seed: int = 0,
    plot: bool = True,
    speed_kmh: float = 120.0,
    max_deck_element: float | None = None,
    duration_s: float = 30.0,
    max_chunks: int | None = None,
    contact: str = "knife-edge",
) -> dict:
    """`n` scenarios of the paper's case (reference bridge, `n_vehicles` at 120 km/h, modes up to `f_max`),
    the earthquake arriving uniformly in `arrival_range` (s, relative to the first axle entering the deck),
    the record drawn uniformly from the recorded suite in `records` (default `../shared/records` when
    present) plus the synthetic generator, scaled to a lognormal PGA (median `pga_median_g`, dispersion
    `pga_beta`). Resumable in `out`. Returns the report's exceedance table (as records), the campaign
    throughput and the records used. `speed_kmh`, `max_deck_element` (m; None = the reference mesh),
    `duration_s` (each motion's length) set a reduced model for large campaigns; `max_chunks` stops after
    that many new chunks (rerun to resume). `contact`: the wheel-rail contact model, "knife-edge" (the
    paper's) or "profile" (S1002 wheels on 60E1 rails at 1:40; the campaign's `[model] contact`)."""
    del plot
    d = out_dir(out)
    folder = find_records_dir(records)
    names = sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder is not None else []
    skipped = check_records({nm: folder / nm for nm in names}, names) if names else {}
    choices = [nm for nm in names if nm not in skipped] + ["synthetic"]
    dist = {
        "arrival_time_s": {"dist": "uniform", "low": float(arrival_range[0]), "high": float(arrival_range[1])},
        "pga_g": {"dist": "lognormal", "median": pga_median_g, "beta": pga_beta},
        "seed": {"dist": "integers", "low": 0, "high": 100000},
        "record": {"dist": "choice", "values": choices},
        "incidence_deg": {"dist": "uniform", "low": 0.0, "high": 180.0},
    }
    scen = sample_scenarios(n, dist, seed=seed, method="latin-hypercube")
    scen["speed_kmh"] = float(speed_kmh)
    scen.to_csv(d / "scenarios.csv", index=False)
    cfg = {
        "campaign": {"name": "timing", "batch": batch},
        "model": {
            "n_vehicles": n_vehicles,
            "f_max": f_max,
            **({"max_deck_element": float(max_deck_element)} if max_deck_element else {}),
            **contact_key(contact),
        },
        "ground": {"records": str(folder) if folder is not None else "", "duration_s": float(duration_s), "dt": 0.005},
        "scenarios": {"file": str((d / "scenarios.csv").resolve())},
        "_base": str(d),
    }
    df = run_campaign(cfg, d / "campaign", batch=batch, max_chunks=max_chunks)
    rep = campaign_report(d / "campaign")
    timing = [json.loads(x) for x in (Path(d) / "campaign" / "timing.jsonl").read_text().splitlines()]
    warm = [t for t in timing[1:]] if len(timing) > 1 else timing
    per_min = 60.0 * sum(t["n_scenarios"] for t in warm) / max(sum(t["wall_s"] for t in warm), 1e-9)
    summary = {
        "n_scenarios": int(len(df)),
        "n_failed": rep["n_failed"],
        "batch": batch,
        "n_vehicles": n_vehicles,
        "contact_model": contact,
        "records": choices,
        "records_skipped": skipped,
        "scenarios_per_minute_after_compile": per_min,
        "first_chunk_wall_s": timing[0]["wall_s"] if timing else None,
        "exceedance": rep["exceedance"],
        "fragility": rep.get("fragility"),
        "train_peak_derailment_quantiles": np.nanquantile(
            df.filter(regex="^derailment_v").max(axis=1), [0.5, 0.9, 0.99]
        ).tolist(),
    }
    write_json(d / "summary.json", summary)
    return summary
