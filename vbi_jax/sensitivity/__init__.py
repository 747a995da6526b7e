"""Sensitivity stage: smooth response measures (KS aggregates on a position-fixed step grid) and their
gradients with respect to speed, damping and any scalar model input, by forward or reverse mode, checked
against central finite differences; smoothed exceedance probabilities over a batch."""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._config import EXAMPLE_SENSITIVITY_CONFIG as EXAMPLE_SENSITIVITY_CONFIG
from ._config import SensitivityConfig as SensitivityConfig
from ._config import load_sensitivity_config as load_sensitivity_config
from ._config import run_sensitivity as run_sensitivity
from ._gradients import batch_jacobian as batch_jacobian
from ._gradients import fd_steps as fd_steps
from ._gradients import sensitivities as sensitivities
from ._gradients import smoothed_exceedance as smoothed_exceedance
from ._parameters import PARAMETERS as PARAMETERS
from ._parameters import Parameter as Parameter
from ._parameters import apply_parameters as apply_parameters
from ._parameters import parameter as parameter
from ._parameters import parameter_value as parameter_value
from ._response import MEASURE_DOCS as MEASURE_DOCS
from ._response import MEASURES as MEASURES
from ._response import SmoothResponse as SmoothResponse
from ._response import default_n_steps as default_n_steps
from ._response import end_position as end_position
from ._response import smooth_response as smooth_response
from ._response import window_start as window_start

__all__ = [
    "EXAMPLE_SENSITIVITY_CONFIG",
    "SensitivityConfig",
    "load_sensitivity_config",
    "run_sensitivity",
    "MEASURES",
    "MEASURE_DOCS",
    "PARAMETERS",
    "Parameter",
    "SmoothResponse",
    "apply_parameters",
    "batch_jacobian",
    "default_n_steps",
    "end_position",
    "fd_steps",
    "parameter",
    "parameter_value",
    "sensitivities",
    "smooth_response",
    "smoothed_exceedance",
    "window_start",
]
