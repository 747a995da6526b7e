"""Scenario stage, below the campaign and sensitivity stages (it imports neither): the keys of the
configuration files (type, unit, default, range; checked before any compute), their typed, frozen sections,
the scenario tables (grids, Monte Carlo and Latin hypercube samples, files, their validation), the names of
the parameters a sensitivity differentiates with respect to, the train's steady curving at each speed
(checked before any compute: `steady_curving`), and the one function that turns a row of a
scenario table into a coupled system and a ground motion (`scenario_inputs`).

A user's case: the bridge, vehicle, wheel-rail contact and speed of `[model]` (`model_case`, `load_bridge`,
`load_vehicle`, `read_vehicle_file`, `ContactCase`: the contact model and the profile model's profiles and
geometry), and the record of the case a campaign ran (`model.json`, `write_case_record`).
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
from ._case import MODEL_RECORD as MODEL_RECORD
from ._case import BridgeCase as BridgeCase
from ._case import Case as Case
from ._case import ImportedModel as ImportedModel
from ._case import case_from_files as case_from_files
from ._case import case_record as case_record
from ._case import contact_description as contact_description
from ._case import load_bridge as load_bridge
from ._case import load_vehicle as load_vehicle
from ._case import model_case as model_case
from ._case import write_case_record as write_case_record
from ._contact import ContactCase as ContactCase
from ._contact import rail_inclination_slope as rail_inclination_slope
from ._contact import read_vehicle_file as read_vehicle_file
from ._config import CampaignOptions as CampaignOptions
from ._config import GroundConfig as GroundConfig
from ._config import ModelConfig as ModelConfig
from ._config import RunConfig as RunConfig
from ._config import SafetyConfig as SafetyConfig
from ._config import ScenariosConfig as ScenariosConfig
from ._config import SensitivityOptions as SensitivityOptions
from ._inputs import InputCache as InputCache
from ._inputs import ScenarioInputs as ScenarioInputs
from ._inputs import ScenarioSetup as ScenarioSetup
from ._inputs import base_system as base_system
from ._inputs import check_records as check_records
from ._inputs import complete_row as complete_row
from ._inputs import record_folders as record_folders
from ._inputs import scenario_inputs as scenario_inputs
from ._inputs import scenario_motion as scenario_motion
from ._inputs import scenario_setup as scenario_setup
from ._inputs import scenario_system as scenario_system
from ._schema import CAMPAIGN_SCHEMA as CAMPAIGN_SCHEMA
from ._schema import CONTACT_MODEL_NAMES as CONTACT_MODEL_NAMES
from ._schema import CONTACT_PARAMETER_NAMES as CONTACT_PARAMETER_NAMES
from ._schema import VEHICLE_CONTACT_KEYS as VEHICLE_CONTACT_KEYS
from ._schema import DEFAULT_SCENARIO as DEFAULT_SCENARIO
from ._schema import MAX_PGA_G as MAX_PGA_G
from ._schema import MAX_SPEED_KMH as MAX_SPEED_KMH
from ._schema import MODES as MODES
from ._schema import PARAMETER_COLUMNS as PARAMETER_COLUMNS
from ._schema import SCENARIO_AXES as SCENARIO_AXES
from ._schema import SENSITIVITY_SCHEMA as SENSITIVITY_SCHEMA
from ._schema import SYNTHETIC as SYNTHETIC
from ._schema import Key as Key
from ._schema import check_keys as check_keys
from ._schema import check_value as check_value
from ._schema import configuration_markdown as configuration_markdown
from ._parameters import SENSITIVITY_PARAMETERS as SENSITIVITY_PARAMETERS
from ._table import DISTRIBUTIONS as DISTRIBUTIONS
from ._table import SCENARIO_COLUMNS as SCENARIO_COLUMNS
from ._table import sample_scenarios as sample_scenarios
from ._table import scenario_grid as scenario_grid
from ._table import scenario_problems as scenario_problems
from ._table import scenario_table as scenario_table
from ._table import scenarios_from_file as scenarios_from_file
from ._table import validate_scenarios as validate_scenarios
from ._steady import STEADY_COLUMNS as STEADY_COLUMNS
from ._steady import bridge_track as bridge_track
from ._steady import cant_deficiency as cant_deficiency
from ._steady import check_steady_curving as check_steady_curving
from ._steady import steady_curving as steady_curving
from ._steady import steady_curving_text as steady_curving_text
from ._steady import unsafe_speeds as unsafe_speeds

__all__ = [
    "CAMPAIGN_SCHEMA",
    "CONTACT_MODEL_NAMES",
    "CONTACT_PARAMETER_NAMES",
    "VEHICLE_CONTACT_KEYS",
    "DEFAULT_SCENARIO",
    "DISTRIBUTIONS",
    "MAX_PGA_G",
    "MODEL_RECORD",
    "MAX_SPEED_KMH",
    "MODES",
    "PARAMETER_COLUMNS",
    "SCENARIO_AXES",
    "SCENARIO_COLUMNS",
    "STEADY_COLUMNS",
    "SENSITIVITY_PARAMETERS",
    "SENSITIVITY_SCHEMA",
    "SYNTHETIC",
    "BridgeCase",
    "CampaignOptions",
    "Case",
    "ContactCase",
    "GroundConfig",
    "ImportedModel",
    "InputCache",
    "Key",
    "ModelConfig",
    "RunConfig",
    "SafetyConfig",
    "ScenarioInputs",
    "ScenarioSetup",
    "ScenariosConfig",
    "SensitivityOptions",
    "base_system",
    "bridge_track",
    "cant_deficiency",
    "case_from_files",
    "case_record",
    "contact_description",
    "check_keys",
    "check_records",
    "check_steady_curving",
    "check_value",
    "complete_row",
    "configuration_markdown",
    "load_bridge",
    "load_vehicle",
    "model_case",
    "rail_inclination_slope",
    "read_vehicle_file",
    "record_folders",
    "sample_scenarios",
    "scenario_grid",
    "scenario_inputs",
    "scenario_motion",
    "scenario_problems",
    "scenario_setup",
    "scenario_system",
    "scenario_table",
    "scenarios_from_file",
    "steady_curving",
    "steady_curving_text",
    "unsafe_speeds",
    "validate_scenarios",
    "write_case_record",
]
