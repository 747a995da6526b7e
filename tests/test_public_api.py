"""The public API: the names `vbi_jax` exports, pinned; each resolves, is documented, and is listed once in
docs/api.md; the solver's internals are not among them."""

import inspect
from pathlib import Path

import vbi_jax

PUBLIC = """
BridgeModel BridgeSpec CampaignConfig CampaignStore CaseResult ComponentRecord ContactLoss ContactParameters
CoupledState CoupledSystem EN14363Evaluation EN14363Peaks Fragility GRAVITY GeneralizedAlpha GroundMotion
LinearVehicle Material ModalBridge Peaks PierSpec RecordSuite ResponseSpectrum SafetyLimits ScanRungeKutta
SeismicResponse SimulationResult SmoothResponse Status StepGrid StructuralTerm Track TrackSpec Train VbiInputError
VehicleModel VehicleParameters __version__ assemble_bridge balance_speed bridge_seismic_response build_coupled_system
campaign_report conventional_seismic_analysis critical_hunting_speed default_time_step exceedance_probability
exceedance_table export_bridge fit_lognormal_fragility fourier_amplitude_spectrum german_spectrum
history_differences import_bridge load_config load_sensitivity_config modal_reduction mode_table read_record_file
registered_cases response_spectrum run_campaign run_sensitivity run_verification sample_irregularity
sample_scenarios scenario_grid scenarios_from_file sensitivities simulate simulate_embankment simulate_reference
simulate_shared smooth_response smoothed_exceedance status_text steady_curving steady_state survey_records
synthetic_ground_motion traffic_mass_model unbalanced_acceleration vehicle_linearisation vehicle_parameters
wilson_interval
BridgeCase Case load_bridge load_vehicle PeakWindow
""".split()


def test_the_public_names_are_pinned():
    assert sorted(vbi_jax.__all__) == sorted(PUBLIC)


def test_every_public_name_resolves_and_is_documented():
    for name in PUBLIC:
        obj = getattr(vbi_jax, name)
        if callable(obj) and not isinstance(obj, type(vbi_jax.Status.OK)):
            assert (obj.__doc__ or "").strip(), f"{name} has no docstring"


def test_every_public_function_documents_its_arguments_and_returns():
    """Docstrings in the diffrax form: an `Arguments:` section where the function takes arguments, and a
    `Returns:` section."""
    missing = []
    for name in PUBLIC:
        obj = getattr(vbi_jax, name)
        if not inspect.isfunction(obj):
            continue
        doc = obj.__doc__ or ""
        takes_arguments = bool(inspect.signature(obj).parameters)
        if "Returns:" not in doc or (takes_arguments and "Arguments:" not in doc):
            missing.append(name)
    assert not missing, f"no Arguments: / Returns: section in the docstrings of {missing}"


def test_the_solver_internals_are_not_public():
    for name in ("prefix_placeholder", "run_step", "production_run", "shared_production_run", "vector_field", "G"):
        assert name not in vbi_jax.__all__
        assert not hasattr(vbi_jax, name), name
    assert vbi_jax.internal.drive is not None  # the internal namespace holds them


def test_docs_api_lists_each_public_name_once():
    text = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text(encoding="utf-8")
    listed = [line.split("`")[1] for line in text.splitlines() if line.startswith("- `")]
    assert sorted(listed) == sorted(PUBLIC)
