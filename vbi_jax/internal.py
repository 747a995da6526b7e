"""Building blocks shared across subpackages, not part of the public API (as `equinox.internal`).

The campaign's batch programs, the sensitivity path, the verification cases and the benchmark harness
drive the coupled solver's fixed-step loop directly; they import its pieces from here. Nothing here is
re-exported by `vbi_jax`, and names may change between releases.
"""

from . import _jaxconfig  # noqa: F401  (float64 before any array)
from .coupled._shared import prefix_placeholder, shared_production_run
from .coupled._simulate import (
    _state_scales as state_scales,
    deck_watch,
    jitted_linearisation,
    production_observers,
    production_result,
    production_run,
    start_state,
)
from .coupled._step import Run, quiet_steps, run_start, run_step, vector_field

__all__ = [
    "Run",
    "deck_watch",
    "jitted_linearisation",
    "prefix_placeholder",
    "production_observers",
    "production_result",
    "production_run",
    "quiet_steps",
    "run_start",
    "run_step",
    "shared_production_run",
    "start_state",
    "state_scales",
    "vector_field",
]
