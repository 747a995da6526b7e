"""Errors raised at set-up time, before any compute starts.

The jitted core never raises; it reports a status. Everything that reads user input (files, TOML, Python
objects) validates it first and raises one of these, naming the file, field or value and what was expected.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path


class VbiInputError(ValueError):
    """Bad user input: names the source (file or object), the field, the value and what was expected."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        prefix = ""
        if source is not None:
            prefix += f"{source}: "
        if field is not None:
            prefix += f"{field}: "
        super().__init__(prefix + message)


def check_finite(value, field: str, *, source: str | None = None) -> float:
    """Return `value` as float, raising `VbiInputError` unless it is a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a number, got {value!r}", source=source, field=field) from None
    if not math.isfinite(v):
        raise VbiInputError(f"expected a finite number, got {value!r}", source=source, field=field)
    return v


def check_positive(value, field: str, *, source: str | None = None, allow_zero: bool = False) -> float:
    """Return `value` as float, raising `VbiInputError` unless it is finite and > 0 (>= 0 if allowed)."""
    v = check_finite(value, field, source=source)
    if allow_zero:
        if v < 0:
            raise VbiInputError(f"expected a value >= 0, got {v!r}", source=source, field=field)
    elif v <= 0:
        raise VbiInputError(f"expected a value > 0, got {v!r}", source=source, field=field)
    return v


def check_positive_int(value, field: str, source: str | None = None) -> int:
    """`value` as an int >= 1 (an integral float is accepted), else `VbiInputError` naming `field`."""
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a positive integer, got {value!r}", source=source, field=field) from None
    if v < 1 or v != value:
        raise VbiInputError(f"expected a positive integer, got {value!r}", source=source, field=field)
    return v


def read_toml(path, what: str = "configuration") -> dict:
    """The TOML file at `path` as a dict; a missing file or bad TOML raises `VbiInputError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise VbiInputError(f"{what} file not found", source=str(p))
    try:
        return tomllib.loads(p.read_text())
    except Exception as exc:
        raise VbiInputError(f"not valid TOML: {exc}", source=str(p)) from None
