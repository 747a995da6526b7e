"""The `vbi-jax sensitivity` configuration: one scenario (as a campaign row), the parameters, the options."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from .._errors import VbiInputError, read_toml
from ..scenario import (
    SENSITIVITY_SCHEMA,
    SYNTHETIC,
    GroundConfig,
    ModelConfig,
    SensitivityOptions,
    check_keys,
    check_steady_curving,
    model_case,
    record_folders,
    scenario_inputs,
    scenario_problems,
    scenario_setup,
    scenario_table,
)
from ._gradients import sensitivities
from ._parameters import parameter

EXAMPLE_SENSITIVITY_CONFIG = """\
# vbi-jax sensitivity: gradients of the smooth (KS) peak measures of one scenario (about two minutes on a
# laptop with the small model below; the paper's case: n_vehicles = 10, f_max = 30, no max_deck_element).
# Run it:  vbi-jax sensitivity sensitivity.toml [--check-fd] [--json]

[model]                   # the coupled system (SI units), as in a campaign configuration
n_vehicles = 1
f_max = 10.0              # modes up to this frequency, Hz
max_deck_element = 6.0    # m
pier_elements = 4
approach_length = 10.0    # m of embankment before the deck (settling run)

[ground]
records = ""              # folder with one sub-folder per record; "" = synthetic only
duration_s = 12.0         # s
dt = 0.01                 # s

[scenario]                # one campaign row: record, seed, pga_g, incidence_deg, arrival_time_s, speed_kmh, ...
record = "synthetic"
seed = 3
pga_g = 0.1
arrival_time_s = -1.0     # s, relative to the first axle entering the deck
speed_kmh = 120.0

[sensitivity]
# differentiate with respect to (units: speed km/h, scales dimensionless at 1 = the scenario's values,
# bridge_damping_ratio absolute; or a path such as "train.vehicle.yaw_damper_damping")
parameters = ["speed_kmh", "bridge_damping_scale", "primary_damping_scale", "secondary_damping_scale"]
mode = "auto"             # forward | reverse | auto (forward when no more parameters than measures)
rho = 100.0               # KS sharpness per measure scale: KS - peak <= scale ln(n) / rho
fd_step = 1e-7            # relative step of the central differences (--check-fd)
n_steps = 0               # RK4 steps over the run (0: the production step, about 5 ms)
"""


@dataclasses.dataclass(frozen=True)
class SensitivityConfig:
    """A checked sensitivity configuration: `[model]`, `[ground]`, the one `[scenario]` (a campaign row:
    {column: value}) and the `[sensitivity]` options (docs/configuration.md). `base_dir`: the file's
    folder (relative record paths start there); `source`: the file, for error messages."""

    model: ModelConfig
    ground: GroundConfig
    scenario: dict
    sensitivity: SensitivityOptions
    base_dir: str = "."
    source: str = "config"

    @classmethod
    def from_tables(cls, tables, *, source: str = "config", base_dir: str = ".") -> "SensitivityConfig":
        """Check `tables` (a parsed TOML file) and parse it."""
        check_keys(tables, SENSITIVITY_SCHEMA, source=source)  # every table and key known, typed, in range
        model = ModelConfig.from_table(tables.get("model"))
        model_case(model, base_dir, source=source)  # the bridge and vehicle files checked before any compute
        return cls(
            model=model,
            ground=GroundConfig.from_table(tables.get("ground")),
            scenario=dict(tables.get("scenario") or {}),
            sensitivity=SensitivityOptions.from_table(tables.get("sensitivity")),
            base_dir=str(base_dir),
            source=source,
        )

    def with_case_files(self, *, bridge=None, vehicle=None) -> "SensitivityConfig":
        """The configuration with `bridge` and `vehicle` files (from the working folder; None: keep
        `[model]`'s) as its `[model] bridge` and `vehicle`, checked (`vbi_jax.scenario.model_case`)."""
        for path, flag in ((bridge, "--bridge"), (vehicle, "--vehicle")):
            if path is not None and not Path(path).is_file():
                raise VbiInputError(f"file not found: {path}", field=flag)
        changes = {k: str(Path(v).resolve()) for k, v in (("bridge", bridge), ("vehicle", vehicle)) if v is not None}
        model = dataclasses.replace(self.model, **changes)
        model_case(model, self.base_dir, source=self.source)
        return dataclasses.replace(self, model=model)


def load_sensitivity_config(path) -> SensitivityConfig:
    """Read and check a sensitivity TOML file (see `EXAMPLE_SENSITIVITY_CONFIG`).

    Arguments:
        path: the TOML file; relative record paths in it start at its folder (the config's `base_dir`).

    Returns:
        The checked `SensitivityConfig`. Raises `VbiInputError` for a missing file, bad TOML or a bad table or
        key; errors name the file, the table and the key."""
    p = Path(path)
    return SensitivityConfig.from_tables(
        read_toml(p, "sensitivity configuration"), source=str(p), base_dir=str(p.resolve().parent)
    )


def run_sensitivity(cfg: SensitivityConfig, *, check_fd: bool = False, allow_unsafe: bool = False) -> pd.DataFrame:
    """The gradients of the configuration's scenario (see `sensitivities`), checked before any compute. The
    scenario's system and motion come from `vbi_jax.scenario.scenario_inputs`, as a campaign row's do.

    **Arguments:**

    - `cfg`: the checked configuration (`load_sensitivity_config`).
    - `check_fd`: also central finite differences on the same function (two runs per parameter).
    - `allow_unsafe`: run a speed at which the train's steady curving already exceeds the derailment or
      offload limit or lifts a wheel (otherwise refused: `vbi_jax.scenario.check_steady_curving`); a
      warning gives the figures.

    **Returns:**

    The DataFrame of `sensitivities`, one row per (measure, parameter): the KS value, its gradient (per unit
    of the parameter) and, with `check_fd`, the finite difference beside it.
    """
    row = scenario_table(pd.DataFrame([{"speed_kmh": cfg.model.default_speed_kmh, **cfg.scenario}]))
    folders = record_folders(cfg.ground, cfg.base_dir, source=cfg.source)
    prob = scenario_problems(row, records=set(folders) | {SYNTHETIC})
    if prob.iloc[0]:
        raise VbiInputError(prob.iloc[0], source=cfg.source, field="scenario")
    setup = scenario_setup(cfg.model, cfg.ground, cfg.base_dir, source=cfg.source)
    inputs = scenario_inputs(row.iloc[0], setup)
    check_steady_curving(
        inputs.system,
        [float(inputs.system.train.speed) * 3.6],
        allow_unsafe=allow_unsafe,
        source=cfg.source,
        field="scenario.speed_kmh",
    )
    s = cfg.sensitivity
    for nm in s.parameters:
        parameter(nm, inputs.system)
    return sensitivities(
        inputs.system,
        inputs.motion,
        {nm: None for nm in s.parameters},
        mode=s.mode,
        rho=s.rho,
        n_steps=s.n_steps or None,
        check_fd=check_fd,
        fd_step=s.fd_step,
    )
