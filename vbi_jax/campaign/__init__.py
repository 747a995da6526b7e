"""Campaign stage: the runs of a scenario table through the coupled solver, a resumable Parquet results store
with atomic chunk writes, and the exceedance statistics of the results (Wilson and bootstrap intervals,
per-vehicle and whole-train exceedance tables, convergence, exceedance per bin of a scenario parameter,
lognormal fragility fits) with their plots. The scenario tables (grids, Monte Carlo and Latin hypercube
samples, files, validation before any compute) are `vbi_jax.scenario`'s, re-exported here.

`run_campaign` runs the scenarios through the coupled solver, `jax.vmap`ped in chunks (`_runner`); the
statistics (`_intervals`, `_exceedance`, `_fragility`, `_plots`) and the store need no JAX. The results
columns (`RESULT_COLUMNS`) carry the paper's instantaneous Q/P and offload factor and, beside them, Y/Q as
EN 14363 evaluates it (`[safety]` section, `vbi_jax.metrics.EN14363Evaluation`); the report uses the
paper's by default, the standard's with `metric="en14363"` (docs/safety_evaluation.md).
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)

# the scenario tables are `vbi_jax.scenario`'s (below campaign and sensitivity), re-exported here
from ..scenario import DEFAULT_SCENARIO as DEFAULT_SCENARIO
from ..scenario import DISTRIBUTIONS as DISTRIBUTIONS
from ..scenario import SCENARIO_COLUMNS as SCENARIO_COLUMNS
from ..scenario import SYNTHETIC as SYNTHETIC
from ..scenario import sample_scenarios as sample_scenarios
from ..scenario import scenario_grid as scenario_grid
from ..scenario import scenario_problems as scenario_problems
from ..scenario import scenario_table as scenario_table
from ..scenario import scenarios_from_file as scenarios_from_file
from ..scenario import validate_scenarios as validate_scenarios
from ._exceedance import DEFAULT_LIMITS as DEFAULT_LIMITS
from ._exceedance import METRIC_DEFINITIONS as METRIC_DEFINITIONS
from ._exceedance import TRAIN as TRAIN
from ._exceedance import definition_limits as definition_limits
from ._exceedance import exceedance_by_bin as exceedance_by_bin
from ._exceedance import exceedance_table as exceedance_table
from ._exceedance import contact_loss_by_vehicle as contact_loss_by_vehicle
from ._exceedance import counted_results as counted_results
from ._exceedance import STATUS_TREATMENT as STATUS_TREATMENT
from ._exceedance import WHEEL_LOAD_METRICS as WHEEL_LOAD_METRICS
from ._exceedance import vehicle_columns as vehicle_columns
from ._intervals import bootstrap_interval as bootstrap_interval
from ._intervals import convergence_curve as convergence_curve
from ._intervals import exceedance_probability as exceedance_probability
from ._intervals import wilson_interval as wilson_interval
from ._fragility import Fragility as Fragility
from ._fragility import fit_lognormal_fragility as fit_lognormal_fragility
from ._fragility import fragility_curve as fragility_curve
from ._plots import plot_by_bin as plot_by_bin
from ._plots import plot_convergence as plot_convergence
from ._plots import plot_exceedance as plot_exceedance
from ._plots import plot_fragility as plot_fragility
from ._report import campaign_report as campaign_report
from ._runner import EXAMPLE_CONFIG as EXAMPLE_CONFIG
from ._runner import PARAMETER_COLUMNS as PARAMETER_COLUMNS
from ._runner import RESULT_COLUMNS as RESULT_COLUMNS
from ._runner import STATUS_GRADIENT as STATUS_GRADIENT
from ._runner import STATUS_INPUT as STATUS_INPUT
from ._runner import campaign_scenarios as campaign_scenarios
from ._config import CampaignConfig as CampaignConfig
from ._config import check_config as check_config
from ._config import load_config as load_config
from ._runner import available_records as available_records
from ._runner import prepare as prepare
from ._runner import run_campaign as run_campaign
from ._runner import run_chunk as run_chunk
from ._runner import _dask_chunk as run_worker_chunk
from ._runner import MODES as MODES
from ._runner import default_batch as default_batch
from ._runner import default_mode as default_mode
from ._runner import default_workers as default_workers
from ._runner import order_for_sharing as order_for_sharing
from ._runner import quiet_steps as quiet_steps
from ._runner import scenario_group as scenario_group
from ._runner import worker_pool as worker_pool
from ._runner import en14363_evaluation as en14363_evaluation

# what `prepare` returns: a scenario set-up (`vbi_jax.scenario.ScenarioSetup`) with the campaign's step
from ._runner import CampaignInputs as CampaignInputs
from ._runner import arrival_problems as arrival_problems
from ._runner import check_arrivals as check_arrivals
from ._store import CampaignStore as CampaignStore
from ._store import package_version as package_version

__all__ = [
    "EXAMPLE_CONFIG",
    "PARAMETER_COLUMNS",
    "RESULT_COLUMNS",
    "STATUS_GRADIENT",
    "STATUS_INPUT",
    "campaign_report",
    "campaign_scenarios",
    "load_config",
    "CampaignConfig",
    "check_config",
    "available_records",
    "prepare",
    "run_campaign",
    "run_chunk",
    "run_worker_chunk",
    "MODES",
    "default_batch",
    "default_mode",
    "default_workers",
    "order_for_sharing",
    "quiet_steps",
    "scenario_group",
    "worker_pool",
    "en14363_evaluation",
    "DEFAULT_LIMITS",
    "METRIC_DEFINITIONS",
    "DEFAULT_SCENARIO",
    "DISTRIBUTIONS",
    "SCENARIO_COLUMNS",
    "SYNTHETIC",
    "TRAIN",
    "CampaignStore",
    "Fragility",
    "bootstrap_interval",
    "convergence_curve",
    "definition_limits",
    "exceedance_by_bin",
    "exceedance_probability",
    "exceedance_table",
    "contact_loss_by_vehicle",
    "counted_results",
    "STATUS_TREATMENT",
    "WHEEL_LOAD_METRICS",
    "fit_lognormal_fragility",
    "fragility_curve",
    "package_version",
    "plot_by_bin",
    "plot_convergence",
    "plot_exceedance",
    "plot_fragility",
    "sample_scenarios",
    "scenario_grid",
    "scenario_problems",
    "scenario_table",
    "scenarios_from_file",
    "validate_scenarios",
    "vehicle_columns",
    "wilson_interval",
    "CampaignInputs",
    "arrival_problems",
    "check_arrivals",
]
