"""Building blocks shared across subpackages, not part of the public API (as `equinox.internal`).

The campaign's batch programs, the sensitivity path, the verification cases and the benchmark harness
drive the coupled solver's fixed-step loop directly; they import its pieces from here. Nothing here is
re-exported by `vbi_jax`, and names may change between releases.
"""

from . import _jaxconfig  # noqa: F401  (float64 before any array)
from .coupled._loop import (
    AbstractField,
    CoupledField,
    Run,
    RunCarry,
    StepGrid,
    drive,
    drive_keeping,
    quiet_steps,
    start,
    start_state,
    step,
    step_count,
    vector_field,
)
from .coupled._observers import (
    AbstractObserver,
    EN14363Observer,
    PeakObserver,
    PeakRecord,
    update_peaks,
    wheel_measures,
    window_begin,
    window_end,
)
from .coupled._shared import (
    ScheduleOffsetObserver,
    SharedScheduleField,
    prefix_placeholder,
    quiet_motion,
    shared_production_run,
)
from .coupled._simulate import (
    deck_watch,
    history_row,
    production_observers,
    production_result,
    production_run,
    run_window,
    vehicle_model_of,
)

__all__ = [
    "AbstractField",
    "AbstractObserver",
    "CoupledField",
    "EN14363Observer",
    "PeakObserver",
    "PeakRecord",
    "Run",
    "RunCarry",
    "ScheduleOffsetObserver",
    "SharedScheduleField",
    "StepGrid",
    "deck_watch",
    "drive",
    "drive_keeping",
    "history_row",
    "prefix_placeholder",
    "production_observers",
    "production_result",
    "production_run",
    "quiet_motion",
    "quiet_steps",
    "run_window",
    "shared_production_run",
    "start",
    "start_state",
    "step",
    "step_count",
    "update_peaks",
    "vector_field",
    "vehicle_model_of",
    "wheel_measures",
    "window_begin",
    "window_end",
]
