"""Shared test helpers: where the shared material is, and small reference systems."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("VBI_SHARED", REPO.parent / "shared"))
RECORDS = SHARED / "records"


def records_dir() -> Path:
    """The shared accelerogram folder, or skip the test cleanly when it is absent."""
    if not RECORDS.is_dir():
        pytest.skip("../shared/records is not present on this machine")
    return RECORDS


def rel_err(a, b) -> float:
    """|a - b| / |b|."""
    return abs(float(a) - float(b)) / abs(float(b))


def tiny_campaign_toml(name: str = "tiny", batch: int = 3, mode: str | None = None, n_vehicles: int = 1) -> str:
    """A campaign configuration on a tiny model (`n_vehicles` (1), modes to 8 Hz, 6 m deck elements, 10 m
    of approach; synthetic records of 4 s at 10 ms; runs to t = 0.6 s), scenarios from `scenarios.csv`
    beside it, in chunks of `batch`, run in `mode` (None: the default)."""
    line = f'mode = "{mode}"' if mode else ""
    return textwrap.dedent(f"""
        [campaign]
        name = "{name}"
        batch = {batch}
        {line}

        [model]
        n_vehicles = {n_vehicles}
        f_max = 8.0
        max_deck_element = 6.0
        pier_elements = 4
        approach_length = 10.0

        [ground]
        duration_s = 4.0
        dt = 0.01

        [scenarios]
        file = "scenarios.csv"

        [run]
        t_end = 0.6
        """)
