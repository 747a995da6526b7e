"""Shared test helpers: where the shared material is, and small reference systems (the small test bridge,
its coupled system and ground motion)."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest

from vbi_jax.bridge import BridgeSpec
from vbi_jax.coupled import CoupledSystem, build_coupled_system
from vbi_jax.ground import GroundMotion, synthetic_ground_motion

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("VBI_SHARED", REPO.parent / "shared"))
RECORDS = SHARED / "records"


#: Set to 1 where the records must be there (CI, which has ../shared): a test that needs them then fails
#: instead of skipping, so that a moved or missing folder cannot pass the suite unnoticed. Unset or 0: skip.
REQUIRE_RECORDS = "VBI_REQUIRE_RECORDS"


def records_required() -> bool:
    """Whether `$VBI_REQUIRE_RECORDS` asks for the records: "1" yes; unset, empty or "0" no; anything else
    fails the test (a typo must not quietly turn the requirement off)."""
    value = os.environ.get(REQUIRE_RECORDS, "").strip()
    if value not in ("", "0", "1"):
        pytest.fail(f"{REQUIRE_RECORDS}: expected 0 or 1, got {value!r}", pytrace=False)
    return value == "1"


def records_dir() -> Path:
    """The shared accelerogram folder. When it is absent: skip the test cleanly, or fail it when
    `$VBI_REQUIRE_RECORDS` is 1."""
    if not RECORDS.is_dir():
        reason = f"{RECORDS} (../shared/records, or $VBI_SHARED/records) is not present on this machine"
        if records_required():
            pytest.fail(f"{reason}, and {REQUIRE_RECORDS}=1 requires it", pytrace=False)
        pytest.skip(reason)
    return RECORDS


def rel_err(a, b) -> float:
    """|a - b| / |b|."""
    return abs(float(a) - float(b)) / abs(float(b))


def tiny_campaign_toml(name: str = "tiny", batch: int | None = 3, mode: str | None = None, n_vehicles: int = 1) -> str:
    """A campaign configuration on a tiny model (`n_vehicles` (1), modes to 8 Hz, 6 m deck elements, 10 m
    of approach; synthetic records of 4 s at 10 ms; runs to t = 0.6 s), scenarios from `scenarios.csv`
    beside it, in chunks of `batch` (None: the default), run in `mode` (None: the default)."""
    line = f'mode = "{mode}"' if mode else ""
    batch_line = f"batch = {batch}" if batch is not None else ""
    return textwrap.dedent(f"""
        [campaign]
        name = "{name}"
        {batch_line}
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


#: The small test bridge: the reference bridge's layout, sections and curve on a coarse mesh (deck elements
#: of at most 6 m, 4 elements per pier).
SMALL_BRIDGE = BridgeSpec(max_deck_element=6.0, pier_elements=4)


def small_bridge_system(*, n_vehicles: int, n_modes: int | None, approach_length: float, **options) -> CoupledSystem:
    """The coupled system of the small test bridge (`SMALL_BRIDGE`).

    **Arguments:**

    - `n_vehicles`: vehicles of the train.
    - `n_modes`: bridge modes kept (None with `modal=` given in `options`).
    - `approach_length`: track before the deck (m).
    - `options`: any other keyword of `build_coupled_system` (`irregularity`, `modal`, `speed`, ...).

    **Returns:** `build_coupled_system(SMALL_BRIDGE, n_vehicles=..., n_modes=..., approach_length=...,
    **options)`.
    """
    return build_coupled_system(
        SMALL_BRIDGE, n_vehicles=n_vehicles, n_modes=n_modes, approach_length=approach_length, **options
    )


def small_bridge_motion(*, seed: int, duration: float, **options) -> GroundMotion:
    """The synthetic ground motion of the small-bridge tests.

    **Arguments:**

    - `seed`: the generator's seed.
    - `duration`: length of the record (s).
    - `options`: any other keyword of `synthetic_ground_motion` (`dt` in s, `pga_horizontal` in m/s^2, ...).

    **Returns:** `synthetic_ground_motion(seed=seed, duration=duration, **options)`.
    """
    return synthetic_ground_motion(seed=seed, duration=duration, **options)
