"""Campaign scenario tables (grids, sampling, files, validation) and the resumable Parquet results store,
including a SIGKILLed writer that is resumed. Each sampling distribution, under Monte Carlo and Latin hypercube,
is tested against its `scipy.stats` counterpart (Kolmogorov-Smirnov, or chi-square for the discrete ones), and
deliberately wrong distributions are rejected by the same tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from vbi_jax._errors import VbiInputError
from vbi_jax.campaign import CampaignStore
from vbi_jax.scenario import (
    DEFAULT_SCENARIO,
    SCENARIO_COLUMNS,
    sample_scenarios,
    scenario_grid,
    scenario_problems,
    scenarios_from_file,
    validate_scenarios,
)

REPO = Path(__file__).resolve().parents[1]

SPECS = {
    "arrival_time_s": {"dist": "uniform", "low": -5, "high": 10},
    "pga_g": {"dist": "lognormal", "median": 0.1, "beta": 0.5},
    "record": {"dist": "choice", "values": ["a", "b"]},
    "seed": {"dist": "integers", "low": 0, "high": 1000},
    "speed_kmh": {"dist": "normal", "mean": 120, "std": 5},
    "bridge_damping": {"dist": "uniform", "low": 0.01, "high": 0.05},
}


# ------------------------------------------------------------------------------------------------ tables


def test_grid_size_and_contents():
    g = scenario_grid(arrival_time_s=[-2.0, 0.0, 2.0], speed_kmh=[100, 200], bridge_damping=0.02)
    assert len(g) == 6
    assert list(g.columns) == list(SCENARIO_COLUMNS) + ["bridge_damping"]
    assert g["scenario_id"].tolist() == list(range(6))
    assert g["arrival_time_s"].tolist() == [-2.0, -2.0, 0.0, 0.0, 2.0, 2.0]  # first axis slowest
    assert g["speed_kmh"].tolist() == [100.0, 200.0] * 3
    assert set(zip(g["arrival_time_s"], g["speed_kmh"])) == {(a, s) for a in (-2.0, 0.0, 2.0) for s in (100, 200)}
    for col in ("record", "seed", "pga_g", "scale", "incidence_deg", "irregularity_seed"):
        assert (g[col] == DEFAULT_SCENARIO[col]).all()
    assert g["seed"].dtype == np.int64 and g["speed_kmh"].dtype == np.float64
    assert len(scenario_grid()) == 1
    with pytest.raises(VbiInputError, match="speed_kmh"):
        scenario_grid(speed_kmh=[])


def test_sampling_reproducible():
    a = sample_scenarios(50, SPECS, seed=3)
    b = sample_scenarios(50, SPECS, seed=3)
    c = sample_scenarios(50, SPECS, seed=4)
    pd.testing.assert_frame_equal(a, b)
    assert not a["arrival_time_s"].equals(c["arrival_time_s"])
    assert a["scenario_id"].tolist() == list(range(50))
    assert a["arrival_time_s"].between(-5, 10).all()
    assert set(a["record"]) <= {"a", "b"} and a["seed"].between(0, 999).all()
    assert a["seed"].dtype == np.int64 and (a["pga_g"] > 0).all()
    assert (a["irregularity_seed"] == 0).all()  # not sampled: default
    lhs = sample_scenarios(50, SPECS, seed=3, method="latin-hypercube")
    pd.testing.assert_frame_equal(lhs, sample_scenarios(50, SPECS, seed=3, method="latin-hypercube"))
    # lognormal median: about half the samples below 0.1 g (exactly half under LHS with n even)
    assert (lhs["pga_g"] < 0.1).sum() == 25
    with pytest.raises(VbiInputError, match="did you mean 'uniform'"):
        sample_scenarios(5, {"arrival_time_s": {"dist": "unifrom", "low": 0, "high": 1}})
    with pytest.raises(VbiInputError, match="high > low"):
        sample_scenarios(5, {"arrival_time_s": {"dist": "uniform", "low": 1, "high": 0}})
    with pytest.raises(VbiInputError, match="method"):
        sample_scenarios(5, SPECS, method="sobol")


def test_latin_hypercube_stratified():
    n = 40
    specs = {
        "u1": {"dist": "uniform", "low": 0, "high": 1},
        "u2": {"dist": "uniform", "low": 0, "high": 1},
        "seed": {"dist": "integers", "low": 0, "high": n},
    }
    s = sample_scenarios(n, specs, seed=11, method="latin-hypercube")
    for col in ("u1", "u2"):
        strata = np.floor(s[col].to_numpy() * n).astype(int)
        assert sorted(strata) == list(range(n))  # exactly one sample per stratum
    assert sorted(s["seed"]) == list(range(n))
    # plain Monte Carlo of the same size almost surely leaves strata empty
    mc = sample_scenarios(n, specs, seed=11)
    assert len(set(np.floor(mc["u1"].to_numpy() * n).astype(int))) < n


# ------------------------------------------------------------------------------------------------ distributions

N_DIST = 2000
P_MIN = 1e-3  # a correct distribution fails a test with this probability (Monte Carlo; never under LHS)

#: every continuous distribution of `sample_scenarios` with its documented parameters, and the matching
#: frozen `scipy.stats` distribution (lognormal: median and standard deviation of the logarithm)
CONTINUOUS = {
    "arrival_time_s": ({"dist": "uniform", "low": -5.0, "high": 10.0}, stats.uniform(loc=-5.0, scale=15.0)),
    "scale": ({"dist": "loguniform", "low": 0.5, "high": 4.0}, stats.loguniform(0.5, 4.0)),
    "speed_kmh": ({"dist": "normal", "mean": 120.0, "std": 5.0}, stats.norm(loc=120.0, scale=5.0)),
    "pga_g": ({"dist": "lognormal", "median": 0.1, "beta": 0.5}, stats.lognorm(s=0.5, scale=0.1)),
}
INTEGERS = ({"dist": "integers", "low": 3, "high": 13}, stats.randint(3, 13))  # 3..12, numpy's [low, high)
CHOICE = {"dist": "choice", "values": ["a", "b", "c"], "p": [0.5, 0.3, 0.2]}


def _sample_all(method, seed=2024):
    specs = {col: spec for col, (spec, _) in CONTINUOUS.items()}
    specs["seed"] = INTEGERS[0]
    specs["record"] = CHOICE
    specs["bridge_damping_ratio"] = {"dist": "constant", "value": 0.02}
    return sample_scenarios(N_DIST, specs, seed=seed, method=method)


@pytest.mark.parametrize("method", ["monte-carlo", "latin-hypercube"])
def test_continuous_distributions_match_scipy(method):
    s = _sample_all(method)
    for col, (_, frozen) in CONTINUOUS.items():
        x = s[col].to_numpy()
        assert x.dtype == np.float64 and x.size == N_DIST
        result = stats.kstest(x, frozen.cdf)
        assert result.pvalue > P_MIN, (col, result)
        # and the moments agree to about 4 standard errors of the mean (LHS: much closer)
        assert abs(x.mean() - frozen.mean()) < 4.0 * frozen.std() / np.sqrt(N_DIST), col
    assert (s["bridge_damping_ratio"] == 0.02).all()


@pytest.mark.parametrize("method", ["monte-carlo", "latin-hypercube"])
def test_discrete_distributions_match_scipy(method):
    # KS is not exact for discrete data: chi-square on the counts, and the empirical CDF against the
    # discrete uniform's at every support point (within the DKW band at 1e-3, sqrt(ln(2 / 1e-3) / (2 n)))
    s = _sample_all(method)
    _, frozen = INTEGERS
    k = s["seed"].to_numpy()
    assert k.dtype == np.int64 and k.min() >= 3 and k.max() <= 12
    support = np.arange(3, 13)
    counts = np.array([(k == v).sum() for v in support])
    assert counts.sum() == N_DIST  # nothing outside [low, high)
    assert stats.chisquare(counts, N_DIST * frozen.pmf(support)).pvalue > P_MIN
    ecdf = np.array([(k <= v).mean() for v in support])
    dkw = np.sqrt(np.log(2.0 / P_MIN) / (2.0 * N_DIST))
    assert np.abs(ecdf - frozen.cdf(support)).max() < dkw
    rec = s["record"].to_numpy()
    counts = np.array([(rec == v).sum() for v in CHOICE["values"]])
    assert counts.sum() == N_DIST
    assert stats.chisquare(counts, N_DIST * np.array(CHOICE["p"])).pvalue > P_MIN


@pytest.mark.parametrize("method", ["monte-carlo", "latin-hypercube"])
def test_sampled_columns_independent(method):
    # one uniform column per spec: no rank correlation between the columns (|Spearman rho| of independent
    # columns is about 1 / sqrt(n) = 0.022)
    s = _sample_all(method)
    cols = list(CONTINUOUS) + ["seed"]
    rho = stats.spearmanr(s[cols].to_numpy()).statistic
    off = rho[~np.eye(len(cols), dtype=bool)]
    assert np.abs(off).max() < 4.0 / np.sqrt(N_DIST)


def test_wrong_distributions_rejected():
    # the same tests have power: plausible mistakes (a shifted median, beta read as a variance, std read as a
    # variance, an inclusive upper bound for integers, a uniform on a log axis read linearly, swapped choice
    # weights) give p-values far below the threshold
    s = _sample_all("monte-carlo")
    wrong = {
        "pga_g": [stats.lognorm(s=0.5, scale=0.11), stats.lognorm(s=np.sqrt(0.5), scale=0.1)],
        "speed_kmh": [stats.norm(loc=120.0, scale=np.sqrt(5.0)), stats.norm(loc=121.0, scale=5.0)],
        "scale": [stats.uniform(loc=0.5, scale=3.5)],
        "arrival_time_s": [stats.uniform(loc=-5.0, scale=16.5)],  # high 11.5
    }
    for col, dists in wrong.items():
        for frozen in dists:
            assert stats.kstest(s[col].to_numpy(), frozen.cdf).pvalue < 1e-6, (col, frozen.kwds, frozen.args)
    k = s["seed"].to_numpy()
    support = np.arange(3, 14)  # 3..13: high included
    counts = np.array([(k == v).sum() for v in support])
    assert stats.chisquare(counts, N_DIST * stats.randint(3, 14).pmf(support)).pvalue < 1e-6
    rec = s["record"].to_numpy()
    counts = np.array([(rec == v).sum() for v in CHOICE["values"]])
    assert stats.chisquare(counts, N_DIST * np.array([0.3, 0.5, 0.2])).pvalue < 1e-6


def test_from_file_fills_defaults(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("record,pga_g,speed_kmh,bridge_damping\nrecA,0.2,100,0.02\nsynthetic,,150,0.03\n")
    s = scenarios_from_file(csv)
    assert list(s.columns) == list(SCENARIO_COLUMNS) + ["bridge_damping"]
    assert s["scenario_id"].tolist() == [0, 1]
    assert s["record"].tolist() == ["recA", "synthetic"]
    assert s["pga_g"].iloc[0] == 0.2 and np.isnan(s["pga_g"].iloc[1])
    assert (s["scale"] == 1.0).all() and (s["seed"] == 0).all()
    pq = tmp_path / "s.parquet"
    s.assign(scenario_id=[7, 9]).to_parquet(pq)
    assert scenarios_from_file(pq)["scenario_id"].tolist() == [7, 9]
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(VbiInputError, match=r"expected a \.csv or \.parquet file"):
        scenarios_from_file(tmp_path / "s.json")
    bad = tmp_path / "bad.csv"
    bad.write_text("seed,speed_kmh\n1.5,100\n")
    with pytest.raises(VbiInputError, match="seed: row 0: expected an integer"):
        scenarios_from_file(bad)


def test_validation_names_row_and_column():
    good = scenario_grid(speed_kmh=[100, 200, 300])
    validate_scenarios(good, records=["recA"])
    cases = [
        ("scale", -1.0, "scale"),
        ("scale", np.inf, "scale"),
        ("pga_g", 0.0, "pga_g"),
        ("speed_kmh", -10.0, "speed_kmh"),
        ("arrival_time_s", np.nan, "arrival_time_s"),
    ]
    for column, value, field in cases:
        bad = good.copy()
        bad.loc[1, column] = value
        with pytest.raises(VbiInputError) as err:
            validate_scenarios(bad)
        assert err.value.field == field
        assert err.value.source == "scenario 1"
        assert str(err.value).startswith(f"scenario 1: {field}: {column}=")
    # NaN pga_g means "use scale": fine
    validate_scenarios(good.assign(pga_g=np.nan))
    bad = good.assign(record=["recA", "recB", "synthetic"])
    with pytest.raises(VbiInputError, match=r"scenario 1: record: record='recB'.*did you mean 'recA'"):
        validate_scenarios(bad, records={"recA"})
    dup = r"row 1 \(scenario 0\): scenario_id: duplicate scenario_id 0 \(also at row 0\)"
    with pytest.raises(VbiInputError, match=dup):
        validate_scenarios(good.assign(scenario_id=[0, 0, 2]))
    late = good.assign(record="recA", arrival_time_s=[0.0, -30.0, -19.0])
    with pytest.raises(VbiInputError, match="shaking is over before the train reaches the deck") as err:
        validate_scenarios(late, records=["recA"], record_duration_s={"recA": 20.0})
    assert err.value.source == "scenario 1" and err.value.field == "arrival_time_s"
    # unknown (e.g. misspelled) columns are kept as extras, not errors
    out = validate_scenarios(good.assign(speed_kph=5.0))
    assert "speed_kph" in out.columns


def test_scenario_problems_flags_bad_rows_only():
    s = scenario_grid(speed_kmh=[100, 200, 300, 400, 500])
    s.loc[1, "scale"] = -2.0
    s.loc[3, "speed_kmh"] = 0.0
    s.loc[3, "record"] = "nope"
    problems = scenario_problems(s, records=["recA"])
    assert problems.index.equals(s.index)
    assert [bool(p) for p in problems] == [False, True, False, True, False]
    assert "scale=-2.0" in problems[1]
    assert "speed_kmh=0.0" in problems[3] and "record='nope'" in problems[3]


# ------------------------------------------------------------------------------------------------ store


def _dummy_results(chunk: pd.DataFrame) -> pd.DataFrame:
    sid = chunk["scenario_id"].to_numpy()
    return pd.DataFrame(
        {
            "scenario_id": sid,
            "status": np.zeros(len(sid), dtype=np.int64),
            "derailment_v1": 0.01 * sid,
            "message": [f"ok {i}" for i in sid],
        }
    )


def test_store_initialise_resume_pending(tmp_path):
    out = tmp_path / "camp"
    scen = scenario_grid(arrival_time_s=np.arange(10.0))
    config = {"bridge": "simple", "dt": 1e-3, "vehicles": 3}
    store = CampaignStore(out)
    assert store.initialise(config, scen, chunk_size=3) is False
    assert (out / "config.json").is_file() and (out / "scenarios.parquet").is_file()
    assert store.n_chunks == 4 and store.pending() == [0, 1, 2, 3]
    assert [len(c) for _, c in store.chunks()] == [3, 3, 3, 1]
    store.write_chunk(2, _dummy_results(store.chunk(2)).iloc[::-1])  # unsorted: stored sorted
    store.write_chunk(0, _dummy_results(store.chunk(0)))
    assert store.pending() == [1, 3]

    again = CampaignStore(out)
    assert again.initialise(dict(config), scen.copy(), chunk_size=3) is True
    assert again.pending() == [1, 3]
    assert again.results()["scenario_id"].tolist() == [0, 1, 2, 6, 7, 8]
    assert again.version == store.version and again.config == config

    with pytest.raises(VbiInputError, match="different campaign.*dt.*another --out"):
        CampaignStore(out).initialise({**config, "dt": 2e-3}, scen, chunk_size=3)
    with pytest.raises(VbiInputError, match="different campaign.*chunk_size"):
        CampaignStore(out).initialise(config, scen, chunk_size=4)
    with pytest.raises(VbiInputError, match="different campaign.*scenario table"):
        CampaignStore(out).initialise(config, scen.assign(speed_kmh=130.0), chunk_size=3)
    with pytest.raises(VbiInputError, match="scenario_id"):
        store.write_chunk(1, _dummy_results(store.chunk(0)))  # wrong ids
    with pytest.raises(VbiInputError, match="index"):
        store.write_chunk(4, _dummy_results(store.chunk(0)))

    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    with pytest.raises(VbiInputError, match="holds no campaign"):
        CampaignStore(tmp_path / "other").initialise(config, scen, chunk_size=3)


def test_store_atomic_and_read_parquet(tmp_path, monkeypatch):
    out = tmp_path / "camp"
    scen = scenario_grid(seed=list(range(7)))
    store = CampaignStore(out)
    store.initialise({"a": 1}, scen, chunk_size=2)
    for i in (3, 1, 0):
        store.write_chunk(i, _dummy_results(store.chunk(i)))
    # a crash in the middle of a write: the writer dies after producing part of the file
    import pyarrow.parquet as pq

    def dying_write(table, f, *args, **kwargs):
        f.write(b"PAR1 partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", dying_write)
    with pytest.raises(KeyboardInterrupt):
        store.write_chunk(2, _dummy_results(store.chunk(2)))
    monkeypatch.undo()
    assert not store.chunk_path(2).exists() and store.pending() == [2]
    assert sorted(p.name for p in (out / "results").iterdir()) == [
        "chunk-00000.parquet",
        "chunk-00001.parquet",
        "chunk-00003.parquet",
    ]
    # a SIGKILL leaves its temporary file behind: simulate one; readers ignore it, the next start removes it
    stale = out / "results" / ".chunk-00002.parquet.tmp-deadbeef"
    stale.write_bytes(b"PAR1 partial")
    expected = pd.concat([_dummy_results(store.chunk(i)) for i in (0, 1, 3)], ignore_index=True)
    pd.testing.assert_frame_equal(store.results(), expected)
    via_pandas = pd.read_parquet(out / "results").sort_values("scenario_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(via_pandas, store.results())
    CampaignStore(out).initialise({"a": 1}, scen, chunk_size=2)
    assert not stale.exists()


_WORKER = textwrap.dedent("""
    import sys, time
    import numpy as np
    import pandas as pd
    from vbi_jax.campaign import CampaignStore, scenario_grid

    def run(directory, pause):
        scen = scenario_grid(arrival_time_s=np.linspace(-5.0, 5.0, 23), speed_kmh=[100.0, 150.0])
        store = CampaignStore(directory)
        store.initialise({"kind": "dummy", "dt": 1e-3}, scen, chunk_size=5)
        for index in store.pending():
            chunk = store.chunk(index)
            sid = chunk["scenario_id"].to_numpy()
            res = pd.DataFrame({"scenario_id": sid, "status": np.zeros(len(sid), dtype=np.int64),
                                "derailment_v1": np.abs(chunk["arrival_time_s"].to_numpy()) / 10.0,
                                "derailment_v2": chunk["speed_kmh"].to_numpy() / 1000.0})
            store.write_chunk(index, res)
            time.sleep(pause)
        return store.results()

    if __name__ == "__main__":
        run(sys.argv[1], float(sys.argv[2]))
""")


def test_store_survives_sigkill(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen(
        [sys.executable, "-c", _WORKER, str(killed), "0.3"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((killed / "results").glob("chunk-*.parquet"))) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    n_done = len(list((killed / "results").glob("chunk-*.parquet")))
    assert 2 <= n_done < 10

    namespace: dict = {}
    exec(compile(_WORKER, "worker", "exec"), namespace)
    resumed = namespace["run"](killed, 0.0)
    reference = namespace["run"](clean, 0.0)
    assert len(resumed) == 46 and resumed["scenario_id"].tolist() == list(range(46))
    pd.testing.assert_frame_equal(resumed, reference)
    pd.testing.assert_frame_equal(
        pd.read_parquet(killed / "results").sort_values("scenario_id").reset_index(drop=True), reference
    )
    assert not [p for p in (killed / "results").iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------------------------------- growing a campaign


def test_monte_carlo_sample_nests_latin_hypercube_does_not():
    # the first 24 rows of a Monte Carlo sample do not change when n grows to 32 (one stream, row by row)
    pd.testing.assert_frame_equal(
        sample_scenarios(32, SPECS, seed=3).iloc[:24], sample_scenarios(24, SPECS, seed=3), check_exact=True
    )
    lhs24 = sample_scenarios(24, SPECS, seed=3, method="latin-hypercube")
    lhs32 = sample_scenarios(32, SPECS, seed=3, method="latin-hypercube")
    assert not lhs32.iloc[:24]["arrival_time_s"].equals(lhs24["arrival_time_s"])


def _sampled(n, method="monte-carlo", seed=3, specs=None):
    specs = SPECS if specs is None else specs
    cfg = {"campaign": {"name": "grow"}, "scenarios": {"n": n, "seed": seed, "method": method, "distributions": specs}}
    return cfg, sample_scenarios(n, specs, seed=seed, method=method)


def test_store_grows_when_only_n_of_a_monte_carlo_sample_grows(tmp_path):
    from vbi_jax.campaign._grow import grow_campaign

    out = tmp_path / "camp"
    cfg5, s5 = _sampled(5)
    store = CampaignStore(out)
    assert store.initialise(cfg5, grow_campaign(store, cfg5, s5, 2), chunk_size=2) is False
    for i, chunk in store.chunks():  # rows 0-1, 2-3, 4: the last chunk is short
        store.write_chunk(i, _dummy_results(chunk))
    before = {p.name: p.read_bytes() for p in (out / "results").iterdir()}

    cfg8, s8 = _sampled(8)
    s8 = s8.iloc[::-1].reset_index(drop=True)  # the runner orders the table anew: the rows matter, not the order
    grown = CampaignStore(out)
    table = grow_campaign(grown, cfg8, s8, 2)
    assert table["scenario_id"].tolist() == [0, 1, 2, 3, 4, 7, 6, 5]  # stored rows first, new ones as given
    assert grown.initialise(cfg8, table, chunk_size=2) is True
    # the finished chunks are kept as they are; the new rows make chunks of their own
    assert grown.finished() == [0, 1, 2] and grown.pending() == [3, 4]
    assert [grown.chunk(i)["scenario_id"].tolist() for i in (3, 4)] == [[7, 6], [5]]
    assert {p.name: p.read_bytes() for p in (out / "results").iterdir()} == before
    for i in grown.pending():
        grown.write_chunk(i, _dummy_results(grown.chunk(i)))
    pd.testing.assert_frame_equal(
        grown.results(), _dummy_results(s8.sort_values("scenario_id")).reset_index(drop=True), check_exact=True
    )
    reopened = CampaignStore(out)
    assert reopened.config["scenarios"]["n"] == 8 and reopened.n_chunks == 5 and reopened.is_complete()
    # rerun of the grown campaign, the table in yet another order: resumes (nothing to do)
    again = CampaignStore(out)
    assert again.initialise(cfg8, grow_campaign(again, cfg8, s8.sample(frac=1.0, random_state=1), 2), 2) is True
    assert again.pending() == []

    # shrinking, or changing anything else besides n, is another campaign, as before
    for cfg, scen in (_sampled(6), _sampled(10, seed=4)):
        with pytest.raises(VbiInputError, match=r"different campaign \(configuration differs in \['scenarios'\]"):
            s = CampaignStore(out)
            s.initialise(cfg, grow_campaign(s, cfg, scen, 2), chunk_size=2)
    cfg10, s10 = _sampled(10)
    with pytest.raises(VbiInputError, match="different campaign"):  # another batch: not grown
        s = CampaignStore(out)
        s.initialise(cfg10, grow_campaign(s, cfg10, s10, 3), chunk_size=3)
    assert CampaignStore(out).config["scenarios"]["n"] == 8 and len(CampaignStore(out).scenarios) == 8


def test_store_growth_refused_for_latin_hypercube_and_a_slower_train(tmp_path):
    from vbi_jax.campaign._grow import grow_campaign

    cfg, scen = _sampled(5, method="latin-hypercube")
    store = CampaignStore(tmp_path / "lhs")
    store.initialise(cfg, scen, chunk_size=2)
    cfg8, s8 = _sampled(8, method="latin-hypercube")
    with pytest.raises(VbiInputError, match="a Latin hypercube of 8 does not contain the one of 5.*keep n = 5") as e:
        grow_campaign(CampaignStore(tmp_path / "lhs"), cfg8, s8, 2)
    assert e.value.field == "scenarios.n" and e.value.source == str(tmp_path / "lhs")
    assert CampaignStore(tmp_path / "lhs").config["scenarios"]["n"] == 5  # nothing written

    # a new row with a slower train would change the step and step count of the whole campaign
    specs = {**SPECS, "speed_kmh": {"dist": "uniform", "low": 80.0, "high": 200.0}}
    cfg, scen = _sampled(3, specs=specs)
    cfg8, s8 = _sampled(8, specs=specs)
    assert s8["speed_kmh"].min() < scen["speed_kmh"].min()  # the sample's premise
    store = CampaignStore(tmp_path / "slow")
    store.initialise(cfg, scen, chunk_size=2)
    with pytest.raises(VbiInputError, match="slower train"):
        grow_campaign(CampaignStore(tmp_path / "slow"), cfg8, s8, 2)
