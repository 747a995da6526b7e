"""Campaign stage: the runs of a scenario table through the coupled solver, a resumable Parquet results store
with atomic chunk writes, and the exceedance statistics of the results (Wilson and bootstrap intervals,
per-vehicle and whole-train exceedance tables, convergence, exceedance per bin of a scenario parameter,
lognormal fragility fits) with their plots. The scenario tables (grids, Monte Carlo and Latin hypercube
samples, files, validation before any compute) are `vbi_jax.scenario`'s, re-exported here.

`run_campaign` (`_run`) runs the scenarios through the coupled solver in chunks (`_chunks`: the set-up
`prepare`, `run_chunk`; `_programs`: the batch programs), in this process, in worker processes (`_workers`)
or on a Dask cluster, in the order and chunk sizes its plan sets (`_plan`, no JAX of its own), and records
each call's real throughput (`_throughput`: DIR/throughput.json); the statistics, scenario tables and the
store need no JAX. The results columns (`RESULT_COLUMNS`) carry the
paper's instantaneous Q/P and offload factor and, beside them, Y/Q as EN 14363 evaluates it (`[safety]`
section, `vbi_jax.metrics.EN14363Evaluation`); the report uses the paper's by default, the standard's with
`metric="en14363"` (docs/safety_evaluation.md).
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
from ._exceedance import exceedance_by_group as exceedance_by_group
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
from ._fragility import FIT_MINIMUM as FIT_MINIMUM
from ._fragility import FragilityBand as FragilityBand
from ._fragility import bootstrap_fragility as bootstrap_fragility
from ._fragility import fragility_fit_problem as fragility_fit_problem
from ._plots import plot_by_bin as plot_by_bin
from ._plots import plot_convergence as plot_convergence
from ._plots import plot_exceedance as plot_exceedance
from ._plots import plot_fragility as plot_fragility
from ._plots import plot_by_group as plot_by_group
from ._plots import plot_timing as plot_timing
from ._report import campaign_report as campaign_report
from ._example import EXAMPLE_CONFIG as EXAMPLE_CONFIG
from ._example import example_config as example_config
from ..scenario import MODES as MODES
from ..scenario import PARAMETER_COLUMNS as PARAMETER_COLUMNS
from ._columns import RESULT_COLUMNS as RESULT_COLUMNS
from ._config import CampaignConfig as CampaignConfig
from ._config import check_config as check_config
from ._config import load_config as load_config
from ._plan import SCHEDULE_TOLERANCE_M as SCHEDULE_TOLERANCE_M
from ._plan import arrival_problems as arrival_problems
from ._plan import available_records as available_records
from ._plan import campaign_scenarios as campaign_scenarios
from ._plan import usable_records as usable_records
from ._plan import check_arrivals as check_arrivals
from ._plan import default_batch as default_batch
from ._plan import default_mode as default_mode
from ._plan import order_for_sharing as order_for_sharing
from ._plan import scenario_group as scenario_group
from ._chunks import CampaignInputs as CampaignInputs
from ._chunks import PrefixCache as PrefixCache
from ._chunks import en14363_evaluation as en14363_evaluation
from ._chunks import prepare as prepare
from ._passage import passage_window as passage_window
from ._passage import passage_window_text as passage_window_text
from ._chunks import run_chunk as run_chunk
from ._workers import WORKER_XLA_FLAGS as WORKER_XLA_FLAGS
from ._workers import default_workers as default_workers
from ._workers import run_worker_chunk as run_worker_chunk
from ._workers import worker_pool as worker_pool
from ._workers import worker_xla_flags as worker_xla_flags
from ._run import run_campaign as run_campaign
from ._throughput import THROUGHPUT_FILE as THROUGHPUT_FILE
from ._throughput import throughput_text as throughput_text
from ._store import CampaignStore as CampaignStore
from ._store import package_version as package_version

__all__ = [
    "EXAMPLE_CONFIG",
    "example_config",
    "PARAMETER_COLUMNS",
    "RESULT_COLUMNS",
    "SCHEDULE_TOLERANCE_M",
    "campaign_report",
    "campaign_scenarios",
    "usable_records",
    "load_config",
    "CampaignConfig",
    "check_config",
    "available_records",
    "prepare",
    "passage_window",
    "passage_window_text",
    "run_campaign",
    "THROUGHPUT_FILE",
    "throughput_text",
    "run_chunk",
    "run_worker_chunk",
    "MODES",
    "default_batch",
    "default_mode",
    "default_workers",
    "order_for_sharing",
    "scenario_group",
    "worker_pool",
    "run_worker_chunk",
    "worker_xla_flags",
    "WORKER_XLA_FLAGS",
    "PrefixCache",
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
    "exceedance_by_group",
    "FIT_MINIMUM",
    "FragilityBand",
    "bootstrap_fragility",
    "fragility_fit_problem",
    "plot_by_group",
    "plot_timing",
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
