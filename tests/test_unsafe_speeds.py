"""Speeds that are unsafe in steady curving are refused before compute, with the figures, and run with the
override: a tiny campaign (`[run] allow_unsafe`, `vbi-jax campaign --allow-unsafe`; the demo's in
test_demo_verb.py)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from helpers import tiny_campaign_toml

from vbi_jax import Status, VbiInputError, cli
from vbi_jax.campaign import load_config, prepare, run_campaign
from vbi_jax.scenario import steady_curving

SAFE_KMH, UNSAFE_KMH = 120.0, 250.0


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("unsafe")
    (d / "campaign.toml").write_text(tiny_campaign_toml("unsafe", batch=3, mode="sequential"))
    scen = pd.DataFrame(
        {
            "scenario_id": [0, 1, 2],
            "record": "synthetic",
            "seed": [1, 2, 3],
            "pga_g": 0.1,
            "arrival_time_s": [0.0, 0.0, 0.5],  # the last: the wheel lifts before the shaking arrives
            "speed_kmh": [SAFE_KMH, UNSAFE_KMH, UNSAFE_KMH + 0.01],  # the last two: one speed at 0.1 km/h
        }
    )
    scen.to_csv(d / "scenarios.csv", index=False)
    return d


def test_the_tiny_campaign_is_unsafe_at_one_of_its_speeds(tiny):
    # the premise, from the tiny model's own curve and cant
    cfg = load_config(tiny / "campaign.toml")
    system = prepare(cfg, pd.read_csv(tiny / "scenarios.csv")).system
    table = steady_curving(system, [SAFE_KMH, UNSAFE_KMH]).set_index("speed_kmh")
    assert not table.loc[SAFE_KMH, "exceeds_limits"]
    assert table.loc[UNSAFE_KMH, "exceeds_limits"] and table.loc[UNSAFE_KMH, "contact_loss"]


def test_an_unsafe_campaign_is_refused_before_compute(tiny):
    out = tiny / "refused"
    with pytest.raises(VbiInputError) as e:
        run_campaign(load_config(tiny / "campaign.toml"), out, progress=False)
    text = str(e.value)
    assert e.value.field == "scenarios.speed_kmh" and e.value.source == str(tiny / "campaign.toml")
    assert "at 1 of 2 speeds" in text  # 250 and 250.01 km/h are one speed
    assert "250 km/h: cant deficiency" in text and "mm, steady Q/P" in text and "(limit 0.8), offload" in text
    assert "a wheel loses contact" in text and "120 km/h" not in text
    assert "[run] allow_unsafe = true" in text and "--allow-unsafe" in text
    assert not (out / "config.json").exists()  # nothing stored: a corrected run is not "another campaign"


def test_the_override_runs_it_with_a_warning(tiny, capsys):
    out = tiny / "allowed"
    rc = cli.main(
        ["campaign", str(tiny / "campaign.toml"), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
        + ["--allow-unsafe"]
    )
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "warning" in captured.err and "250 km/h: cant deficiency" in captured.err
    res = pd.read_parquet(out / "results")
    res = res.sort_values("scenario_id").reset_index(drop=True)
    assert len(res) == 3 and res.loc[0, "status"] == 0
    assert (res.loc[1:, "status"] != 0).all() and np.isfinite(res.loc[1:, "contact_loss_time_s"]).all()
    # the contact is lost in steady curving, at the start: before an arrival at 0.5 s, not before one at 0
    assert res.loc[2, "contact_loss_time_s"] < 0.5 and res.loc[2, "status"] & Status.BEFORE_EARTHQUAKE
    assert not res.loc[1, "status"] & Status.BEFORE_EARTHQUAKE
    stored = json.loads((out / "config.json").read_text())
    assert "allow_unsafe" not in json.dumps(stored)  # how one call treats the check, not the campaign
    # a resume without the flag is the same campaign (the check ran when it started)
    assert (
        cli.main(["campaign", str(tiny / "campaign.toml"), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    )


def test_the_config_key_is_the_same_override(tiny):
    cfg = load_config(tiny / "campaign.toml").updated({"run": {"allow_unsafe": True}})
    assert cfg.run.allow_unsafe and "run" in cfg.public() and "allow_unsafe" not in cfg.public()["run"]
    with pytest.raises(VbiInputError, match="allow_unsafe: expected"):
        load_config(tiny / "campaign.toml").updated({"run": {"allow_unsafe": "yes"}})


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("pga_g = 0.1", "pga_g = 50.0", "expected a finite target PGA in (0, 2] g"),
        ("speed_kmh = 120.0", "speed_kmh = -250.0", "expected a finite speed in (0, 500] km/h"),
        ("speed_kmh = 120.0", "speed_kmh = 250.0", "250 km/h: cant deficiency"),
    ],
)
def test_the_sensitivity_verb_checks_the_same_ranges_and_the_steady_state(old, new, message, tmp_path, capsys):
    from vbi_jax.sensitivity import EXAMPLE_SENSITIVITY_CONFIG

    assert old in EXAMPLE_SENSITIVITY_CONFIG
    cfg = tmp_path / "sensitivity.toml"
    cfg.write_text(EXAMPLE_SENSITIVITY_CONFIG.replace(old, new))
    assert cli.main(["sensitivity", str(cfg)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert message in err
    if "cant deficiency" in message:
        assert "scenario.speed_kmh" in err and "pass --allow-unsafe" in err
