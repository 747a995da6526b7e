"""Metrics stage: derailment and offload factors, car-body comfort peaks, smooth aggregates (KS, p-norm,
sigmoid exceedance) for gradients of peak measures, and the EN 14363-style evaluation (20 Hz low-pass, 2 m
sliding mean of Y/Q, Nadal's flange-climb limit; see docs/safety_evaluation.md)."""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._safety import SafetyLimits as SafetyLimits
from ._safety import derailment_factor as derailment_factor
from ._safety import offload_factor as offload_factor
from ._safety import peak_metrics as peak_metrics
from ._en14363 import DEFAULT_FLANGE_ANGLE as DEFAULT_FLANGE_ANGLE
from ._en14363 import LowPassFilter as LowPassFilter
from ._en14363 import SlidingMean as SlidingMean
from ._en14363 import EN14363Evaluation as EN14363Evaluation
from ._en14363 import EN14363Peaks as EN14363Peaks
from ._en14363 import EN14363Setup as EN14363Setup
from ._en14363 import EN14363State as EN14363State
from ._en14363 import butterworth_gain as butterworth_gain
from ._en14363 import butterworth_lowpass as butterworth_lowpass
from ._en14363 import distance_over_limit_step as distance_over_limit_step
from ._en14363 import evaluate_en14363_history as evaluate_en14363_history
from ._en14363 import lowpass_gain as lowpass_gain
from ._en14363 import lowpass_steady_state as lowpass_steady_state
from ._en14363 import lowpass_step as lowpass_step
from ._en14363 import nadal_limit as nadal_limit
from ._en14363 import sliding_mean_init as sliding_mean_init
from ._en14363 import sliding_mean_step as sliding_mean_step
from ._en14363 import en14363_initial_state as en14363_initial_state
from ._en14363 import en14363_peaks_init as en14363_peaks_init
from ._en14363 import en14363_peaks_update as en14363_peaks_update
from ._en14363 import en14363_setup as en14363_setup
from ._en14363 import en14363_step as en14363_step
from ._en14363 import window_inside as window_inside
from ._en14363 import window_steps as window_steps
from ._en14363 import worst_wheel as worst_wheel
from ._smooth import ks_max as ks_max
from ._smooth import pnorm_max as pnorm_max
from ._smooth import smooth_abs as smooth_abs
from ._smooth import smooth_exceedance as smooth_exceedance

__all__ = [
    "DEFAULT_FLANGE_ANGLE",
    "LowPassFilter",
    "SafetyLimits",
    "SlidingMean",
    "EN14363Evaluation",
    "EN14363Peaks",
    "EN14363Setup",
    "EN14363State",
    "butterworth_gain",
    "butterworth_lowpass",
    "derailment_factor",
    "distance_over_limit_step",
    "evaluate_en14363_history",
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
    "en14363_initial_state",
    "en14363_peaks_init",
    "en14363_peaks_update",
    "en14363_setup",
    "en14363_step",
    "window_inside",
    "window_steps",
    "worst_wheel",
]
