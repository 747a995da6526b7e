"""The `vbi-jax sensitivity` configuration: one scenario (as a campaign row), the parameters, the options."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .._errors import VbiInputError, read_toml

EXAMPLE_SENSITIVITY_CONFIG = '''\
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
'''



def load_sensitivity_config(path) -> dict:
    """Read and check a sensitivity TOML file (see `EXAMPLE_SENSITIVITY_CONFIG`); errors name the file and
    the field."""
    p = Path(path)
    cfg = read_toml(p, "sensitivity configuration")
    from ..campaign import SENSITIVITY_SCHEMA, check_keys

    check_keys(cfg, SENSITIVITY_SCHEMA, source=str(p))  # every table and key known, typed, in range
    sens = cfg.setdefault("sensitivity", {})
    sens.setdefault("parameters", ["speed_kmh"])
    cfg["_base"] = str(p.resolve().parent)
    cfg.setdefault("scenario", {})
    return cfg


def run_sensitivity(cfg: dict, *, check_fd: bool = False) -> pd.DataFrame:
    """The gradients of the configuration's scenario (see `sensitivities`), checked before any compute."""
    from ..campaign import (CampaignInputs, available_records, base_system, motion_for, scenario_problems,
                            scenario_table, system_for)
    from ._gradients import sensitivities
    from ._parameters import parameter

    row = scenario_table(pd.DataFrame([cfg["scenario"]]))
    folders = available_records(cfg)
    prob = scenario_problems(row, records=set(folders) | {"synthetic"})
    if prob.iloc[0]:
        raise VbiInputError(prob.iloc[0], field="scenario")
    base = base_system(cfg)
    g = cfg.get("ground", {})
    inputs = CampaignInputs(base=base, records=folders, duration=float(g.get("duration_s", 30.0)),
                     gdt=float(g.get("dt", 0.005)), dt=0.0, n_steps=0, t_end_fixed=None,
                     arias_start=float(g.get("arias_start", 0.05)), system_kwargs={})
    r = row.iloc[0]
    system = system_for(r, inputs, {})
    motion = motion_for(r, inputs, {})
    s = cfg["sensitivity"]
    for nm in s["parameters"]:
        parameter(nm, system)
    return sensitivities(system, motion, {nm: None for nm in s["parameters"]}, mode=s.get("mode", "auto"),
                         rho=float(s.get("rho", 100.0)), n_steps=int(s.get("n_steps", 0)) or None,
                         check_fd=check_fd, fd_step=float(s.get("fd_step", 1e-7)))
