"""Strict configuration files: unknown tables and keys (with the nearest known key), wrong types and values out
of range fail before any compute, naming the file and the key; docs/configuration.md lists exactly the
schema's keys, whose defaults are the code's."""

import dataclasses
import inspect
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vbi_jax._errors import VbiInputError
from vbi_jax.campaign import load_config
from vbi_jax.scenario import CAMPAIGN_SCHEMA, SENSITIVITY_SCHEMA, ModelConfig, configuration_markdown, scenario_problems
from vbi_jax.sensitivity import EXAMPLE_SENSITIVITY_CONFIG, load_sensitivity_config

DOCS = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"

GRID = textwrap.dedent("""
    [campaign]
    name = "t"
    batch = 4

    [model]
    n_vehicles = 1

    [ground]
    duration_s = 4.0

    [scenarios.grid]
    arrival_time_s = [0.0, 1.0, 2.0]
    pga_g = [0.1]
    """)


def _write(tmp_path, text, name="campaign.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_reference_page_lists_exactly_the_schema():
    assert DOCS.read_text() == configuration_markdown() + "\n", "regenerate docs/configuration.md"
    text = DOCS.read_text()
    for schema in (CAMPAIGN_SCHEMA, SENSITIVITY_SCHEMA):
        for table, keys in schema.items():
            assert f"### [{table}]" in text
            for k in keys:
                assert f"| `{k}` |" in text


def test_schema_defaults_are_the_codes():
    from vbi_jax.bridge import BridgeSpec
    from vbi_jax.coupled import build_coupled_system
    from vbi_jax.metrics import EN14363Evaluation

    sig = {
        k: v.default
        for k, v in inspect.signature(build_coupled_system).parameters.items()
        if k not in ("spec", "modal", "vehicle", "speed")
    }  # speed: the scenarios' speed_kmh
    spec = BridgeSpec()
    model = CAMPAIGN_SCHEMA["model"]
    case_keys = {"max_deck_element", "pier_elements", "stiffness", "bridge", "vehicle", "contact", "speed_kmh"}
    assert set(model) == set(sig) | case_keys
    for k, v in sig.items():
        assert model[k].default == v, k
    for k in ("max_deck_element", "pier_elements", "stiffness"):  # not given: the bridge file's
        assert model[k].default is None, k
        assert f"{getattr(spec, k)!r}".strip("'") in model[k].doc, k  # the reference's value, in its doc
    for k in ("bridge", "vehicle", "contact", "speed_kmh"):  # not given: the reference case
        assert model[k].default is None, k
    assert ModelConfig().default_speed_kmh / 3.6 == inspect.signature(build_coupled_system).parameters["speed"].default
    fields = {f.name: f.default for f in dataclasses.fields(EN14363Evaluation)}
    assert {k: key.default for k, key in CAMPAIGN_SCHEMA["safety"].items()} == fields


@pytest.mark.parametrize(
    "edit, match",
    [
        (
            ("arrival_time_s = [", "arival_time_s = ["),
            r"unknown scenario column 'arival_time_s'.*did you mean 'arrival_time_s'",
        ),
        (("batch = 4", "bach = 4"), r"unknown key 'bach' in \[campaign\].*did you mean 'batch'"),
        (("duration_s = 4.0", "duraton_s = 4.0"), r"unknown key 'duraton_s' in \[ground\].*did you mean 'duration_s'"),
        (("[ground]", "[grond]"), r"unknown table \[grond\].*did you mean 'ground'"),
        (("n_vehicles = 1", "n_vehicle = 1"), r"unknown key 'n_vehicle' in \[model\].*did you mean 'n_vehicles'"),
        (("batch = 4", 'batch = "4"'), r"campaign.batch: expected an int, got '4'"),
        (("batch = 4", "batch = 0"), r"campaign.batch: expected a finite value \[1, 100000\], got 0"),
        (("duration_s = 4.0", "duration_s = -4.0"), r"ground.duration_s: expected a finite value > 0 s, got -4.0"),
        (("n_vehicles = 1", 'n_vehicles = 1\nstiffness = "cracked"'), r"expected one of \['effective', 'uncracked'\]"),
        (
            ("pga_g = [0.1]", "pga_g = [0.1, 1e6]"),
            r"scenarios.grid: scenario 1: pga_g: pga_g=1000000.0: expected a "
            r"finite target PGA in \(0, 2\] g",
        ),
        (("pga_g = [0.1]", "pga_g = [0.1]\nspeed_kmh = [-120.0]"), r"speed_kmh=-120.0: expected a finite speed"),
    ],
)
def test_bad_campaign_files_fail_before_compute(tmp_path, edit, match):
    p = _write(tmp_path, GRID.replace(*edit))
    with pytest.raises(VbiInputError, match=match) as e:
        load_config(p)
    assert str(p) in str(e.value)  # the file


def test_good_campaign_file_loads(tmp_path):
    cfg = load_config(_write(tmp_path, GRID))
    assert cfg.campaign.batch == 4


def test_bad_sensitivity_files_fail_before_compute(tmp_path):
    for old, new, match in (
        ("rho = 100.0", "rhoo = 100.0", r"unknown key 'rhoo' in \[sensitivity\].*did you mean 'rho'"),
        ('mode = "auto"', 'mode = "backward"', r"expected one of \['forward', 'reverse', 'auto'\]"),
        ("fd_step = 1e-7", "fd_step = 0.0", r"sensitivity.fd_step: expected a finite value > 0, got 0.0"),
        ("[scenario]", "[scenarios]", r"unknown table \[scenarios\].*did you mean 'scenario'"),
    ):
        assert old in EXAMPLE_SENSITIVITY_CONFIG
        p = _write(tmp_path, EXAMPLE_SENSITIVITY_CONFIG.replace(old, new), "s.toml")
        with pytest.raises(VbiInputError, match=match):
            load_sensitivity_config(p)
    assert load_sensitivity_config(_write(tmp_path, EXAMPLE_SENSITIVITY_CONFIG, "ok.toml")).sensitivity.rho == 100.0


def test_scenario_rows_out_of_range_are_flagged():
    df = pd.DataFrame(
        {
            "scenario_id": [0, 1, 2, 3, 4, 5],
            "pga_g": [0.1, 1e6, 2.0, 0.1, 0.1, np.nan],
            "scale": [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
            "bridge_damping_ratio": [0.02, 0.02, 0.02, 1.5, np.nan, 0.02],
            "secondary_damping_scale": [1.0, 1.0, 1.0, 1.0, -1.0, 1.0],
        }
    )
    p = scenario_problems(df).tolist()
    assert p[0] == "" and p[2] == ""  # 2 g is the bound, inside it
    assert "pga_g=1000000.0" in p[1] and "(0, 2] g" in p[1]
    assert "bridge_damping_ratio=1.5: expected a damping ratio in (0, 1)" in p[3]
    assert "secondary_damping_scale=-1.0: expected a factor > 0" in p[4]
    assert "scale=0.0: expected a finite scale factor > 0" in p[5]


def test_a_set_up_error_leaves_nothing_behind(tmp_path):
    # a configuration that passes the key checks but fails in the set-up (no bridge mode below 0.01 Hz):
    # nothing is written, so the corrected run into the same folder is not refused as a different campaign
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from helpers import tiny_campaign_toml
    from vbi_jax.campaign import run_campaign

    p = _write(tmp_path, tiny_campaign_toml("setup").replace("f_max = 8.0", "f_max = 0.01"))
    pd.DataFrame(
        {
            "scenario_id": [0],
            "record": "synthetic",
            "seed": [1],
            "pga_g": 0.1,
            "arrival_time_s": 0.0,
            "speed_kmh": 120.0,
        }
    ).to_csv(tmp_path / "scenarios.csv", index=False)
    with pytest.raises(VbiInputError, match="f_max"):
        run_campaign(load_config(p), tmp_path / "out", progress=False, workers=1)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_typed_sections_are_the_schema():
    # every section's fields are its table's keys, with the schema's defaults; the objects are frozen
    from vbi_jax.scenario import (
        CampaignOptions,
        GroundConfig,
        ModelConfig,
        RunConfig,
        SafetyConfig,
        ScenariosConfig,
        SensitivityOptions,
    )

    for cls, keys in (
        (CampaignOptions, CAMPAIGN_SCHEMA["campaign"]),
        (ModelConfig, CAMPAIGN_SCHEMA["model"]),
        (GroundConfig, CAMPAIGN_SCHEMA["ground"]),
        (ScenariosConfig, CAMPAIGN_SCHEMA["scenarios"]),
        (RunConfig, CAMPAIGN_SCHEMA["run"]),
        (SafetyConfig, CAMPAIGN_SCHEMA["safety"]),
        (SensitivityOptions, SENSITIVITY_SCHEMA["sensitivity"]),
    ):
        fields = {f.name: f.default for f in dataclasses.fields(cls)}
        assert set(fields) == set(keys), cls.__name__
        for k, key in keys.items():
            if key.default is not None and k != "parameters":
                assert fields[k] == key.default, (cls.__name__, k)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ModelConfig().n_vehicles = 3


def test_campaign_config_is_typed_and_rechecked(tmp_path):
    from vbi_jax.campaign import CampaignConfig

    text = GRID.replace("n_vehicles = 1", "n_vehicles = 1\nspacing = 26")  # a TOML int for a float key
    cfg = load_config(_write(tmp_path, text))
    assert isinstance(cfg, CampaignConfig) and cfg.model.spacing == 26.0 and isinstance(cfg.model.spacing, float)
    assert cfg.ground.duration_s == 4.0 and cfg.ground.dt == 0.005  # given / the default
    assert cfg.scenarios.grid["arrival_time_s"] == [0.0, 1.0, 2.0] and cfg.sensitivity is None
    assert cfg.base_dir == str(tmp_path.resolve()) and cfg.public()["campaign"] == {"name": "t", "batch": 4}
    wider = cfg.updated({"ground": {"duration_s": 8.0}})
    assert wider.ground.duration_s == 8.0 and cfg.ground.duration_s == 4.0  # a new object; the old one unchanged
    with pytest.raises(VbiInputError, match=r"ground.duration_s: expected a finite value > 0 s, got -1.0"):
        cfg.updated({"ground": {"duration_s": -1.0}})
    with pytest.raises(VbiInputError, match=r"unknown key 'bach' in \[campaign\]"):
        CampaignConfig.from_tables({"campaign": {"bach": 3}, "scenarios": {"file": "x.csv"}})


def test_sensitivity_config_is_typed(tmp_path):
    from vbi_jax.sensitivity import SensitivityConfig

    cfg = load_sensitivity_config(_write(tmp_path, EXAMPLE_SENSITIVITY_CONFIG, "s.toml"))
    assert isinstance(cfg, SensitivityConfig)
    assert cfg.sensitivity.parameters[0] == "speed_kmh" and cfg.sensitivity.rho == 100.0
    assert cfg.model.n_vehicles == 1 and cfg.scenario["speed_kmh"] == 120.0
    bare = load_sensitivity_config(_write(tmp_path, "[scenario]\nspeed_kmh = 90.0\n", "bare.toml"))
    assert bare.sensitivity.parameters == ("speed_kmh",) and bare.model.n_vehicles == 10  # the defaults


def test_model_section_builds_what_the_keywords_build():
    # the typed [model] passes every key to build_coupled_system / BridgeSpec: its defaults are theirs
    from vbi_jax.scenario import ModelConfig

    m = ModelConfig.from_table({"n_vehicles": 2, "spectrum": "high"})
    kw = m.system_kwargs()
    assert kw["n_vehicles"] == 2 and kw["spectrum"] == "high" and "n_modes" not in kw
    assert m.bridge_kwargs() == {}  # the mesh keys not given: the bridge file's
    given = ModelConfig.from_table({"max_deck_element": 6.0, "pier_elements": 4, "stiffness": "uncracked"})
    assert given.bridge_kwargs() == {"max_deck_element": 6.0, "pier_elements": 4, "stiffness": "uncracked"}
    assert not {"bridge", "vehicle", "speed_kmh", "max_deck_element"} & set(given.system_kwargs())
    assert ModelConfig.from_table({"n_modes": 12}).system_kwargs()["n_modes"] == 12


@pytest.mark.parametrize(
    "arrivals, match",
    [
        (
            "[0.0, 50.0]",
            r"scenarios.grid.arrival_time_s: 1 of 2 scenarios: arrival_time_s=50 s is after the run ends "
            r"\(\d+\.?\d* s: the last axle leaves the deck at 120 km/h\)",
        ),
        (
            "[-9.0, 0.0]",
            r"scenarios.grid.arrival_time_s: 1 of 2 scenarios: arrival_time_s=-9 s < -4 s \(\[ground\] "
            r"duration_s\): the shaking is over",
        ),
    ],
)
def test_arrival_outside_the_run_fails_before_compute(tmp_path, arrivals, match):
    from vbi_jax.campaign import run_campaign

    text = GRID.replace("[0.0, 1.0, 2.0]", arrivals).replace(
        "n_vehicles = 1", "n_vehicles = 1\nf_max = 8.0\nmax_deck_element = 6.0\npier_elements = 4"
    )
    cfg = load_config(_write(tmp_path, text))
    with pytest.raises(VbiInputError, match=match):
        run_campaign(cfg, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # nothing left behind
