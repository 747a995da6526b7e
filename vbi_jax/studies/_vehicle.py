"""The train on the embankment: 120 km/h on the curved, canted embankment, with
and without irregularities, with and without ground shaking."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..bridge import BridgeSpec
from ..track import Track, sample_irregularity
from ..scenario import ContactCase
from ..vehicle import Train, VehicleParameters, embankment_summary, simulate_embankment, vehicle_parameters
from ._common import out_dir, paper_record, plt, write_json


def embankment_study(
    out="vbi_out/embankment",
    *,
    records=None,
    speed_kmh: float = 120.0,
    radius: float = 750.0,
    cant: float = 0.105,
    vehicle: str | VehicleParameters = "crh380a",
    duration: float = 3.0,
    seed: int = 0,
    hunting: bool = True,
    plot: bool = True,
    contact: str | ContactCase = "knife-edge",
) -> dict:
    """One vehicle at `speed_kmh` on the embankment: the headline numbers of `embankment_summary` (static
    wheel load, balance speed, net lateral track force at the balance speed, hunting speed, peak Q/P and
    offload with irregularities) and four runs of `duration` s (smooth / irregular x no earthquake /
    earthquake: the paper's record stand-in from `paper_record`, or the synthetic generator), plotted.

    Each case carries the paper's instantaneous peaks (`peak_derailment_factor`, `peak_offload_factor`) and,
    beside them, the same run evaluated as EN 14363 does (`vbi_jax.metrics.EN14363Evaluation` defaults):
    `peak_derailment_factor_en14363` (max of the 2 m sliding mean of Y/Q from the 20 Hz low-passed wheel
    forces), `peak_offload_factor_sliding_mean` (the offload factor's 2 m sliding mean, our choice: EN 14363
    has no running criterion for it), `flange_climb` (a wheel's low-passed Y/Q above Nadal's limit over more
    than 2 m); the summary's headline numbers have the same keys (see `embankment_summary`).

    `vehicle`: a shipped set's name (`vbi_jax.vehicle.vehicle_parameters`) or a `VehicleParameters` (a
    vehicle file's: `vbi_jax.scenario.read_vehicle_file`). `contact`: the wheel-rail contact model,
    "knife-edge" (the paper's) or "profile" (S1002 wheels on 60E1 rails at 1:40,
    `vbi_jax.vehicle.with_profile_contact`), or a `vbi_jax.scenario.ContactCase` (a vehicle file's profiles
    and geometry); the summary names it as `contact_model`, with its `contact` record (the profiles with
    their digests, the geometry)."""
    if not isinstance(contact, ContactCase):
        contact = ContactCase().with_model(contact, source="embankment", field="contact")
    d = out_dir(out)
    params = vehicle_parameters(vehicle) if isinstance(vehicle, str) else vehicle
    params = contact.vehicle(params)
    summary = embankment_summary(
        speed_kmh=speed_kmh, radius=radius, cant=cant, vehicle=params, seed=seed, duration=duration, hunting=hunting
    )
    motion, label = paper_record(records)
    motion = motion.without_metadata()
    irr = sample_irregularity(seed, n_terms=256)
    train = Train.make(params, n_vehicles=1, speed=speed_kmh / 3.6)
    # the ground motion's axes as on the bridge: global X along the track at the reference deck's midpoint
    heading = 0.5 * BridgeSpec().length
    rows, runs = [], {}
    for rough in (False, True):
        track = Track.curve(radius, cant, irregularity=irr if rough else None)
        for quake in (False, True):
            h = simulate_embankment(
                train,
                track,
                duration=duration,
                motion=motion if quake else None,
                save_every=5,
                heading_reference_s=heading,
            )
            key = f"{'irregular' if rough else 'smooth'}_{'earthquake' if quake else 'no_earthquake'}"
            runs[key] = h
            pk = h["peaks"]
            rows.append(
                {
                    "case": key,
                    "peak_derailment_factor": pk["derailment_factor"],
                    "peak_offload_factor": pk["offload_factor"],
                    "peak_car_acc_vertical": pk["car_acc_vertical"],
                    "peak_car_acc_lateral": pk["car_acc_lateral"],
                    "min_wheel_load_kN": pk["min_wheel_load"] / 1e3,
                    "loss_of_contact": pk["loss_of_contact"],
                    "peak_derailment_factor_en14363": pk["derailment_factor_en14363"],
                    "peak_offload_factor_sliding_mean": pk["offload_factor_sliding_mean"],
                    "flange_climb": pk["flange_climb"],
                }
            )
    table = pd.DataFrame(rows)
    table.to_csv(d / "embankment_cases.csv", index=False)
    summary["ground_motion"] = label
    summary["contact_model"] = contact.model
    summary["contact"] = contact.description()
    summary["cases"] = rows
    if plot:
        pyplot = plt()
        fig, ax = pyplot.subplots(3, 1, figsize=(9, 7), sharex=True)
        for key, h in runs.items():
            t = np.asarray(h["t"])
            ax[0].plot(t, np.asarray(h["car_acc_lateral"])[:, 0], lw=0.7, label=key)
            ax[1].plot(t, np.asarray(h["car_acc_vertical"])[:, 0], lw=0.7)
            ax[2].plot(t, np.asarray(h["derailment_factor"])[:, 0].max(axis=-1), lw=0.7)
        ax[0].set_ylabel("car lateral (m/s2)")
        ax[1].set_ylabel("car vertical (m/s2)")
        ax[2].set_ylabel("max Q/P")
        ax[2].set_xlabel("t (s)")
        ax[0].legend(fontsize=7)
        fig.suptitle(f"One vehicle at {speed_kmh:g} km/h on the embankment (R = {radius:g} m)")
        fig.tight_layout()
        fig.savefig(d / "embankment.png", dpi=110)
        pyplot.close(fig)
    write_json(d / "summary.json", summary)
    return summary
