"""Shared pieces of the studies: where the recorded accelerograms are, output folders, figure style."""

from __future__ import annotations

import os
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .._constants import GRAVITY
from .._json import dumps
from ..ground import GroundMotion, synthetic_ground_motion

#: The paper's Figure 9 record (Nakagawa, HKD025, M4.2) is not available; the K-NET Chiba M4.2 record of
#: the shared set is the closest stand-in (same network, same magnitude). Its components are scaled to the
#: Nakagawa PGAs of the paper's Table I (no. 13: X 0.11 g, Y 0.10 g, Z 0.03 g), NS along X, EW along Y, UD
#: along Z, as the paper assigns them.
STAND_IN_RECORD = "KNET_2014-12-31_ChibaM4.2_CHB003"
NAKAGAWA_PGA_G = (0.11, 0.10, 0.03)
G = GRAVITY


def find_records_dir(records: str | os.PathLike | None = None) -> Path | None:
    """The folder of recorded accelerograms: `records` if given, else `$VBI_RECORDS`, else `../shared/records`
    next to the working directory or next to the source checkout; `None` when none exists (studies then use
    the synthetic generator)."""
    cands = []
    if records is not None:
        cands.append(Path(records))
    if os.environ.get("VBI_RECORDS"):
        cands.append(Path(os.environ["VBI_RECORDS"]))
    here = Path(__file__).resolve()
    cands += [
        Path.cwd().parent / "shared" / "records",
        Path.cwd() / "shared" / "records",
        here.parents[2].parent / "shared" / "records",
    ]
    for c in cands:
        if c.is_dir():
            return c
    return None


def paper_record(records=None, *, synthetic_seed: int = 13):
    """The ground motion for the paper's single-record analyses and a label saying which it is."""
    folder = find_records_dir(records)
    if folder is not None and (folder / STAND_IN_RECORD).is_dir():
        m = GroundMotion.from_folder(folder / STAND_IN_RECORD, swap_horizontals=True)
        raw = np.asarray(m.acc)
        # the record has a long quiet lead-in: start it at 5 % of the horizontal Arias intensity, so that
        # "the earthquake starts as the first vehicle enters the deck" brings the strong shaking then;
        # then scale each component to its Nakagawa PGA
        arias = np.cumsum(raw[0] ** 2 + raw[1] ** 2)
        i5 = int(np.searchsorted(arias, 0.05 * arias[-1]))
        acc = raw[:, i5:]
        acc = acc * (np.array(NAKAGAWA_PGA_G) * G / np.max(np.abs(acc), axis=1))[:, None]
        n_valid = int(m.n_valid) - i5
        m = GroundMotion(
            jnp.asarray(acc),
            m.dt,
            m.t_start,
            n_valid,
            names=m.names,
            sources=m.sources,
            label=m.label,
            notes=tuple(m.notes) + (f"lead-in of {i5 * float(m.dt):.2f} s cut (5 % Arias)",),
        )
        return m, (
            f"K-NET {STAND_IN_RECORD} scaled to the Nakagawa PGAs {NAKAGAWA_PGA_G} g, "
            f"from 5 % of its Arias intensity ({i5 * float(m.dt):.2f} s)"
        )
    m = synthetic_ground_motion(seed=synthetic_seed, pga=tuple(p * G for p in NAKAGAWA_PGA_G), duration=20.0)
    return m, f"synthetic Clough-Penzien record (seed {synthetic_seed}) at the Nakagawa PGAs {NAKAGAWA_PGA_G} g"


def contact_key(contact: str) -> dict:
    """A study campaign's `[model] contact` entry: {} for the knife-edge model (the configuration's default:
    a knife-edge study's configuration leaves the key out), else {"contact": `contact`}."""
    return {} if contact == "knife-edge" else {"contact": contact}


def out_dir(path) -> Path:
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def write_json(path: Path, obj) -> None:
    path.write_text(dumps(obj, indent=2) + "\n")  # valid JSON: NaN and inf written as null


def plt():
    # matplotlib loads here, for the studies that draw: a study without figures does not import it, and
    # the Agg backend is chosen before pyplot loads
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot
