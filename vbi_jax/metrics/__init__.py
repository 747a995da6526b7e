"""Metrics stage: derailment and offload factors, car-body comfort peaks, and smooth aggregates (KS, p-norm,
sigmoid exceedance) for gradients of peak measures."""

from ._safety import SafetyLimits as SafetyLimits
from ._safety import derailment_factor as derailment_factor
from ._safety import offload_factor as offload_factor
from ._safety import peak_metrics as peak_metrics
from ._smooth import ks_max as ks_max
from ._smooth import pnorm_max as pnorm_max
from ._smooth import smooth_abs as smooth_abs
from ._smooth import smooth_exceedance as smooth_exceedance

__all__ = [
    "SafetyLimits",
    "derailment_factor",
    "ks_max",
    "offload_factor",
    "peak_metrics",
    "pnorm_max",
    "smooth_abs",
    "smooth_exceedance",
]
