"""The paper's coupled analyses (Section 3): the train-bridge interaction without earthquake (Figures 7-8)
and the seismic analysis of the interacting system (Figures 12, 13, 16), with the conventional bridge-only
analysis beside it for the damping effect of the train (Figure 14's three approaches, one record)."""

from __future__ import annotations

import dataclasses
import hashlib
import re
import time

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..bridge import BridgeSpec, bridge_seismic_response, deck_point_modes, modal_reduction
from ..bridge import traffic_mass_model
from .._progress import Stage
from .._status import status_text
from ..coupled import simulate
from ..metrics import SafetyLimits, derailment_factor, offload_factor, worst_wheel
from ..scenario import BridgeCase, Case, contact_description
from ._bridge import _plot_shapes
from ._common import out_dir, paper_record, plt, write_json

#: The paper's stated values (Section 3.1 and 3.3).
PAPER_VALUES = {
    "peak_derailment_factor": (0.15, "Section 3.1, no earthquake"),
    "peak_offload_factor": (0.12, "Section 3.1, no earthquake"),
    "peak_deck_vertical_mm": (0.50, "Figure 8: 0.50 mm half loaded (t = 3.1 s), 0.47 mm fully loaded (t = 6.2 s)"),
    "midspan_radial_mm_at_6.2s": (2.22, "Figure 8(f), effective stiffness"),
    "midspan_vertical_mm_at_6.2s": (-0.47, "Figure 8(e), effective stiffness"),
}


def _en14363_summary(res) -> dict:
    """The EN 14363-style evaluation of the run beside the paper's peaks (see docs/safety_evaluation.md):
    `peak_derailment_factor_en14363` (max of the 2 m sliding mean of Y/Q from the 20 Hz low-passed wheel
    forces; `_per_vehicle`, and the `_vehicle` and `_wheel` (1-based), the wheel's `wheel_name` (`_where`),
    `_time_s` and `_position_m` (track arc length from the deck entry) of the peak),
    `peak_offload_factor_sliding_mean` (the offload factor's 2 m sliding mean, our choice; `_per_vehicle`),
    `flange_climb` (a wheel above Nadal's limit over more than 2 m), `nadal_limit`, `nadal_distance_max_m`."""
    sd = res.en14363
    if sd is None:
        return {}
    w = worst_wheel(sd)
    return {
        "peak_derailment_factor_en14363": w["value"],
        "peak_derailment_factor_en14363_per_vehicle": [float(x) for x in np.asarray(sd.yq).max(axis=1)],
        "peak_derailment_factor_en14363_vehicle": w["vehicle"] + 1,
        "peak_derailment_factor_en14363_wheel": w["wheel"] + 1,
        "peak_derailment_factor_en14363_where": wheel_name(w["vehicle"] + 1, w["wheel"] + 1),
        "peak_derailment_factor_en14363_time_s": w["time_s"],
        "peak_derailment_factor_en14363_position_m": w["position_m"],
        "peak_offload_factor_sliding_mean": float(np.max(sd.offload)),
        "peak_offload_factor_sliding_mean_per_vehicle": [float(x) for x in np.asarray(sd.offload).max(axis=1)],
        "flange_climb": bool(np.any(sd.flange_climb)),
        "nadal_limit": float(sd.nadal_limit),
        "nadal_distance_max_m": float(np.max(sd.nadal_distance)),
    }


def _peaks_summary(system, res) -> dict:
    """The paper's peaks (instantaneous maxima) of a coupled run, then `_en14363_summary`'s beside them. Each
    is the train's (the largest over its vehicles), with the vehicle or wheel that reached it (`_vehicle`,
    `_wheel`, 1-based, and `_where`, its `wheel_name`) and, for the per-vehicle peaks, every vehicle's
    (`_per_vehicle`)."""
    pk = res.peaks
    return {
        "peak_derailment_factor": float(np.max(pk.derailment)),
        "peak_offload_factor": float(np.max(pk.offload)),
        "peak_midspan_vertical_mm": float(
            max(abs(float(pk.midspan_vertical_max)), abs(float(pk.midspan_vertical_min))) * 1e3
        ),
        "peak_midspan_radial_mm": float(
            max(abs(float(pk.midspan_radial_max)), abs(float(pk.midspan_radial_min))) * 1e3
        ),
        "total_amplitude_midspan_vertical_mm": float(
            (abs(float(pk.midspan_vertical_max)) + abs(float(pk.midspan_vertical_min))) * 1e3
        ),
        "total_amplitude_midspan_radial_mm": float(
            (abs(float(pk.midspan_radial_max)) + abs(float(pk.midspan_radial_min))) * 1e3
        ),
        "peak_deck_vertical_mm": float(pk.deck_vertical) * 1e3,
        **_train_peak("peak_carbody_acc_vertical", pk.car_acc_vertical, "_ms2"),
        **_train_peak("peak_carbody_acc_lateral", pk.car_acc_lateral, "_ms2"),
        "peak_derailment_factor_per_vehicle": [float(x) for x in np.asarray(pk.derailment).max(axis=1)],
        "peak_offload_factor_per_vehicle": [float(x) for x in np.asarray(pk.offload).max(axis=1)],
        "min_wheel_load_kN": float(np.min(pk.min_wheel_load)) / 1e3,
        "max_constraint_residual_m": float(pk.max_gap),
        "max_adjacent_vehicle_relative_displacement_m": float(pk.adjacent_relative),
        "status": status_text(res.status),
        "contact_loss_time_s": float(res.contact_loss_time),
        "n_vehicles": system.n_vehicles,
        "n_modes": system.n_modes,
        **{
            f"peak_{k}_factor_{what}": vk[i]
            for k, vk in critical_wheels(res).items()
            for i, what in enumerate(("vehicle", "wheel"))
        },
        **{f"peak_{k}_factor_where": wheel_name(*vk) for k, vk in critical_wheels(res).items()},
        **_en14363_summary(res),
    }


def _train_peak(key: str, per_vehicle, unit: str) -> dict:
    """The train's peak of a per-vehicle peak (`key` + `unit`), its vehicle (`key` + "_vehicle", 1-based, the
    first of equal ones) and every vehicle's (`key` + "_per_vehicle" + `unit`)."""
    v = np.asarray(per_vehicle, dtype=float)
    i = int(np.nanargmax(np.where(np.isfinite(v), v, -np.inf)))
    return {
        f"{key}{unit}": float(v[i]),
        f"{key}_vehicle": i + 1,
        f"{key}_per_vehicle{unit}": [float(x) for x in v],
    }


def wheel_name(vehicle: int, wheel: int) -> str:
    """A wheel by its place: vehicle and wheel 1-based (wheel k = 2 (wheelset - 1) + side + 1, side 0 the
    left wheel, on the +y side), e.g. "vehicle 7, wheelset 3, right wheel"."""
    return f"vehicle {vehicle}, wheelset {(wheel - 1) // 2 + 1}, {'left' if (wheel - 1) % 2 == 0 else 'right'} wheel"


def wheel_column(vehicle: int, wheel: int) -> str:
    """`wheel_name`'s wheel as a column name, e.g. "vehicle7_wheelset3_right" (vehicle and wheel 1-based)."""
    return f"vehicle{vehicle}_wheelset{(wheel - 1) // 2 + 1}_{'left' if (wheel - 1) % 2 == 0 else 'right'}"


#: `wheel_column`'s name read back: vehicle, wheelset, side
_WHEEL_COLUMN = re.compile(r"vehicle(\d+)_wheelset(\d+)_(left|right)")


def _wheel_of_column(column: str) -> tuple[int, int]:
    """(vehicle, wheel), 1-based, of a column that names a wheel as `wheel_column` does."""
    m = _WHEEL_COLUMN.search(column)
    return int(m.group(1)), 2 * (int(m.group(2)) - 1) + (1 if m.group(3) == "left" else 2)


def critical_wheels(res) -> dict:
    """The wheel that reached the run's largest derailment factor and the one that reached its largest
    offload factor (from the in-loop peaks, every step): {"derailment": (vehicle, wheel), "offload": ...},
    1-based."""
    out = {}
    for key, a in (("derailment", res.peaks.derailment), ("offload", res.peaks.offload)):
        a = np.asarray(a, dtype=float)
        v, k = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(a), a, -np.inf))), a.shape)
        out[key] = (int(v) + 1, int(k) + 1)
    return out


def _history_frame(res, system=None) -> pd.DataFrame:
    """The saved histories as a table, vehicles and wheels named as `wheel_name` does: the deck midspan,
    each vehicle's car-body accelerations (`vehicle{v}_carbody_acc_vertical_ms2`, `_lateral_ms2`), the
    forces on the leading left wheel of vehicle 1 (`vehicle1_wheelset1_left_normal_kN`, `_lateral_kN`); with
    `system`, also the derailment factor Q/P and the offload factor of the critical wheels
    (`critical_wheels`), columns `derailment_` and `offload_` + `wheel_column` (e.g.
    `derailment_vehicle7_wheelset3_right`; sampled as the history is; the peaks are every step's)."""
    h = res.history
    df = pd.DataFrame(
        {
            "time_s": np.asarray(h["time_s"]),
            "midspan_vertical_mm": np.asarray(h["midspan_vertical_m"]) * 1e3,
            "midspan_radial_mm": np.asarray(h["midspan_radial_m"]) * 1e3,
        }
    )
    acc_v, acc_l = np.asarray(h["car_acc_vertical"]), np.asarray(h["car_acc_lateral"])
    P, Q = np.asarray(h["wheel_load"]), np.asarray(h["lateral_force"])
    for j in range(acc_v.shape[1]):
        df[f"vehicle{j + 1}_carbody_acc_vertical_ms2"] = acc_v[:, j]
        df[f"vehicle{j + 1}_carbody_acc_lateral_ms2"] = acc_l[:, j]
    # the paper's Figure 16 (e, f): the inner wheel of vehicle 1's leading wheelset (the paper's "wheel 2"),
    # the left one on this left-hand curve
    lead = wheel_column(1, 1)
    df[f"{lead}_normal_kN"] = P[:, 0, 0] / 1e3
    df[f"{lead}_lateral_kN"] = Q[:, 0, 0] / 1e3
    if system is not None:
        crit = critical_wheels(res)
        v, k = crit["derailment"]
        df[f"derailment_{wheel_column(v, k)}"] = np.asarray(derailment_factor(Q[:, v - 1, k - 1], P[:, v - 1, k - 1]))
        v, k = crit["offload"]
        P0 = float(system.train.vehicle.nominal_wheel_load)
        df[f"offload_{wheel_column(v, k)}"] = np.asarray(offload_factor(P[:, v - 1, k - 1], P0))
    return df


def _shapes(system, res, times) -> pd.DataFrame:
    t = np.asarray(res.history["time_s"])
    qb = np.asarray(res.history["qb"])
    s = np.asarray(system.deck_grid)
    phi = np.asarray(jax.vmap(lambda x: deck_point_modes(system.modal, x))(jnp.asarray(s)))  # (ng, m, 4)
    rows = []
    for tt in times:
        i = int(np.argmin(np.abs(t - tt)))
        d = np.einsum("gmc,m->gc", phi, qb[i])
        rows.append(pd.DataFrame({"time_s": t[i], "s_m": s, "vertical_mm": d[:, 2] * 1e3, "radial_mm": -d[:, 1] * 1e3}))
    return pd.concat(rows, ignore_index=True)


def _study_case(case: Case | None, spec: BridgeSpec | None, stiffness: str) -> Case:
    """The case a study runs: `case` as given (its bridge's stiffness its file's), else the default vehicle on
    `spec` (default the reference bridge) in the stiffness case `stiffness`."""
    if case is not None:
        return case
    return Case(bridge=BridgeCase((BridgeSpec() if spec is None else spec).replace(stiffness=stiffness)))


def _run(case, motion, *, speed_kmh, n_vehicles, dt, irregularity_seed, f_max, save_every, progress=False):
    key = repr((case.bridge, case.vehicle_source, case.contact, n_vehicles, f_max))
    with Stage("set-up: bridge FE model, modes, train and track", key=f"study-setup:{_h(key)}", enabled=progress):
        system = dataclasses.replace(case, speed_kmh=speed_kmh).coupled_system(
            n_vehicles=n_vehicles, f_max=f_max, irregularity_seed=irregularity_seed
        )
    t0 = time.perf_counter()
    run_key = repr((key, speed_kmh, dt, save_every, motion is None))
    with Stage("coupled run: compiling, then the passage", key=f"study-run:{_h(run_key)}", enabled=progress):
        res = simulate(system, motion, dt=dt, save_every=save_every)
        jax.block_until_ready(res.status)
    return system, res, time.perf_counter() - t0


def _stiffness(case: Case) -> str:
    return "imported" if case.bridge.imported is not None else case.bridge.spec.stiffness


def _h(text: str) -> str:
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def no_earthquake_study(
    out="vbi_out/no-earthquake",
    *,
    stiffness: str = "effective",
    speed_kmh: float = 120.0,
    n_vehicles: int = 10,
    dt: float | None = None,
    irregularity_seed: int = 0,
    f_max: float = 30.0,
    spec: BridgeSpec | None = None,
    case: Case | None = None,
    plot: bool = True,
) -> dict:
    """Figures 7-8: 10 vehicles at 120 km/h over the reference bridge, no earthquake. Writes histories, the
    deformed shapes at t = 1.1, 3.1, 6.2 s, a comparison with the paper's stated values, and figures. The
    summary's `peak_derailment_factor` and `peak_offload_factor` are the paper's instantaneous maxima; beside
    them the EN 14363-style keys of `_en14363_summary` (`peak_derailment_factor_en14363`, ...). `case`: a
    user's `vbi_jax.scenario.Case` (its bridge and vehicle, at `speed_kmh`) instead of `spec` and
    `stiffness`."""
    case = _study_case(case, spec, stiffness)
    d = out_dir(out)
    system, res, wall = _run(
        case,
        None,
        speed_kmh=speed_kmh,
        n_vehicles=n_vehicles,
        dt=dt,
        irregularity_seed=irregularity_seed,
        f_max=f_max,
        save_every=2,
    )
    summary = {
        "case": case.label(),
        "stiffness": _stiffness(case),
        "contact_model": case.contact_model,
        "contact": contact_description(case),
        "speed_kmh": speed_kmh,
        **_peaks_summary(system, res),
        "wall_time_s": wall,
    }
    hist = _history_frame(res, system)
    hist.to_csv(d / "histories.csv", index=False)
    shapes = _shapes(system, res, (1.1, 3.1, 6.2))
    shapes.to_csv(d / "deformed_shapes.csv", index=False)
    mid = shapes.iloc[(shapes.s_m - float(system.modal.length) / 2).abs().groupby(shapes.time_s).idxmin().to_numpy()]
    at62 = mid[np.isclose(mid.time_s, 6.2, atol=0.006)]
    if len(at62):
        summary["midspan_vertical_mm_at_6.2s"] = float(at62.vertical_mm.iloc[0])
        summary["midspan_radial_mm_at_6.2s"] = float(at62.radial_mm.iloc[0])
    comp = [
        {"metric": k, "vbi_jax": summary.get(k), "paper": v, "paper_source": src}
        for k, (v, src) in PAPER_VALUES.items()
    ]
    pd.DataFrame(comp).to_csv(d / "comparison_with_paper.csv", index=False)
    summary["comparison_with_paper"] = comp
    if plot:
        _plot_histories(hist, d / "figure07_no_earthquake.png", "No earthquake")
        _plot_shape_snapshots(shapes, d / "figure08_deformed_shapes.png")
    write_json(d / "summary.json", summary)
    return summary


def coupled_seismic_study(
    out="vbi_out/coupled-seismic",
    *,
    records=None,
    motion=None,
    t_eq: float = 0.0,
    stiffness: str = "effective",
    speed_kmh: float = 120.0,
    n_vehicles: int = 10,
    dt: float | None = None,
    irregularity_seed: int = 0,
    f_max: float = 30.0,
    spec: BridgeSpec | None = None,
    case: Case | None = None,
    plot: bool = True,
    conventional: bool = True,
    progress: bool = False,
) -> dict:
    """Figures 12, 13, 16 (and one record of Figure 14): the coupled seismic analysis, the earthquake
    striking at `t_eq` (s) after the first axle enters the deck (0: as it enters, as in the paper). The
    paper's Nakagawa record is replaced by `paper_record` (a Table I-magnitude K-NET record scaled to the
    Nakagawa PGAs, or the synthetic generator). Beside it, the conventional bridge-only analysis with and
    without 0.3 Q_k, for the damping effect of the running train on the deck (`conventional=False` skips
    them). `progress`: show each stage (set-up, compilation and run, the bridge-only analyses, figures) with
    its elapsed time and the time probably left. `case`: a user's `vbi_jax.scenario.Case` (its bridge and
    vehicle, at `speed_kmh`) instead of `spec` and `stiffness`."""
    case = _study_case(case, spec, stiffness)
    d = out_dir(out)
    label = motion.label if motion is not None and motion.label else "the ground motion passed in"
    if motion is None:
        motion, label = paper_record(records)
    motion = motion.without_metadata().with_arrival(t_eq)
    system, res, wall = _run(
        case,
        motion,
        speed_kmh=speed_kmh,
        n_vehicles=n_vehicles,
        dt=dt,
        irregularity_seed=irregularity_seed,
        f_max=f_max,
        save_every=2,
        progress=progress,
    )
    summary = {
        "record": label,
        "t_eq_s": t_eq,
        "case": case.label(),
        "stiffness": _stiffness(case),
        "contact_model": case.contact_model,
        "contact": contact_description(case),
        "speed_kmh": speed_kmh,
        **_peaks_summary(system, res),
        "wall_time_s": wall,
    }
    hist = _history_frame(res, system)
    hist.to_csv(d / "histories.csv", index=False)
    shapes = _shapes(system, res, (1.1, 3.1, 6.2))
    shapes.to_csv(d / "deformed_shapes.csv", index=False)
    # Figure 14 for this record: total midspan amplitude, three approaches (over the same window)
    if conventional:
        t_end = float(system.passage_time())
        with Stage(
            "bridge-only analyses (without and with 0.3 Q_k)",
            key=f"study-conventional:{_h(repr((case.bridge, f_max)))}",
            enabled=progress,
        ):
            model = case.bridge.fe_model()
            track = case.bridge.spec.track  # an imported model's track is the case's, not in its matrices
            loaded = traffic_mass_model(model, lateral=-track.outward_offset, height=track.rail_height)
            conv = {}
            for key, mdl in (("bridge_only", model), ("bridge_with_0.3Q", loaded)):
                r = bridge_seismic_response(modal_reduction(mdl, f_max=f_max), motion, t_end=t_end)
                conv[key] = r.peaks
        summary["total_amplitude_mm"] = {
            "vbi": {
                "vertical": summary["total_amplitude_midspan_vertical_mm"],
                "radial": summary["total_amplitude_midspan_radial_mm"],
            },
            **{
                k: {
                    "vertical": v["total_amplitude_midspan_vertical_mm"],
                    "radial": v["total_amplitude_midspan_radial_mm"],
                }
                for k, v in conv.items()
            },
        }
    if plot:
        with Stage("figures", key="study-figures", enabled=progress):
            _plot_histories(hist, d / "figure12_16_coupled_seismic.png", f"Coupled seismic ({label})", last=True)
            _plot_shape_snapshots(shapes, d / "figure13_deformed_shapes.png")
    write_json(d / "summary.json", summary)
    return summary


def _limit_lines(ax, value, label, both=False):
    kw = dict(color="tab:red", ls="--", lw=0.9)
    ax.axhline(value, label=label, **kw)
    if both:
        ax.axhline(-value, **kw)


def _plot_histories(hist, path, title, last=False):
    """Deck midspan, car bodies (vehicle 1 and, with `last`, the last one) with the comfort limits, the
    critical wheels' Q/P and offload factor with the safety limits (car and wheel named), and the wheel
    forces of the paper's Figure 16 (e, f)."""
    lim = SafetyLimits()
    pyplot = plt()
    cars = [1] + (
        [int(c.split("_")[0][len("vehicle") :]) for c in hist.columns if c.endswith("_carbody_acc_vertical_ms2")][-1:]
        if last
        else []
    )
    fig, ax = pyplot.subplots(4, 2, figsize=(11, 10.5))
    ax[0, 0].plot(hist.time_s, hist.midspan_vertical_mm, lw=0.8)
    ax[0, 0].set_ylabel("midspan vertical (mm)")
    ax[0, 1].plot(hist.time_s, hist.midspan_radial_mm, lw=0.8)
    ax[0, 1].set_ylabel("midspan radial (mm)")
    for c in sorted(set(cars)):
        ax[1, 0].plot(hist.time_s, hist[f"vehicle{c}_carbody_acc_vertical_ms2"], lw=0.6, label=f"vehicle {c}")
        ax[1, 1].plot(hist.time_s, hist[f"vehicle{c}_carbody_acc_lateral_ms2"], lw=0.6, label=f"vehicle {c}")
    _limit_lines(ax[1, 0], lim.car_body_acc_vertical, f"limit +/-{lim.car_body_acc_vertical:g} m/s2", both=True)
    _limit_lines(ax[1, 1], lim.car_body_acc_lateral, f"limit +/-{lim.car_body_acc_lateral:g} m/s2", both=True)
    ax[1, 0].set_ylabel("car body vertical (m/s2)")
    ax[1, 1].set_ylabel("car body lateral (m/s2)")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].legend(fontsize=7)
    for a, prefix, limit, label in (
        (ax[2, 0], "derailment_vehicle", lim.derailment_factor, "derailment factor Q/P"),
        (ax[2, 1], "offload_vehicle", lim.offload_factor, "offload factor dP/P0"),
    ):
        col = next((c for c in hist.columns if c.startswith(prefix)), None)
        if col is None:
            a.set_visible(False)
            continue
        v, k = _wheel_of_column(col)
        a.plot(hist.time_s, hist[col], lw=0.6, label="critical wheel")
        _limit_lines(a, limit, f"limit {limit:g}")
        a.set_ylabel(label)
        a.set_title(f"critical wheel: {wheel_name(v, k)}", fontsize=8)
        a.legend(fontsize=7)
    lead = wheel_column(1, 1)
    ax[3, 0].plot(hist.time_s, hist[f"{lead}_normal_kN"], lw=0.6)
    ax[3, 0].set_ylabel("wheel normal force (kN)")
    ax[3, 0].set_title(f"{wheel_name(1, 1)} (the paper's Figure 16)", fontsize=8)
    ax[3, 1].plot(hist.time_s, hist[f"{lead}_lateral_kN"], lw=0.6)
    ax[3, 1].set_ylabel("wheel lateral force (kN)")
    ax[3, 1].set_title(f"{wheel_name(1, 1)} (the paper's Figure 16)", fontsize=8)
    for a in ax[-1]:
        a.set_xlabel("time (s), 0 = first axle on the deck")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot.close(fig)


def _plot_shape_snapshots(shapes, path):
    # the bridge study's plot, in mm
    sh = shapes.assign(vertical_m=shapes.vertical_mm * 1e-3, radial_m=shapes.radial_mm * 1e-3)
    _plot_shapes(sh, sorted(sh.time_s.unique()), path)
