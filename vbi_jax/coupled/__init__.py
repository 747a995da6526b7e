"""Coupled train-bridge-earthquake solver: the modal bridge and the train's vehicles coupled through the
wheel-rail constraints, integrated with diffrax (production: fixed-step explicit RK with in-loop peaks;
reference: adaptive Kvaerno5; shared-schedule batches of one system under many ground motions)."""


from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._system import (
    CoupledAux,
    CoupledState,
    CoupledSystem,
    RailModes,
    build_coupled_system,
    coupled_accelerations,
    initial_state,
    rail_modes,
    rail_modes_exact,
    vehicle_linearisation,
    with_irregularity_seed,
)
from ._rail import RailTable, build_rail_table
from ._shared import FIRST_PASS_REFINEMENT_STEPS, REFINEMENT_STEPS, SharedRun, schedule_offset, shared_accelerations, shared_positions, simulate_shared
# the fixed-step run's building blocks, for the drivers outside this package (the campaign's batches,
# `vbi_jax.sensitivity.smooth_response`, the verification cases)
from ._step import Run, quiet_steps, run_start, run_step, vector_field
from ._shared import shared_production_run
from ._simulate import (
    deck_watch,
    jitted_linearisation,
    production_observers,
    production_result,
    production_run,
    start_state,
    STATUS_CONTACT_LOSS,
    STATUS_DRIFT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_SOLVER,
    Peaks,
    SimulationResult,
    default_time_step,
    run_standard_setup,
    simulate,
    simulate_reference,
    status_text,
)

__all__ = [
    "CoupledAux",
    "CoupledState",
    "CoupledSystem",
    "Peaks",
    "RailModes",
    "RailTable",
    "FIRST_PASS_REFINEMENT_STEPS",
    "REFINEMENT_STEPS",
    "SharedRun",
    "STATUS_CONTACT_LOSS",
    "STATUS_DRIFT",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_SOLVER",
    "SimulationResult",
    "build_coupled_system",
    "build_rail_table",
    "coupled_accelerations",
    "default_time_step",
    "initial_state",
    "rail_modes",
    "rail_modes_exact",
    "run_standard_setup",
    "schedule_offset",
    "shared_accelerations",
    "shared_positions",
    "simulate",
    "simulate_reference",
    "simulate_shared",
    "status_text",
    "vehicle_linearisation",
    "with_irregularity_seed",
    "Run",
    "deck_watch",
    "jitted_linearisation",
    "production_observers",
    "production_result",
    "production_run",
    "quiet_steps",
    "run_start",
    "run_step",
    "shared_production_run",
    "start_state",
    "vector_field",
]
