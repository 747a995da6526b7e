"""Scenario stage, below the campaign and sensitivity stages: the keys of the configuration files (type,
unit, default, range; checked before any compute), their typed, frozen sections, and the one function that
turns a row of a scenario table into a coupled system and a ground motion (`scenario_inputs`).
"""

from .. import _jaxconfig  # noqa: F401  (float64 before any array)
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

__all__ = [
    "CAMPAIGN_SCHEMA",
    "DEFAULT_SCENARIO",
    "MAX_PGA_G",
    "MAX_SPEED_KMH",
    "MODES",
    "PARAMETER_COLUMNS",
    "SCENARIO_AXES",
    "SENSITIVITY_SCHEMA",
    "SYNTHETIC",
    "CampaignOptions",
    "GroundConfig",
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
    "check_keys",
    "check_records",
    "check_value",
    "complete_row",
    "configuration_markdown",
    "record_folders",
    "scenario_inputs",
    "scenario_motion",
    "scenario_setup",
    "scenario_system",
]
