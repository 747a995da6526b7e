"""The paper's multi-record figures through the campaign machinery:

- Figure 14: total vibration amplitude of the deck midpoint per record, three approaches (the coupled
  vehicle-bridge analysis, the bridge alone, the bridge with 0.3 Q_k);
- Figure 15: the peak derailment and offload factors of vehicles 1, 5 and 10 per record;
- Figure 17: the same peaks for 11 positions of the train when the earthquake strikes (arrival times).

Every record of `../shared/records` that reads as a three-component record is used (listed in the summary),
scaled to `pga_g` (0.1 g by default: frequent, moderate shaking); without records the synthetic generator
supplies the suite (seeds 0..n-1)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..bridge import BridgeSpec, assemble_bridge, bridge_seismic_response, modal_reduction, traffic_mass_model
from ..campaign import prepare, run_campaign, scenario_table
from ..scenario import InputCache, check_records, scenario_motion
from ._common import find_records_dir, out_dir, plt, write_json


def _suite_names(records):
    folder = find_records_dir(records)
    if folder is None:
        return None, []
    names = sorted(p.name for p in folder.iterdir() if p.is_dir())
    bad = check_records({n: folder / n for n in names}, names)
    return folder, [n for n in names if n not in bad]


def _cfg(folder, d, n_vehicles, batch):
    return {
        "campaign": {"name": d.name, "batch": batch},
        "model": {"n_vehicles": n_vehicles, "f_max": 30.0},
        "ground": {"records": str(folder) if folder is not None else "", "duration_s": 30.0, "dt": 0.005},
        "scenarios": {"file": str((d / "scenarios.csv").resolve())},
        "_base": str(d),
    }


def record_suite_study(
    out="vbi_out/record-suite",
    *,
    records=None,
    pga_g: float = 0.1,
    n_synthetic: int = 4,
    n_vehicles: int = 10,
    batch: int = 4,
    plot: bool = True,
) -> dict:
    """Figures 14 and 15 over the available record suite (each scaled to `pga_g`, arriving as the first
    axle enters the deck) plus `n_synthetic` synthetic records."""
    d = out_dir(out)
    folder, names = _suite_names(records)
    rows = [{"record": n, "seed": 0, "pga_g": pga_g} for n in names]
    rows += [{"record": "synthetic", "seed": k, "pga_g": pga_g} for k in range(n_synthetic)]
    scen = scenario_table(rows)
    scen.to_csv(d / "scenarios.csv", index=False)
    cfg = _cfg(folder, d, n_vehicles, batch)
    df = run_campaign(cfg, d / "campaign", batch=batch)
    # the two conventional approaches on the same motions (bridge only, over the passage window)
    inputs = prepare(cfg, scen)
    system = inputs.system
    spec = BridgeSpec()
    model = assemble_bridge(spec)
    modal0 = modal_reduction(model, f_max=30.0)
    modalq = modal_reduction(traffic_mass_model(model), f_max=30.0)
    t_end = float(system.passage_time())
    conv = []
    cache = InputCache()
    for _, r in scen.iterrows():
        m = scenario_motion(r, inputs, cache)
        a = bridge_seismic_response(modal0, m, t_end=t_end).peaks
        b = bridge_seismic_response(modalq, m, t_end=t_end).peaks
        conv.append(
            {
                "bridge_only_vertical_mm": a["total_amplitude_midspan_vertical_mm"],
                "bridge_only_radial_mm": a["total_amplitude_midspan_radial_mm"],
                "with_0.3Q_vertical_mm": b["total_amplitude_midspan_vertical_mm"],
                "with_0.3Q_radial_mm": b["total_amplitude_midspan_radial_mm"],
            }
        )
    table = pd.concat([df.reset_index(drop=True), pd.DataFrame(conv)], axis=1)
    label = np.where(table["record"] == "synthetic", "synthetic-" + table["seed"].astype(str), table["record"])
    table.insert(0, "label", label)
    table.to_csv(d / "figure14_15.csv", index=False)
    vs = [v for v in (1, 5, 10) if v <= n_vehicles]
    if plot:
        pyplot = plt()
        fig, ax = pyplot.subplots(2, 2, figsize=(13, 8))
        x = np.arange(len(table))
        for j, comp in enumerate(("vertical", "radial")):
            ax[0, j].plot(x, table[f"midspan_{comp}_amplitude_mm"], "o-", label="VBI (coupled)")
            ax[0, j].plot(x, table[f"bridge_only_{comp}_mm"], "s--", label="bridge only")
            ax[0, j].plot(x, table[f"with_0.3Q_{comp}_mm"], "^:", label="bridge + 0.3 Q_k")
            ax[0, j].set_ylabel(f"midspan {comp} total amplitude (mm)")
        for j, metric in enumerate(("derailment", "offload")):
            for v in vs:
                ax[1, j].plot(x, table[f"{metric}_v{v}"], "o-", label=f"vehicle {v}")
            ax[1, j].set_ylabel(f"peak {metric} factor")
        for a in ax.flat:
            a.set_xticks(x)
            a.set_xticklabels(table["label"].str.slice(0, 18), rotation=90, fontsize=6)
            a.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(d / "figure14_15_record_suite.png", dpi=110)
        pyplot.close(fig)
    summary = {
        "records": names,
        "n_synthetic": n_synthetic,
        "pga_g": pga_g,
        "n_failed": int((df.status != 0).sum()),
        "vbi_over_bridge_only_radial_mean": float(
            np.mean(table["midspan_radial_amplitude_mm"] / table["bridge_only_radial_mm"])
        ),
        "vbi_over_bridge_only_vertical_mean": float(
            np.mean(table["midspan_vertical_amplitude_mm"] / table["bridge_only_vertical_mm"])
        ),
        "max_derailment_factor": float(table.filter(regex="^derailment_v").max().max()),
        "max_offload_factor": float(table.filter(regex="^offload_v").max().max()),
    }
    write_json(d / "summary.json", summary)
    return summary


def arrival_positions_study(
    out="vbi_out/arrival-positions",
    *,
    record: str = "KNET_2014-12-31_ChibaM4.2_CHB003",
    records=None,
    pga_g: float = 0.11,
    n_positions: int = 11,
    n_vehicles: int = 10,
    batch: int = 4,
    plot: bool = True,
) -> dict:
    """Figure 17: the earthquake striking when the train is at `n_positions` positions from the first axle at
    the deck entry to the last axle leaving it (arrival times spread over the passage), one record
    (default the K-NET stand-in for the paper's record; synthetic without records)."""
    d = out_dir(out)
    folder, names = _suite_names(records)
    rec = record if record in names else "synthetic"
    probe = prepare(_cfg(folder, d, n_vehicles, batch) | {"scenarios": {"file": "x"}}, scenario_table([{}]))
    T = float(probe.system.passage_time())
    times = np.linspace(0.0, T, n_positions)
    scen = scenario_table([{"record": rec, "pga_g": pga_g, "seed": 13, "arrival_time_s": float(t)} for t in times])
    scen.to_csv(d / "scenarios.csv", index=False)
    df = run_campaign(_cfg(folder, d, n_vehicles, batch), d / "campaign", batch=batch)
    df.to_csv(d / "figure17.csv", index=False)
    vs = [v for v in (1, 5, 10) if v <= n_vehicles]
    if plot:
        pyplot = plt()
        fig, ax = pyplot.subplots(1, 2, figsize=(11, 4))
        for j, metric in enumerate(("derailment", "offload")):
            for v in vs:
                ax[j].plot(df["arrival_time_s"], df[f"{metric}_v{v}"], "o-", label=f"vehicle {v}")
            ax[j].set_xlabel("earthquake arrival (s after the first axle enters the deck)")
            ax[j].set_ylabel(f"peak {metric} factor")
            ax[j].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(d / "figure17_arrival_positions.png", dpi=110)
        pyplot.close(fig)
    summary = {
        "record": rec,
        "pga_g": pga_g,
        "arrival_times_s": times.tolist(),
        "train_peak_derailment": df.filter(regex="^derailment_v").max(axis=1).tolist(),
        "train_peak_offload": df.filter(regex="^offload_v").max(axis=1).tolist(),
        "n_failed": int((df.status != 0).sum()),
    }
    write_json(d / "summary.json", summary)
    return summary
