"""JSON that every reader accepts: non-finite numbers (NaN, inf: a peak never reached, a loss that never
happened) become null, NumPy scalars and arrays plain numbers and lists. No JAX here."""

from __future__ import annotations

import json
import math


def json_safe(obj):
    """`obj` with every non-finite float replaced by None, NumPy scalars and arrays (and JAX arrays, through
    NumPy) made plain Python, tuples made lists; dict keys as strings."""
    import numpy as np  # here: the command line's --help must not import NumPy

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, (str, type(None))):
        return obj
    if hasattr(obj, "__array__") or isinstance(obj, np.ndarray):
        a = np.asarray(obj)
        return json_safe(a.item()) if a.ndim == 0 else json_safe(a.tolist())
    try:
        return json_safe(float(obj))
    except (TypeError, ValueError):
        return str(obj)


def dumps(obj, **kw) -> str:
    """`json.dumps` of `json_safe(obj)`; strict (no NaN or Infinity tokens can appear)."""
    return json.dumps(json_safe(obj), allow_nan=False, **kw)
