"""Coupled train-bridge-earthquake solver: the modal bridge and the train's vehicles coupled through the
wheel-rail constraints, integrated with diffrax.

- `simulate`: the production path (fixed-step explicit Runge-Kutta, peaks accumulated in the loop);
- `simulate_shared`: shared-schedule batches of one system under many ground motions;
- `simulate_reference`: the adaptive reference path (`diffrax.Kvaerno5` by default), the check of the others;
- `PeakWindow`: which part of the run each vehicle's peaks count (by default its passage of the deck,
  `deck_passage`; or from a settling distance before it, or the whole run); the bridge's over the whole run.

The loop's building blocks (`Run`, the fields, `drive`, the observers) are in `vbi_jax.internal`.
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._field import CoupledAux, coupled_accelerations, exact_vehicle_accelerations
from ._loop import StepGrid, step_count
from ._observers import ContactLoss, Peaks
from ._rail import RailTable, build_rail_table
from ._reference import HISTORY_SIGNALS, history_differences, simulate_reference, state_scales
from ._shared import schedule_offset, shared_accelerations, shared_positions, simulate_shared
from ._simulate import (
    SimulationResult,
    VehicleModel,
    default_time_step,
    jitted_linearisation,
    jitted_linearisation_of,
    linearisation_placeholder,
    run_en14363_setup,
    simulate,
)
from ._window import WINDOW_KINDS, PeakWindow, as_peak_window, deck_passage, vehicle_windows
from ._system import (
    CoupledState,
    CoupledSystem,
    RailModes,
    build_coupled_system,
    initial_state,
    rail_modes,
    rail_modes_exact,
    vehicle_linearisation,
    with_irregularity_seed,
)

__all__ = [
    "ContactLoss",
    "CoupledAux",
    "CoupledState",
    "CoupledSystem",
    "HISTORY_SIGNALS",
    "PeakWindow",
    "Peaks",
    "RailModes",
    "RailTable",
    "SimulationResult",
    "StepGrid",
    "VehicleModel",
    "WINDOW_KINDS",
    "as_peak_window",
    "build_coupled_system",
    "build_rail_table",
    "coupled_accelerations",
    "deck_passage",
    "default_time_step",
    "exact_vehicle_accelerations",
    "history_differences",
    "initial_state",
    "jitted_linearisation",
    "jitted_linearisation_of",
    "linearisation_placeholder",
    "rail_modes",
    "rail_modes_exact",
    "run_en14363_setup",
    "schedule_offset",
    "shared_accelerations",
    "shared_positions",
    "simulate",
    "simulate_reference",
    "simulate_shared",
    "state_scales",
    "step_count",
    "vehicle_linearisation",
    "vehicle_windows",
    "with_irregularity_seed",
]
