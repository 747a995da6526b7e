"""What a campaign shows the user: its real throughput (the clock of a `run_campaign` call from its start, the
steady rate after the first round of chunks, the time left, DIR/throughput.json and the line the campaign verb
prints) and the passage window it prints at its start."""

import json
import math
import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from helpers import tiny_campaign_toml

from vbi_jax.campaign import THROUGHPUT_FILE, arrival_problems, load_config, prepare, run_campaign, throughput_text
from vbi_jax.campaign import passage_window, passage_window_text
from vbi_jax.campaign._throughput import CampaignBar, CampaignClock
from vbi_jax.cli import main

KEYS = {
    "n_scenarios",
    "wall_s",
    "compile_s",
    "scenarios_per_minute",
    "steady_scenarios_per_minute",
    "workers",
    "mode",
}


def _clock(workers, finished, elapsed):
    clock = CampaignClock(workers, "shared", start=time.perf_counter() - elapsed)
    clock.finished = list(finished)
    return clock


def test_steady_rate_starts_after_the_first_round_of_chunks():
    # two workers: their first chunks (at 50 and 52 s) carry set-up and compilation; 16 scenarios in the
    # 8 s after the second of them: 120 a minute
    clock = _clock(2, [(50.0, 8), (52.0, 8), (56.0, 8), (60.0, 8)], elapsed=60.0)
    assert clock.steady_rate() == pytest.approx(120.0, rel=1e-12)
    left, steady = clock.seconds_left(64)
    assert steady and left == pytest.approx(16.0, rel=1e-6)  # 32 scenarios left at 120 a minute
    rec = clock.record()
    assert set(rec) == KEYS
    assert rec["n_scenarios"] == 32 and rec["compile_s"] == 50.0 and rec["workers"] == 2
    assert rec["scenarios_per_minute"] == pytest.approx(60.0 * 32 / rec["wall_s"], rel=1e-12)
    assert rec["wall_s"] == pytest.approx(60.0, abs=0.5)


def test_before_the_steady_rate_the_time_left_is_an_upper_bound_from_the_start():
    # one chunk of 8 after 40 s: 24 left at the rate so far (compilation included) is at most 120 s
    clock = _clock(1, [(40.0, 8)], elapsed=40.0)
    assert math.isnan(clock.steady_rate())
    left, steady = clock.seconds_left(32)
    assert not steady and left == pytest.approx(120.0, rel=0.02)
    assert math.isnan(clock.record()["steady_scenarios_per_minute"])
    assert _clock(2, [], elapsed=1.0).seconds_left(8) == (None, False)
    # the bar says how its estimate was made and that its rate counts from the start
    text = CampaignBar(clock, 32, enabled=False).postfix()
    assert "since the start" in text and "set-up and compilation included" in text and "at most" in text
    assert "rate after the first round" in CampaignBar(_clock(1, [(40, 8), (44, 8)], 44.0), 32, False).postfix()


def test_throughput_text_states_wall_rate_and_compilation_apart():
    rec = {
        "n_scenarios": 64,
        "wall_s": 39.0,
        "compile_s": 30.0,
        "scenarios_per_minute": 64 / 39.0 * 60,
        "steady_scenarios_per_minute": float("nan"),
        "workers": 2,
        "mode": "shared",
    }
    text = throughput_text(rec)
    assert "64 scenarios in 39.0 s wall time: 98.5 scenarios a minute" in text
    assert "compilation and set-up 30.0 s (before the first chunk's result)" in text
    assert "after the first" not in text  # no steady rate measured: none printed
    assert "after the first round of chunks" in throughput_text({**rec, "steady_scenarios_per_minute": 300.0})


def test_a_campaign_writes_its_throughput_and_the_verb_prints_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("VBI_JAX_CACHE", "off")  # the verb's persistent cache stays off in the tests
    (tmp_path / "campaign.toml").write_text(tiny_campaign_toml("tput", batch=2, mode="sequential"))
    pd.DataFrame(
        {
            "scenario_id": np.arange(5),
            "record": "synthetic",
            "seed": np.arange(5),
            "pga_g": 0.1,
            "arrival_time_s": np.linspace(-0.5, 0.3, 5),
            "speed_kmh": 120.0,
        }
    ).to_csv(tmp_path / "scenarios.csv", index=False)
    tic = time.perf_counter()
    df = run_campaign(load_config(tmp_path / "campaign.toml"), tmp_path / "out", progress=False)
    wall = time.perf_counter() - tic
    rec = json.loads((tmp_path / "out" / THROUGHPUT_FILE).read_text())
    assert set(rec) == KEYS and rec == pytest.approx(df.attrs["throughput"], nan_ok=True)
    assert rec["n_scenarios"] == 5 and rec["workers"] == 1 and rec["mode"] == "sequential"
    # the wall time is the call's (set-up included), the first result comes before its end
    assert 0.9 * wall <= rec["wall_s"] <= wall
    assert 0 < rec["compile_s"] < rec["wall_s"]
    assert rec["scenarios_per_minute"] == pytest.approx(60 * 5 / rec["wall_s"], rel=1e-12)
    assert rec["steady_scenarios_per_minute"] > rec["scenarios_per_minute"]  # the first chunk compiles
    # the verb: a call with nothing left keeps the file and says so
    assert main(["campaign", str(tmp_path / "campaign.toml"), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    assert "throughput: nothing left to compute" in capsys.readouterr().out
    assert json.loads((tmp_path / "out" / THROUGHPUT_FILE).read_text()) == pytest.approx(rec, nan_ok=True)
    assert main(["campaign", str(tmp_path / "campaign.toml"), "--out", str(tmp_path / "again"), "--workers", "1"]) == 0
    out = capsys.readouterr()
    assert "throughput: 5 scenarios in" in out.out
    assert "compilation and set-up" in out.out
    # the bar's clock runs from the campaign's start: its elapsed time covers the first chunk's
    assert "since the start" in out.err and "set-up and compilation included" in out.err
    # and the campaign starts with its passage window ([run] t_end = 0.6 s ends the run)
    assert "passage window: arrivals in [-4, 0.6] s put the shaking on the deck while the train crosses" in out.err
    # a caller's start: the command line gives its own, so that the wall time it prints includes its imports
    early = time.perf_counter() - 100.0
    df = run_campaign(load_config(tmp_path / "campaign.toml"), tmp_path / "early", progress=False, started=early)
    assert 100.0 < df.attrs["throughput"]["wall_s"] <= time.perf_counter() - early
    assert df.attrs["throughput"]["compile_s"] > 100.0


def test_the_passage_window_is_where_the_arrival_checks_let_the_shaking_act(tmp_path):
    # without [run] t_end the run ends as the last axle leaves the deck: the window's end scales as 1 / speed
    (tmp_path / "c.toml").write_text(tiny_campaign_toml("window").replace("t_end = 0.6", ""))
    cfg = load_config(tmp_path / "c.toml")
    scen = pd.DataFrame({"scenario_id": [0, 1], "record": "synthetic", "speed_kmh": [100.0, 140.0]})
    inputs = prepare(cfg, scen)
    low, fast, slow = passage_window(inputs, scen["speed_kmh"])
    at_100 = eqx.tree_at(lambda s: s.train.speed, inputs.system, jnp.asarray(100 / 3.6))
    assert slow == pytest.approx(float(at_100.passage_time()), rel=1e-12)
    assert slow / fast == pytest.approx(1.4, rel=1e-12) and low == -4.0  # [ground] duration_s = 4
    rows = pd.DataFrame(
        {
            "arrival_time_s": [low + 1e-3, low - 1e-3, slow - 1e-3, slow + 1e-3, fast - 1e-3, fast + 1e-3],
            "speed_kmh": [100.0, 100.0, 100.0, 100.0, 140.0, 140.0],
        }
    )
    acts = [not p for p in arrival_problems(rows, inputs)]
    assert acts == [True, False, True, False, True, False]
    text = passage_window_text(inputs, scen["speed_kmh"])
    assert text.startswith(f"passage window: arrivals in [-4, {fast:.4g} .. {slow:.4g}] s put the shaking on the deck")
    assert "first axle at the deck entry" in text and "at 140 km/h" in text
