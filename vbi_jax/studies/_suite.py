"""The paper's multi-record figures through the campaign machinery:

- Figure 14: total vibration amplitude of the deck midpoint per record, three approaches (the coupled
  vehicle-bridge analysis, the bridge alone, the bridge with 0.3 Q_k);
- Figure 15: the peak car-body accelerations and the peak derailment and offload factors of vehicles 1, 5
  and 10 per record;
- Figure 17: the same peaks for 11 positions of the train when the earthquake strikes (arrival times).

The record suite is the paper's Table I as far as `../shared/records` holds it (`TABLE_I_RECORDS`: the
folders of the same events and stations, or the nearest stand-in), each record at its recorded amplitude as
Table I lists it; `pga_g` scales every record to one PGA instead, `suite="all"` takes every record that reads
as three components. Without records the synthetic generator supplies the suite (seeds 0..n-1)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .._constants import GRAVITY
from .._errors import VbiInputError

from ..bridge import BridgeSpec, assemble_bridge, bridge_seismic_response, modal_reduction, traffic_mass_model
from ..campaign import prepare, run_campaign, scenario_table
from ..scenario import InputCache, check_records, scenario_motion
from ._common import contact_key, find_records_dir, out_dir, plt, write_json


#: The paper's Table I (number, event, station) -> the record folders of `../shared/records` that hold it:
#: the same event and station, or (marked "stand-in") the nearest record found of that event or station.
TABLE_I_RECORDS: dict[int, tuple[str, tuple[str, ...]]] = {
    2: (
        "Livermore, CDMG 67070 (stand-in: the two San Ramon stations of Livermore-01)",
        (
            "Livermore01_1980_SanRamonFireStation_RSN215",
            "Livermore01_1980_SanRamonEastmanKodak_RSN214",
        ),
    ),
    6: (
        "Chalfant Valley, CDMG 54100 (stand-in: Zack Brothers Ranch)",
        (
            "ChalfantValley01_1986_ZackBrothersRanch_RSN547",
            "ChalfantValley02_1986_ZackBrothersRanch_RSN558",
        ),
    ),
    8: (
        "Yorba Linda",
        (
            "YorbaLinda_2002_BreaCentralAveCaltransYard_RSN2050",
            "YorbaLinda_2002_AnaheimLakeviewRiverdale_RSN2049",
        ),
    ),
    9: ("Northwest Calif-01, Ferndale City Hall", ("NorthwestCalif01_1938_FerndaleCityHall_RSN5",)),
    10: ("Lytle Creek, Cedar Springs Pumphouse", ("LytleCreek_1970_CedarSpringsPumphouse_RSN42",)),
    13: ("Nakagawa, HKD025 (stand-in: K-NET CHB003, M 4.2)", ("KNET_2014-12-31_ChibaM4.2_CHB003",)),
    14: ("San Francisco, Golden Gate Park", ("SanFrancisco_1957_GoldenGatePark_RSN23",)),
    15: ("Managua Nicaragua-02, Managua ESSO", ("ManaguaNicaragua02_1972_ESSO_RSN96",)),
    18: ("Imperial Valley-07, Calexico Fire Station", ("ImperialValley07_1979_CalexicoFireStation_RSN195",)),
    20: ("Mammoth Lakes-10, Convict Creek (stand-in: Mammoth Lakes-01)", ("MammothLakes01_1980_ConvictCreek_RSN230",)),
}


def _suite_names(records, suite: str = "all"):
    """The records folder and the usable record names of `suite` ("table-1": `TABLE_I_RECORDS`; "all")."""
    if suite not in ("table-1", "all"):
        raise VbiInputError(f"expected 'table-1' or 'all', got {suite!r}", field="suite")
    folder = find_records_dir(records)
    if folder is None:
        return None, []
    names = sorted(p.name for p in folder.iterdir() if p.is_dir())
    if suite == "table-1":
        wanted = {n for _, folders in TABLE_I_RECORDS.values() for n in folders}
        names = [n for n in names if n in wanted]
    bad = check_records({n: folder / n for n in names}, names)
    return folder, [n for n in names if n not in bad]


def _table_i_number(name: str) -> int | None:
    return next((k for k, (_, folders) in TABLE_I_RECORDS.items() if name in folders), None)


def _cfg(folder, d, n_vehicles, batch, contact="knife-edge"):
    return {
        "campaign": {"name": d.name, "batch": batch},
        "model": {"n_vehicles": n_vehicles, "f_max": 30.0, **contact_key(contact)},
        "ground": {"records": str(folder) if folder is not None else "", "duration_s": 30.0, "dt": 0.005},
        "scenarios": {"file": str((d / "scenarios.csv").resolve())},
        "_base": str(d),
    }


def record_suite_study(
    out="vbi_out/record-suite",
    *,
    records=None,
    suite: str = "table-1",
    pga_g: float | None = None,
    n_synthetic: int = 4,
    n_vehicles: int = 10,
    batch: int = 4,
    plot: bool = True,
    contact: str = "knife-edge",
) -> dict:
    """Figures 14 and 15 over the record suite, each record arriving as the first axle enters the deck.

    Arguments:
        out: the output folder (tables, figure, the campaign's folder).
        records: the records folder (default `$VBI_RECORDS` or `../shared/records`).
        suite: "table-1" (default: the paper's Table I as far as the folder holds it, `TABLE_I_RECORDS`) or
            "all" (every record of the folder that reads as three components).
        pga_g: None (default): each record at its recorded amplitude, the synthetic ones at 0.1 g; a PGA
            (g): every record scaled to it.
        n_synthetic: synthetic records added to the suite (seeds 0..n-1).
        n_vehicles: vehicles of the train.
        batch: the campaign's chunk size.
        plot: write the figure.
        contact: the wheel-rail contact model, "knife-edge" (the paper's) or "profile" (S1002 on 60E1 at
            1:40; the campaign's `[model] contact`).

    Returns:
        The summary (records used with their Table I numbers and horizontal PGAs, the ratios of the coupled
        to the bridge-only amplitudes, the largest peaks)."""
    d = out_dir(out)
    folder, names = _suite_names(records, suite)
    scaled = pga_g is not None
    rows = [{"record": n, "seed": 0, "pga_g": pga_g if scaled else math.nan, "scale": 1.0} for n in names]
    rows += [
        {"record": "synthetic", "seed": k, "pga_g": pga_g if scaled else 0.1, "scale": 1.0} for k in range(n_synthetic)
    ]
    scen = scenario_table(rows)
    scen.to_csv(d / "scenarios.csv", index=False)
    cfg = _cfg(folder, d, n_vehicles, batch, contact)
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
    pgas = []
    for _, r in scen.iterrows():
        m = scenario_motion(r, inputs, cache)
        pgas.append(float(np.max(np.abs(np.asarray(m.acc)[:2]))) / GRAVITY)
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
    table.insert(1, "table_i_number", [_table_i_number(str(n)) for n in table["record"]])
    table.insert(2, "horizontal_pga_g", pgas)
    table.to_csv(d / "figure14_15.csv", index=False)
    vs = [v for v in (1, 5, 10) if v <= n_vehicles]
    if plot:
        pyplot = plt()
        fig, ax = pyplot.subplots(3, 2, figsize=(13, 11))
        x = np.arange(len(table))
        for j, comp in enumerate(("vertical", "radial")):
            ax[0, j].plot(x, table[f"midspan_{comp}_amplitude_mm"], "o-", label="VBI (coupled)")
            ax[0, j].plot(x, table[f"bridge_only_{comp}_mm"], "s--", label="bridge only")
            ax[0, j].plot(x, table[f"with_0.3Q_{comp}_mm"], "^:", label="bridge + 0.3 Q_k")
            ax[0, j].set_ylabel(f"midspan {comp} total amplitude (mm)")
            ax[0, j].set_title(f"Figure 14: deck midpoint, {comp}", fontsize=9)
        panels = (
            ("car_acc_vertical", "peak car-body vertical acceleration (m/s$^2$)"),
            ("car_acc_lateral", "peak car-body radial acceleration (m/s$^2$)"),
            ("derailment", "peak derailment factor Q/P"),
            ("offload", "peak offload factor"),
        )
        for a, (metric, label) in zip(ax[1:].flat, panels):
            for v in vs:
                a.plot(x, table[f"{metric}_v{v}"], "o-", label=f"vehicle {v}")
            a.set_ylabel(label, fontsize=8)
            a.set_title("Figure 15: " + label.split(" (")[0], fontsize=9)
        amplitude = "recorded amplitudes" if not scaled else f"every record scaled to {pga_g:g} g"
        fig.suptitle(
            f"Record suite ({amplitude}); the earthquake strikes as the first axle enters the deck", fontsize=10
        )
        for a in ax.flat:
            a.set_xticks(x)
            a.set_xticklabels(table["label"].str.slice(0, 18), rotation=90, fontsize=6)
            a.legend(fontsize=7)
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        fig.savefig(d / "figure14_15_record_suite.png", dpi=110)
        pyplot.close(fig)
    summary = {
        "records": names,
        "suite": suite,
        "table_i_numbers": {n: _table_i_number(n) for n in names},
        "horizontal_pga_g": dict(zip(table["label"], table["horizontal_pga_g"])),
        "n_synthetic": n_synthetic,
        "pga_g": pga_g if scaled else "recorded",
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
    contact: str = "knife-edge",
) -> dict:
    """Figure 17: the earthquake striking when the train is at `n_positions` positions from the first axle at
    the deck entry to the last axle leaving it (arrival times spread over the passage), one record
    (default the K-NET stand-in for the paper's record; synthetic without records). `contact`: the wheel-rail
    contact model, "knife-edge" (the paper's) or "profile" (S1002 on 60E1 at 1:40; `[model] contact`)."""
    d = out_dir(out)
    folder, names = _suite_names(records)
    rec = record if record in names else "synthetic"
    cfg = _cfg(folder, d, n_vehicles, batch, contact)
    probe = prepare(cfg | {"scenarios": {"file": "x"}}, scenario_table([{}]))
    T = float(probe.system.passage_time())
    times = np.linspace(0.0, T, n_positions)
    scen = scenario_table([{"record": rec, "pga_g": pga_g, "seed": 13, "arrival_time_s": float(t)} for t in times])
    scen.to_csv(d / "scenarios.csv", index=False)
    df = run_campaign(cfg, d / "campaign", batch=batch)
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
