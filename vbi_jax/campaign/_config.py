"""The campaign configuration, parsed once into a frozen, typed object (`CampaignConfig`)."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from pathlib import Path

from .._errors import VbiInputError, read_toml
from ..metrics import EN14363Evaluation
from ..scenario import (
    CAMPAIGN_SCHEMA,
    SENSITIVITY_PARAMETERS,
    CampaignOptions,
    GroundConfig,
    ModelConfig,
    RunConfig,
    SafetyConfig,
    ScenariosConfig,
    SensitivityOptions,
    check_keys,
    model_case,
    scenario_grid,
    validate_scenarios,
)


@dataclasses.dataclass(frozen=True)
class CampaignConfig:
    """A checked campaign configuration (`[campaign]`, `[model]`, `[ground]`, `[scenarios]`, `[run]`,
    `[safety]`, `[sensitivity]`; every key in docs/configuration.md). `sensitivity` is None without that
    table; `en14363` is the `vbi_jax.metrics.EN14363Evaluation` of `[safety]` (its defaults without one),
    parsed once, by `check_config`. `base_dir`: the configuration file's folder (relative paths start
    there); `source`: the file, for error messages; `tables`: the tables as given (what the results folder
    stores as config.json and compares on a resume). Build it with `load_config(path)` or
    `CampaignConfig.from_tables(dict)`; change it with `updated`."""

    campaign: CampaignOptions
    model: ModelConfig
    ground: GroundConfig
    scenarios: ScenariosConfig
    run: RunConfig
    safety: SafetyConfig
    sensitivity: SensitivityOptions | None
    en14363: EN14363Evaluation
    base_dir: str = "."
    source: str = "config"
    tables: dict = dataclasses.field(default_factory=dict, repr=False)

    @classmethod
    def from_tables(cls, tables: Mapping, *, source: str = "config", base_dir=None) -> "CampaignConfig":
        """Check `tables` (a parsed TOML file: {table: {key: value}}) and parse it. A `_base` entry (the
        folder of relative paths) is taken as `base_dir` when that is not given."""
        tables = copy.deepcopy(dict(tables))
        base = tables.pop("_base", None)
        base_dir = str(base_dir if base_dir is not None else (base if base is not None else "."))
        tables.setdefault("campaign", {})
        en14363 = check_config(tables, source=source)
        sens = tables.get("sensitivity")
        model = ModelConfig.from_table(tables.get("model"))
        model_case(model, base_dir, source=source)  # the bridge and vehicle files checked before any compute
        return cls(
            campaign=CampaignOptions.from_table(tables.get("campaign")),
            model=model,
            ground=GroundConfig.from_table(tables.get("ground")),
            scenarios=ScenariosConfig.from_table(tables.get("scenarios")),
            run=RunConfig.from_table(tables.get("run")),
            safety=SafetyConfig.from_table(tables.get("safety")),
            sensitivity=None if sens is None else SensitivityOptions.from_table(sens),
            en14363=en14363,
            base_dir=base_dir,
            source=source,
            tables=tables,
        )

    def updated(self, changes: Mapping) -> "CampaignConfig":
        """A new configuration with `changes` ({table: {key: value}} merged key by key; a table given as
        None is removed), checked again."""
        tables = copy.deepcopy(self.tables)
        for table, body in changes.items():
            if body is None:
                tables.pop(table, None)
            else:
                tables.setdefault(table, {}).update(copy.deepcopy(dict(body)))
        return CampaignConfig.from_tables(tables, source=self.source, base_dir=self.base_dir)

    def public(self) -> dict:
        """The tables as given (a copy): what the results folder stores, without `[run] allow_unsafe` (how one
        invocation treats the check before compute, not part of the campaign: a resume need not repeat it)."""
        tables = copy.deepcopy(self.tables)
        run = tables.get("run")
        if isinstance(run, dict) and "allow_unsafe" in run:
            del run["allow_unsafe"]
            if not run:
                del tables["run"]
        return tables

    def evaluation(self) -> EN14363Evaluation:
        """The `vbi_jax.metrics.EN14363Evaluation` of `[safety]` (its defaults without one): `en14363`."""
        return self.en14363


def as_config(cfg) -> CampaignConfig:
    """`cfg` itself if it is a `CampaignConfig`, else the checked configuration of those tables."""
    return cfg if isinstance(cfg, CampaignConfig) else CampaignConfig.from_tables(cfg)


def load_config(path) -> CampaignConfig:
    """Read and check a campaign TOML file (see `EXAMPLE_CONFIG`) before any compute.

    Arguments:
        path: the TOML file; relative paths in it start at its folder (the config's `base_dir`).

    Returns:
        The checked `CampaignConfig`. Raises `VbiInputError` for a missing file, bad TOML or a bad table or key;
        errors name the file, the table and the key."""
    p = Path(path)
    tables = read_toml(p, "campaign configuration")
    return CampaignConfig.from_tables(tables, source=str(p), base_dir=str(p.resolve().parent))


def check_config(tables: Mapping, source: str = "config") -> EN14363Evaluation:
    """Check a campaign configuration before any compute: every table and key known, typed and in range
    (`vbi_jax.scenario.CAMPAIGN_SCHEMA`, listed in docs/configuration.md), the scenarios' definition
    complete, a grid's values valid, the sensitivity parameters and the `[safety]` evaluation known.

    **Arguments:**

    - `tables`: the parsed configuration, {table: {key: value}} (a TOML file as `tomllib` reads it).
    - `source`: the file (or other origin) the errors name.

    **Returns:**

    The `vbi_jax.metrics.EN14363Evaluation` of `[safety]` (its defaults without one).

    **Raises:**

    `VbiInputError` naming `source`, the table and the key of the first problem found.
    """
    check_keys(tables, CAMPAIGN_SCHEMA, source=source)  # types and ranges of every key (batch, mode, ground, ...)
    sc = tables.get("scenarios", {})
    modes = [k for k in ("file", "grid", "distributions") if k in sc]
    if len(modes) != 1:
        raise VbiInputError(
            f"give exactly one of scenarios.file, [scenarios.grid], [scenarios.distributions]; got {modes or 'none'}",
            source=source,
            field="scenarios",
        )
    if "grid" in sc:  # values given in the file: wrong ones are the file's error, before compute
        try:
            validate_scenarios(scenario_grid(**sc["grid"]))
        except VbiInputError as exc:
            raise VbiInputError(str(exc), source=source, field="scenarios.grid") from None
    sens = tables.get("sensitivity")
    if sens is not None:
        if "parameters" not in sens:
            raise VbiInputError(
                "expected a non-empty list of parameter names", source=source, field="sensitivity.parameters"
            )
        for nm in sens["parameters"]:
            if nm not in SENSITIVITY_PARAMETERS and "." not in nm:
                raise VbiInputError(
                    f"unknown parameter {nm!r}; expected one of {sorted(SENSITIVITY_PARAMETERS)} or a path into "
                    "the system",
                    source=source,
                    field="sensitivity.parameters",
                )
    return EN14363Evaluation.from_dict(tables.get("safety", {}) or {}, source=source)
