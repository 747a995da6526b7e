"""vbi-jax: differentiable, vectorised seismic vehicle-bridge interaction in JAX.

Importing the package switches JAX to float64 (`jax_enable_x64`). The names a user calls are re-exported here
(`__all__`, listed in `docs/api.md`); each subpackage, one per stage (see `docs/architecture.md`), has more:

- `vbi_jax.ground`: accelerogram readers, three-component records and suites, synthetic ground motion,
  Fourier and response spectra;
- `vbi_jax.bridge`: bridge description, 3D frame FE assembly, modal reduction, mode shapes at contact
  points, import of external K and M, the conventional (bridge-only) seismic analysis;
- `vbi_jax.integrate`: `StructuralTerm` and the `GeneralizedAlpha` diffrax solver;
- `vbi_jax.track`, `vbi_jax.contact`, `vbi_jax.metrics`: curve, cant and irregularities; Hertz, Kalker,
  Shen-Hedrick-Elkins creep and flange contact; safety and comfort metrics and smooth aggregates;
- `vbi_jax.vehicle`: the 38-DOF vehicle in trajectory coordinates, its wheel-rail constraint, trains;
- `vbi_jax.coupled`: the coupled train-bridge-earthquake solver (production and reference paths);
- `vbi_jax.scenario`: the configuration files' keys and typed sections, the scenario tables (grids,
  samples, files, validation), and a scenario's inputs (coupled system and ground motion) from a row;
- `vbi_jax.campaign`: the campaign runs, the resumable Parquet results store, exceedance statistics and
  fragility fits;
- `vbi_jax.sensitivity`: smooth (KS) response measures and their gradients with respect to speed, damping
  and any scalar model input (forward or reverse mode), smoothed exceedance probabilities;
- `vbi_jax.verify`: the verification cases (`vbi-jax verify`); `vbi_jax.studies`: the paper's analyses.

`vbi_jax.internal` holds the solver's building blocks that subpackages share (not re-exported, and free to
change between releases).
"""

from ._constants import GRAVITY as GRAVITY
from ._errors import VbiInputError as VbiInputError
from ._status import Status as Status
from ._status import status_text as status_text

__version__ = "0.1.0"

# Subpackages load on first use (module `__getattr__`), so that `vbi-jax --help` and `import vbi_jax` do not
# import JAX; each subpackage imports `_jaxconfig` (float64) before anything else.
_SUBPACKAGES = (
    "ground",
    "bridge",
    "integrate",
    "track",
    "contact",
    "metrics",
    "vehicle",
    "coupled",
    "verify",
    "scenario",
    "campaign",
    "sensitivity",
    "studies",
)

#: the public API: subpackage -> the names of it a user calls, re-exported here
_PUBLIC = {
    "ground": (
        "ComponentRecord",
        "GroundMotion",
        "RecordSuite",
        "ResponseSpectrum",
        "fourier_amplitude_spectrum",
        "read_record_file",
        "response_spectrum",
        "survey_records",
        "synthetic_ground_motion",
    ),
    "bridge": (
        "BridgeModel",
        "BridgeSpec",
        "Material",
        "ModalBridge",
        "PierSpec",
        "SeismicResponse",
        "TrackSpec",
        "assemble_bridge",
        "bridge_seismic_response",
        "conventional_seismic_analysis",
        "export_bridge",
        "import_bridge",
        "modal_reduction",
        "mode_table",
        "traffic_mass_model",
    ),
    "integrate": ("GeneralizedAlpha", "ScanRungeKutta", "StructuralTerm"),
    "track": ("Track", "balance_speed", "german_spectrum", "sample_irregularity", "unbalanced_acceleration"),
    "contact": ("ContactParameters",),
    "metrics": ("EN14363Evaluation", "EN14363Peaks", "SafetyLimits"),
    "vehicle": (
        "LinearVehicle",
        "Train",
        "VehicleParameters",
        "critical_hunting_speed",
        "simulate_embankment",
        "steady_state",
        "vehicle_parameters",
    ),
    "coupled": (
        "ContactLoss",
        "CoupledState",
        "CoupledSystem",
        "PeakWindow",
        "Peaks",
        "SimulationResult",
        "StepGrid",
        "VehicleModel",
        "build_coupled_system",
        "default_time_step",
        "history_differences",
        "simulate",
        "simulate_reference",
        "simulate_shared",
        "vehicle_linearisation",
    ),
    "scenario": ("BridgeCase", "Case", "load_bridge", "load_vehicle", "steady_curving"),
    "campaign": (
        "CampaignConfig",
        "CampaignStore",
        "Fragility",
        "campaign_report",
        "exceedance_probability",
        "exceedance_table",
        "fit_lognormal_fragility",
        "load_config",
        "run_campaign",
        "sample_scenarios",
        "scenario_grid",
        "scenarios_from_file",
        "wilson_interval",
    ),
    "sensitivity": (
        "SmoothResponse",
        "load_sensitivity_config",
        "run_sensitivity",
        "sensitivities",
        "smooth_response",
        "smoothed_exceedance",
    ),
    "verify": ("CaseResult", "registered_cases", "run_verification"),
}
_HOME = {name: sub for sub, names in _PUBLIC.items() for name in names}

__all__ = sorted(["GRAVITY", "Status", "VbiInputError", "__version__", "status_text", *_HOME])


def _subpackage(name: str):
    import importlib  # here: `import vbi_jax` stays light until a subpackage is asked for

    return importlib.import_module(f"{__name__}.{name}")


def __getattr__(name: str):
    if name in _SUBPACKAGES or name == "internal":
        return _subpackage(name)
    if name in _HOME:
        value = getattr(_subpackage(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SUBPACKAGES) | set(__all__))
