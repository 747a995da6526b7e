"""Typed, frozen sections of the configuration files, parsed once from a checked TOML table.

Each class lists the keys of one table of `CAMPAIGN_SCHEMA` / `SENSITIVITY_SCHEMA` as fields with the
schema's defaults (a test holds them equal), in SI units. `from_table` takes a table that `check_keys` has
passed; values are cast to the field's type (TOML's `25` for a float key becomes 25.0). The campaign and
sensitivity configurations (`vbi_jax.campaign.CampaignConfig`, `vbi_jax.sensitivity.SensitivityConfig`)
are built from these.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import ClassVar

from ._schema import CAMPAIGN_SCHEMA, DEFAULT_SCENARIO, SENSITIVITY_SCHEMA, Key


def _cast(key: Key, v):
    if v is None:
        return None
    if key.kind == "float":
        return float(v)
    if key.kind == "int":
        return int(v)
    if key.kind == "list of str":
        return tuple(v)
    if key.kind == "table":
        return {
            k: (dict(x) if isinstance(x, Mapping) else list(x) if isinstance(x, (list, tuple)) else x)
            for k, x in v.items()
        }
    return v


class _Section:
    """`from_table(table)`: the section with the table's values, the defaults elsewhere."""

    _keys: ClassVar[dict[str, Key]]

    @classmethod
    def from_table(cls, table: Mapping | None):
        table = dict(table or {})
        return cls(**{k: _cast(cls._keys[k], v) for k, v in table.items() if v is not None})

    def given(self) -> dict:
        """The fields that are not None (None: "not given, the code's default")."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


@dataclasses.dataclass(frozen=True)
class ModelConfig(_Section):
    """`[model]`: the coupled system (`vbi_jax.coupled.build_coupled_system` and the bridge's FE mesh)."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["model"]

    bridge: str | None = None  # a bridge TOML; None: the reference bridge
    vehicle: str | None = None  # a vehicle TOML; None: the CRH380A-type set
    contact: str | None = None  # "knife-edge" | "profile"; None: the vehicle file's, else "knife-edge"
    speed_kmh: float | None = None  # km/h; None: DEFAULT_SCENARIO's
    n_vehicles: int = 10
    spacing: float = 25.0  # m
    front_axle_arc_length: float = 0.0  # m
    n_modes: int | None = None  # None: every mode up to f_max
    f_max: float = 30.0  # Hz
    irregularity: bool = True
    irregularity_seed: int = 0
    spectrum: str = "low"
    deck_grid_step: float = 3.0  # m
    baumgarte: float = 60.0  # 1/s
    approach_length: float = 60.0  # m
    taper_length: float = 20.0  # m
    rail_transition_length: float = 3.0  # m
    max_deck_element: float | None = None  # m; None: the bridge file's (the reference's 1.5)
    pier_elements: int | None = None  # None: the bridge file's (the reference's 8)
    stiffness: str | None = None  # None: the bridge file's (the reference's "effective")

    #: the fields that change the bridge's FE model (`BridgeSpec`) when given, not `build_coupled_system`'s
    BRIDGE_FIELDS: ClassVar[tuple[str, ...]] = ("max_deck_element", "pier_elements", "stiffness")
    #: the fields that name the case's files, its contact model and its speed (`vbi_jax.scenario.model_case`)
    CASE_FIELDS: ClassVar[tuple[str, ...]] = ("bridge", "vehicle", "contact", "speed_kmh")

    def bridge_kwargs(self) -> dict:
        """The bridge-mesh fields given (they override the bridge file's)."""
        return {k: getattr(self, k) for k in self.BRIDGE_FIELDS if getattr(self, k) is not None}

    @property
    def default_speed_kmh(self) -> float:
        """The speed of the scenarios whose table sets none (km/h): `speed_kmh`, else `DEFAULT_SCENARIO`'s."""
        return float(DEFAULT_SCENARIO["speed_kmh"] if self.speed_kmh is None else self.speed_kmh)

    def system_kwargs(self) -> dict:
        """The keyword arguments of `build_coupled_system` besides the bridge, the vehicle and the speed
        (n_modes only when given)."""
        skip = self.BRIDGE_FIELDS + self.CASE_FIELDS
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip}
        if out["n_modes"] is None:
            del out["n_modes"]
        return out


@dataclasses.dataclass(frozen=True)
class GroundConfig(_Section):
    """`[ground]`: where the records are and the common grid of the motions."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["ground"]

    records: str = ""  # a folder; "": synthetic motions only
    duration_s: float = 30.0  # s
    dt: float = 0.005  # s
    arias_start: float = 0.05  # -


@dataclasses.dataclass(frozen=True)
class CampaignOptions(_Section):
    """`[campaign]`: its name, the chunk size and how chunks run."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["campaign"]

    name: str = "campaign"
    batch: int | None = None  # None: `vbi_jax.campaign.default_batch`
    mode: str | None = None  # None: `vbi_jax.campaign.default_mode(backend)`


@dataclasses.dataclass(frozen=True)
class ScenariosConfig(_Section):
    """`[scenarios]`: exactly one of a file, a grid or distributions to sample."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["scenarios"]

    file: str | None = None
    grid: dict | None = None  # scenario column -> list of values
    distributions: dict | None = None  # scenario column -> {dist, ...}
    n: int = 10
    seed: int = 0
    method: str = "monte-carlo"


@dataclasses.dataclass(frozen=True)
class RunConfig(_Section):
    """`[run]`: the end time and the step of every run (0: computed), over which part of it each vehicle's
    peaks count (`vbi_jax.coupled.PeakWindow`: `peak_window` "deck" or "run", with the deck's
    `settling_distance`), and whether speeds that are unsafe in steady curving run (`allow_unsafe`)."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["run"]

    t_end: float = 0.0  # s; 0: the slowest scenario's passage
    dt: float = 0.0  # s; 0: the production default
    peak_window: str = "deck"  # "deck": each vehicle's passage of the deck; "run": the whole run
    settling_distance: float = 0.0  # m before the deck (peak_window = "deck")
    allow_unsafe: bool = False


@dataclasses.dataclass(frozen=True)
class SafetyConfig(_Section):
    """`[safety]`: the EN 14363-style evaluation (`vbi_jax.metrics.EN14363Evaluation`)."""

    _keys: ClassVar = CAMPAIGN_SCHEMA["safety"]

    window_m: float = 2.0  # m
    cutoff_hz: float = 20.0  # Hz
    filter_order: int = 4
    flange_climb_distance_m: float = 2.0  # m
    flange_angle: float | None = None  # rad; None: the contact parameters'
    mu: float | None = None  # -; None: the contact parameters'


@dataclasses.dataclass(frozen=True)
class SensitivityOptions(_Section):
    """`[sensitivity]`: the parameters to differentiate with respect to and how (a campaign's table takes
    `parameters` and `rho` only; the sensitivity verb's all)."""

    _keys: ClassVar = SENSITIVITY_SCHEMA["sensitivity"]

    parameters: tuple[str, ...] = ("speed_kmh",)
    rho: float = 100.0
    mode: str = "auto"
    fd_step: float = 1e-7
    n_steps: int = 0  # 0: the production step
