"""Shared test helpers: where the shared material is, and small reference systems."""

from __future__ import annotations

import os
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
