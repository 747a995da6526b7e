"""The registry of verification cases, one checked quantity (`CaseResult`, `check`) and `run_verification`.

A case is a function returning one `CaseResult` or a list of them; the case modules of this package
register theirs at import (`register_case`), in the order `vbi-jax verify` runs them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pandas as pd

from .._errors import VbiInputError, check_positive


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """One checked quantity.

    - `case`: name of the check (e.g. "moving-force alpha=0.300").
    - `computed`, `reference`: the solver's value and the independent reference, in `unit`.
    - `tolerance`: on `error`; `error` is |computed - reference| / |reference| (relative) when `relative`,
      else |computed - reference| (absolute, e.g. for a reference of 0).
    - `passed`: error <= tolerance (and finite).
    - `group`: the registered case that produced it; `note`: what the reference is."""

    case: str
    computed: float
    reference: float
    tolerance: float
    error: float
    passed: bool
    relative: bool = True
    unit: str = "-"
    note: str = ""
    group: str = ""


def check(
    case: str,
    computed: float,
    reference: float,
    tolerance: float,
    *,
    relative: bool = True,
    unit: str = "-",
    note: str = "",
    group: str = "",
) -> CaseResult:
    """A `CaseResult` comparing `computed` with `reference` (relative error unless `relative=False`)."""
    c, r = float(computed), float(reference)
    tol = check_positive(tolerance, "tolerance", source=case, allow_zero=True)
    err = abs(c - r) / abs(r) if relative and r != 0.0 else abs(c - r)
    return CaseResult(
        case=case,
        computed=c,
        reference=r,
        tolerance=tol,
        error=float(err),
        passed=bool(np.isfinite(err) and err <= tol),
        relative=relative and r != 0.0,
        unit=unit,
        note=note,
        group=group,
    )


# ----------------------------------------------------------------------------------------------- registry
_CASES: dict[str, Callable] = {}


def register_case(name: str, fn: Callable, *, replace: bool = False) -> None:
    """Add a verification case: `fn()` returns a `CaseResult` (see `check`) or a list of them.

    This is the hook for the checks of the coupled train-bridge solver (constraint satisfaction of the
    contact, the reference (`Kvaerno5`) path against the production (`GeneralizedAlpha`) path, static
    equilibrium under gravity, steady curving at the balance speed, ...): its module registers them at
    import, and `run_verification` and `vbi-jax verify` then run them with the others. None is faked here.
    """
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        raise VbiInputError(
            f"expected a non-empty name without spaces, got {name!r}", source="register_case", field="name"
        )
    if not callable(fn):
        raise VbiInputError(f"expected a callable, got {fn!r}", source="register_case", field="fn")
    if name in _CASES and not replace:
        raise VbiInputError(
            f"case {name!r} is already registered (replace=True to override)", source="register_case", field="name"
        )
    _CASES[name] = fn


def unregister_case(name: str) -> None:
    """Remove a registered case."""
    if name not in _CASES:
        raise VbiInputError(f"no case {name!r} (have {sorted(_CASES)})", source="unregister_case", field="name")
    del _CASES[name]


def registered_cases() -> tuple[str, ...]:
    """Names of the registered verification cases.

    Returns:
        The names (a tuple of str), in registration order."""
    return tuple(_CASES)


def run_case(name: str) -> list[CaseResult]:
    """Run one registered case; its records, with `group` set to `name`."""
    if name not in _CASES:
        raise VbiInputError(f"no case {name!r} (have {', '.join(_CASES)})", source="run_verification", field="cases")
    out = _CASES[name]()
    out = [out] if isinstance(out, CaseResult) else list(out)
    for r in out:
        if not isinstance(r, CaseResult):
            raise VbiInputError(
                f"case {name!r} returned {type(r).__name__}, expected CaseResult",
                source="run_verification",
                field="cases",
            )
    return [dataclasses.replace(r, group=name) for r in out]


def run_verification(cases=None) -> pd.DataFrame:
    """Run the registered verification cases.

    Arguments:
        cases: the names of the cases to run (a name or a list of names; default None: all, in registration
            order).

    Returns:
        A DataFrame with one row per checked quantity: group, case, computed, reference, error, tolerance,
        passed, relative, unit, note. Raises `VbiInputError` for a name that is not registered, or a case that
        returns something other than `CaseResult`s."""
    if cases is None:
        names = list(_CASES)
    elif isinstance(cases, str):
        names = [cases]
    else:
        names = list(cases)
    for n in names:
        if n not in _CASES:
            raise VbiInputError(f"no case {n!r} (have {', '.join(_CASES)})", source="run_verification", field="cases")
    rows = [r for n in names for r in run_case(n)]
    cols = ["group", "case", "computed", "reference", "error", "tolerance", "passed", "relative", "unit", "note"]
    return pd.DataFrame([{c: getattr(r, c) for c in cols} for r in rows], columns=cols)
