"""Metrics stage: derailment and offload factors, car-body comfort peaks, smooth aggregates (KS, p-norm,
sigmoid exceedance) for gradients of peak measures, and the EN 14363-style evaluation (20 Hz low-pass, 2 m
sliding mean of Y/Q, Nadal's flange-climb limit; see docs/safety_evaluation.md)."""


from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._safety import SafetyLimits as SafetyLimits
from ._safety import derailment_factor as derailment_factor
from ._safety import offload_factor as offload_factor
from ._safety import peak_metrics as peak_metrics
from ._standard import DEFAULT_FLANGE_ANGLE as DEFAULT_FLANGE_ANGLE
from ._standard import LowPassFilter as LowPassFilter
from ._standard import SlidingMean as SlidingMean
from ._standard import StandardEvaluation as StandardEvaluation
from ._standard import StandardPeaks as StandardPeaks
from ._standard import StandardSetup as StandardSetup
from ._standard import StandardState as StandardState
from ._standard import butterworth_gain as butterworth_gain
from ._standard import butterworth_lowpass as butterworth_lowpass
from ._standard import distance_over_limit_step as distance_over_limit_step
from ._standard import evaluate_standard_history as evaluate_standard_history
from ._standard import lowpass_gain as lowpass_gain
from ._standard import lowpass_steady_state as lowpass_steady_state
from ._standard import lowpass_step as lowpass_step
from ._standard import nadal_limit as nadal_limit
from ._standard import sliding_mean_init as sliding_mean_init
from ._standard import sliding_mean_step as sliding_mean_step
from ._standard import standard_initial_state as standard_initial_state
from ._standard import standard_peaks_init as standard_peaks_init
from ._standard import standard_peaks_update as standard_peaks_update
from ._standard import standard_setup as standard_setup
from ._standard import standard_step as standard_step
from ._standard import window_inside as window_inside
from ._standard import window_steps as window_steps
from ._standard import worst_wheel as worst_wheel
from ._smooth import ks_max as ks_max
from ._smooth import pnorm_max as pnorm_max
from ._smooth import smooth_abs as smooth_abs
from ._smooth import smooth_exceedance as smooth_exceedance

__all__ = [
    "DEFAULT_FLANGE_ANGLE",
    "LowPassFilter",
    "SafetyLimits",
    "SlidingMean",
    "StandardEvaluation",
    "StandardPeaks",
    "StandardSetup",
    "StandardState",
    "butterworth_gain",
    "butterworth_lowpass",
    "derailment_factor",
    "distance_over_limit_step",
    "evaluate_standard_history",
    "ks_max",
    "lowpass_gain",
    "lowpass_steady_state",
    "lowpass_step",
    "nadal_limit",
    "offload_factor",
    "peak_metrics",
    "pnorm_max",
    "sliding_mean_init",
    "sliding_mean_step",
    "smooth_abs",
    "smooth_exceedance",
    "standard_initial_state",
    "standard_peaks_init",
    "standard_peaks_update",
    "standard_setup",
    "standard_step",
    "window_inside",
    "window_steps",
    "worst_wheel",
]
