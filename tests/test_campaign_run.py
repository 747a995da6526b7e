"""Campaign execution on a tiny model: batch = single runs, bad rows reported while the rest complete,
kill-and-resume, a Dask LocalCluster, sharding over two host devices, bounded memory, the verbs."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from helpers import tiny_campaign_toml

import vbi_jax as vj
from vbi_jax._status import Status
from vbi_jax.campaign import CampaignStore, load_config, prepare, run_campaign, run_chunk
from vbi_jax.scenario import InputCache, scenario_inputs
from vbi_jax.coupled import simulate

REPO = Path(__file__).resolve().parents[1]

# the exact path: compared with single runs to 1e-9 (shared-schedule batches: test_shared_schedule.py)
TINY = tiny_campaign_toml("tiny", batch=3, mode="sequential")


def _scenarios(n=7):
    rng = np.random.default_rng(0)
    df = pd.DataFrame(
        {
            "scenario_id": np.arange(7),
            "record": "synthetic",
            "seed": np.arange(7) + 10,
            "pga_g": rng.uniform(0.05, 0.3, 7),
            "arrival_time_s": rng.uniform(-1.0, 0.5, 7),
            "speed_kmh": [120.0, 100.0, 140.0, 120.0, 110.0, 130.0, 120.0],
        }
    )
    return df.iloc[:n].copy()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    (d / "campaign.toml").write_text(TINY)
    _scenarios().to_csv(d / "scenarios.csv", index=False)
    return d


@pytest.fixture(scope="module")
def uninterrupted(tiny):
    cfg = load_config(tiny / "campaign.toml")
    return run_campaign(cfg, tiny / "full", progress=False)


def test_results_table(uninterrupted):
    df = uninterrupted
    assert list(df["scenario_id"]) == list(range(7))
    assert (df["status"] == 0).all(), df["status_text"].tolist()
    for c in ("derailment_v1", "offload_v1", "car_acc_vertical_v1", "car_acc_lateral_v1", "midspan_radial_peak_mm"):
        assert np.all(np.isfinite(df[c])) and np.all(df[c] >= 0)
    # the vehicle's peak window (the default, its deck passage) recorded: from its first axle's entry at t = 0
    # to the run's end ([run] t_end = 0.6 s, before its last axle leaves the deck)
    np.testing.assert_allclose(df["peak_window_start_s_v1"], 0.0, atol=1e-12)
    np.testing.assert_allclose(df["peak_window_end_s_v1"], 0.6, rtol=1e-12)


def test_batch_equals_single_runs(tiny, uninterrupted):
    cfg = load_config(tiny / "campaign.toml")
    scen = _scenarios()
    inputs = prepare(cfg, scen)
    for i in (1, 4):  # scenarios of the 1st and 2nd chunk, different speeds
        row = scen.iloc[i]
        sc = scenario_inputs(row, inputs)
        system, motion = sc.system, sc.motion
        res = simulate(system, motion, t_end=0.6, dt=inputs.dt)
        # the same step count as the campaign (its slowest scenario): shorter runs stop their peaks at t_end
        got = uninterrupted.iloc[i]
        np.testing.assert_allclose(got["derailment_v1"], float(jnp.max(res.peaks.derailment)), rtol=1e-9)
        np.testing.assert_allclose(got["offload_v1"], float(jnp.max(res.peaks.offload)), rtol=1e-9)
        np.testing.assert_allclose(got["car_acc_lateral_v1"], float(res.peaks.car_acc_lateral[0]), rtol=1e-9)
        np.testing.assert_allclose(
            got["midspan_radial_peak_mm"],
            1e3 * max(abs(float(res.peaks.midspan_radial_max)), abs(float(res.peaks.midspan_radial_min))),
            rtol=1e-9,
        )
        # the EN 14363-style columns: each scenario's own window in steps (14 at 100, 13 at 110 km/h) in the
        # campaign's common ring buffer (the slowest scenario's). The campaign counts peaks up to t_stop =
        # t_end and its last step lands a rounding error past 0.6 s; the single run's own last step counts:
        # the same compiled run with the campaign's t_stop
        from vbi_jax.coupled import StepGrid, jitted_linearisation, run_en14363_setup
        from vbi_jax.integrate import ScanRungeKutta
        from vbi_jax.internal import CoupledField, production_run

        assert int(res.en14363.window_steps) == (14, 13)[i == 4]
        n_steps = int(np.ceil((0.6 - float(system.start_time())) / inputs.dt - 1e-9))
        setup = run_en14363_setup(system, inputs.dt, vj.EN14363Evaluation())
        sd = production_run(
            CoupledField(system, motion, jitted_linearisation(system)),
            StepGrid(jnp.asarray(float(system.start_time())), jnp.asarray(inputs.dt), n_steps),
            ScanRungeKutta.rk4(),
            t_stop=jnp.asarray(0.6),
            drift_tolerance=jnp.asarray(1e-5),
            en14363=setup,
        ).en14363
        worst = vj.metrics.worst_wheel(sd)
        np.testing.assert_allclose(got["yq_en14363_v1"], worst["value"], rtol=1e-9)
        np.testing.assert_allclose(got["offload_sliding_mean_v1"], float(jnp.max(sd.offload)), rtol=1e-9)
        assert (got["yq_en14363_vehicle"], got["yq_en14363_wheel"]) == (worst["vehicle"] + 1, worst["wheel"] + 1)
        np.testing.assert_allclose(
            got[["yq_en14363_time_s", "yq_en14363_position_m"]].to_numpy(float),
            [worst["time_s"], worst["position_m"]],
            rtol=1e-9,
        )
        assert got["yq_en14363_max"] == got["yq_en14363_v1"]
        assert got["flange_climb"] == 0.0 and abs(got["nadal_limit"] - 1.3416) < 1e-4


def test_bad_rows_are_reported_and_the_rest_complete(tiny, uninterrupted):
    cfg = load_config(tiny / "campaign.toml")
    scen = _scenarios(3)
    scen.loc[1, "record"] = "no-such-record"
    inputs = prepare(cfg, _scenarios())
    out = run_chunk(scen, inputs, batch=3)
    assert out.loc[1, "status"] == Status.INPUT and "no-such-record" in out.loc[1, "status_text"]
    assert np.isnan(out.loc[1, "derailment_v1"])
    # the good rows equal the uninterrupted campaign's
    for i in (0, 2):
        assert out.loc[i, "status"] == 0
        np.testing.assert_allclose(out.loc[i, "derailment_v1"], uninterrupted.loc[i, "derailment_v1"], rtol=1e-9)


def test_numerically_failing_scenario_is_flagged_and_the_rest_complete(tiny, uninterrupted):
    # primary damping x 1000 puts the wheelset modes far outside RK4's stability region at the campaign's
    # step: that scenario's state overflows; it must be flagged, and its batch mates must be unaffected
    cfg = load_config(tiny / "campaign.toml")
    scen = _scenarios(3)
    scen["primary_damping_scale"] = [1.0, 1000.0, 1.0]
    out = run_chunk(scen, prepare(cfg, _scenarios()), batch=3)
    assert out.loc[1, "status"] & vj.Status.NONFINITE
    assert "non-finite" in out.loc[1, "status_text"]
    for i in (0, 2):
        assert out.loc[i, "status"] == 0
        np.testing.assert_allclose(
            out.loc[i, ["derailment_v1", "offload_v1", "car_acc_lateral_v1"]].to_numpy(float),
            uninterrupted.loc[i, ["derailment_v1", "offload_v1", "car_acc_lateral_v1"]].to_numpy(float),
            rtol=1e-9,
        )


def test_gradient_columns_match_central_differences_across_rows(tiny, uninterrupted):
    # [sensitivity] adds KS columns and their forward-mode gradients; rows 1 and 2 perturb row 0's secondary
    # damping by -/+ h, so the central difference of their KS columns must equal row 0's gradient column
    cfg = load_config(tiny / "campaign.toml").updated(
        {"sensitivity": {"parameters": ["speed_kmh", "secondary_damping_scale"]}}
    )
    h = 1e-6
    scen = _scenarios(1)
    scen = pd.concat([scen] * 3, ignore_index=True)
    scen["scenario_id"] = [0, 1, 2]
    scen["secondary_damping_scale"] = [1.0, 1.0 - h, 1.0 + h]
    out = run_chunk(scen, prepare(cfg, _scenarios()), batch=3)
    assert (out["status"] == 0).all(), out["status_text"].tolist()
    for m in ("derailment", "offload", "car_acc_lateral"):
        g = out.loc[0, f"d_{m}__d_secondary_damping_scale"]
        fd = (out.loc[2, f"ks_{m}"] - out.loc[1, f"ks_{m}"]) / (2 * h)
        assert abs(g - fd) <= 1e-4 * abs(fd) + 1e-9 * out.loc[0, f"ks_{m}"], (m, g, fd)
        assert np.isfinite(out.loc[0, f"d_{m}__d_speed_kmh"])
        # KS bounds the production path's peak from above (same model, finer or equal step)
        assert out.loc[0, f"ks_{m}"] >= 0.99 * out.loc[0, f"{m}_v1"]
    # the production columns are those of the campaign without gradients
    np.testing.assert_allclose(out.loc[0, "derailment_v1"], uninterrupted.loc[0, "derailment_v1"], rtol=1e-9)
    # the report turns the gradient columns into a smoothed exceedance probability and its gradient
    from vbi_jax.campaign._report import smoothed_exceedance_table

    # At the limit L = the median KS (row 0's: rows 1, 2 are within h of it) every z = (KS - L) / w is about
    # 0, so P_s is about 1/2 and its gradient about sigmoid'(0) dKS/dtheta / w = dKS/dtheta / (4 w), far from 0
    ks = out["ks_derailment"].to_numpy()
    limit = float(np.median(ks))

    def table(rows):
        t = smoothed_exceedance_table(out.loc[rows], {"derailment": limit})
        return t.set_index("parameter")

    t = table([0, 1, 2])
    assert set(t.index) == {"speed_kmh", "secondary_damping_scale"} and (t["n"] == 3).all()
    w = float(t["width"].iloc[0])
    assert w == pytest.approx(0.05 * limit, rel=1e-12)
    assert t["probability_smooth"].iloc[0] == pytest.approx(0.5, abs=1e-3)
    g0 = out.loc[0, "d_derailment__d_secondary_damping_scale"]
    grad = t.loc["secondary_damping_scale", "gradient"]
    assert abs(g0) > 1e-6 * out.loc[0, "ks_derailment"]  # the KS gradient itself is not negligible
    assert grad == pytest.approx(g0 / (4.0 * w), rel=1e-6)
    assert t.loc["speed_kmh", "gradient"] == pytest.approx(
        out.loc[0, "d_derailment__d_speed_kmh"] / (4.0 * w), rel=1e-6
    )
    # central difference of the one-scenario P_s over rows 1 and 2 (theta -/+ h) against row 0's gradient,
    # to the accuracy of the KS central difference above
    p_minus = table([1])["probability_smooth"].iloc[0]
    p_plus = table([2])["probability_smooth"].iloc[0]
    fd = (p_plus - p_minus) / (2 * h)
    grad0 = table([0]).loc["secondary_damping_scale", "gradient"]
    assert grad0 == pytest.approx(fd, rel=1e-4), (grad0, fd)
    assert grad == pytest.approx(grad0, rel=1e-6)


def test_unreadable_record_is_reported(tiny, uninterrupted, tmp_path):
    # a record folder with one horizontal component only: its scenarios are flagged, the others run
    folder = tmp_path / "records" / "one-component"
    folder.mkdir(parents=True)
    (folder / "X_H1.AT2").write_text(
        "PEER NGA STRONG MOTION DATABASE RECORD\nTest, 1/1/2000, Nowhere, 90\n"
        "ACCELERATION TIME SERIES IN UNITS OF G\nNPTS=    5, DT=   .0100 SEC\n"
        "  .1E-01  .2E-01 -.1E-01  .0E+00  .1E-01\n"
    )
    cfg = load_config(tiny / "campaign.toml").updated({"ground": {"records": str(tmp_path / "records")}})
    scen = _scenarios(3)
    scen.loc[0, "record"] = "one-component"
    out = run_chunk(scen, prepare(cfg, scen), batch=3)
    assert out.loc[0, "status"] == Status.INPUT and "unreadable" in out.loc[0, "status_text"]
    assert (out.loc[1:, "status"] == 0).all()
    np.testing.assert_allclose(out.loc[2, "derailment_v1"], uninterrupted.loc[2, "derailment_v1"], rtol=1e-9)


def _at2(path, npts=5, scale=1.0):
    values = " ".join(f"{scale * v:.3E}" for v in (0.01, 0.02, -0.01, 0.0, 0.01)[:npts])
    path.write_text(
        "PEER NGA STRONG MOTION DATABASE RECORD\nTest, 1/1/2000, Nowhere, 90\n"
        f"ACCELERATION TIME SERIES IN UNITS OF G\nNPTS=    {npts}, DT=   .0100 SEC\n  {values}\n"
    )


def test_a_rerun_after_fixing_a_record_computes_the_refused_chunk(tiny, tmp_path):
    # a record folder whose record lacks two components: its scenario is refused and its chunk stays pending;
    # once the components are there, the same command computes that chunk, and only that one
    folder = tmp_path / "records" / "fixable"
    folder.mkdir(parents=True)
    _at2(folder / "X_H1.AT2")
    cfg = load_config(tiny / "campaign.toml").updated({"ground": {"records": str(tmp_path / "records")}})
    scen = _scenarios(6)
    scen.loc[4, "record"] = "fixable"
    (tmp_path / "scenarios.csv").write_text(scen.to_csv(index=False))
    cfg = cfg.updated({"scenarios": {"file": str(tmp_path / "scenarios.csv")}})
    out = tmp_path / "campaign"
    first = run_campaign(cfg, out, progress=False)
    store = CampaignStore(out)
    bad = first.index[first["scenario_id"] == 4][0]
    assert first.loc[bad, "status"] == Status.INPUT and "unreadable" in first.loc[bad, "status_text"]
    refused = store.input_refused()
    assert len(refused) == 1 and store.pending() == refused and not store.is_complete()
    kept = {i: store.chunk_path(i).stat().st_mtime_ns for i in range(store.n_chunks) if i not in refused}
    _at2(folder / "X_H2.AT2", scale=0.5)
    _at2(folder / "X_V.AT2", scale=0.3)
    again = run_campaign(cfg, out, progress=False)
    assert (again["status"] == 0).all() and np.isfinite(again.loc[bad, "derailment_v1"])
    assert store.pending() == [] and store.is_complete()
    assert {i: store.chunk_path(i).stat().st_mtime_ns for i in kept} == kept  # the other chunks not rerun
    rows = again["scenario_id"] != 4
    pd.testing.assert_frame_equal(again[rows].reset_index(drop=True), first[rows].reset_index(drop=True))


def test_kill_and_resume_gives_the_same_table(tiny, uninterrupted, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "vbi_jax", "campaign", str(tiny / "campaign.toml"), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    results = out / "results"
    t0 = time.time()
    while time.time() - t0 < 300:  # kill as soon as the first chunk is on disk, mid-way through the second
        if results.is_dir() and any(p.suffix == ".parquet" for p in results.iterdir()):
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    store = CampaignStore(out)
    n_done = len(store.finished())
    assert 1 <= n_done < 3, n_done
    resumed = run_campaign(load_config(tiny / "campaign.toml"), out, progress=False)
    pd.testing.assert_frame_equal(resumed.reset_index(drop=True), uninterrupted.reset_index(drop=True))
    assert sorted(pd.read_parquet(results)["scenario_id"]) == list(range(7))


def test_dask_local_cluster(tiny, uninterrupted, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        df = run_campaign(
            load_config(tiny / "campaign.toml"), tmp_path / "dask", scheduler=c.scheduler_address, progress=False
        )
    pd.testing.assert_frame_equal(df.reset_index(drop=True), uninterrupted.reset_index(drop=True))


def test_memory_does_not_grow_from_chunk_to_chunk(tiny, uninterrupted):
    # resident memory after each of 6 further chunks of the same shape: flat once the program is compiled
    cfg = load_config(tiny / "campaign.toml")
    inputs = prepare(cfg, _scenarios())
    caches = InputCache()
    rss = []
    for k in range(6):
        scen = _scenarios(3).assign(seed=lambda d, k=k: d["seed"] + 100 * k)
        run_chunk(scen, inputs, caches=caches, batch=3)
        with open("/proc/self/statm") as f:
            rss.append(int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20)
    assert rss[-1] - rss[1] < 40.0, rss  # MiB


@pytest.mark.skipif(sys.platform != "linux", reason="forced host devices")
def test_sharded_over_two_host_devices(tiny, uninterrupted, tmp_path):
    code = textwrap.dedent(f"""
        import jax, json, pandas as pd
        from vbi_jax.campaign import load_config, prepare, run_chunk
        assert jax.local_device_count() == 2
        cfg = load_config({str(tiny / "campaign.toml")!r})
        scen = pd.read_csv({str(tiny / "scenarios.csv")!r})
        out = run_chunk(scen.iloc[:3], prepare(cfg, scen), batch=3, mode="vmap")
        print(json.dumps(out["derailment_v1"].tolist()))
        """)
    # the session's XLA flags kept (its compile level, `conftest.py`): on XLA's default level this program
    # alone took a minute to compile
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
    env = dict(os.environ, XLA_FLAGS=flags)
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(got, uninterrupted["derailment_v1"].to_numpy()[:3], rtol=1e-9)


def test_report_verb_json(tiny, uninterrupted, capsys):
    from vbi_jax.cli import main

    assert main(["report", str(tiny / "full"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["n_scenarios"] == 7 and rep["n_failed"] == 0
    assert (rep["n_counted"], rep["n_contact_loss"], rep["failure_reasons"]) == (7, 0, {})
    assert "contact loss" in rep["status_treatment"]
    # each probability with the scenarios it counts (n) and its exceedances (k)
    keys = {"metric", "limit", "vehicle", "probability", "ci_low", "ci_high", "n", "k"}
    assert rep["exceedance"] and all(set(e) == keys for e in rep["exceedance"])
    assert all(e["n"] == 7 and 0 <= e["k"] <= 7 for e in rep["exceedance"])
    train_qp = [e for e in rep["exceedance"] if e["metric"] == "derailment" and e["vehicle"] == "train"][0]
    assert train_qp["probability"] == float((uninterrupted["derailment_v1"] > 0.8).mean())
    assert (tiny / "full" / "report" / "exceedance.png").is_file()


def test_report_csv_is_the_per_scenario_table(tiny, uninterrupted, capsys):
    from vbi_jax.cli import main

    d = tiny / "full"
    csv = d / "report" / "scenarios.csv"
    csv.unlink(missing_ok=True)
    assert main(["report", str(d), "--csv"]) == 0
    assert f"per-scenario table: {csv}" in capsys.readouterr().out.splitlines()
    stored = pd.read_parquet(d / "results").sort_values("scenario_id").reset_index(drop=True)
    back = pd.read_csv(csv)
    assert list(back.columns) == list(stored.columns) and len(back) == 7
    for col in stored.columns:  # numbers to the last bit (shortest round-trip repr); text with "" as empty
        if pd.api.types.is_numeric_dtype(stored[col]) or pd.api.types.is_bool_dtype(stored[col]):
            np.testing.assert_array_equal(
                back[col].to_numpy(dtype=float), stored[col].to_numpy(dtype=float), err_msg=col
            )
        else:
            assert back[col].fillna("").astype(str).tolist() == stored[col].fillna("").astype(str).tolist(), col
    assert main(["report", str(d), "--json", "--csv"]) == 0
    assert json.loads(capsys.readouterr().out)["csv"] == str(csv)
    assert main(["report", str(d), "--json"]) == 0
    assert "csv" not in json.loads(capsys.readouterr().out)  # only when asked


def test_report_en14363_metric(tiny, uninterrupted, capsys):
    # the standard's definition is selectable; the paper's stays the default (test_report_verb_json)
    from vbi_jax.cli import main

    assert main(["report", str(tiny / "full"), "--json", "--metric", "en14363"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["definition"] == "en14363"
    rows = {(e["metric"], e["vehicle"]): e for e in rep["exceedance"]}
    assert {"yq_en14363", "offload_sliding_mean", "flange_climb"} <= {m for m, _ in rows}
    assert rows[("yq_en14363", "train")]["limit"] == 0.8
    assert rows[("yq_en14363", "train")]["probability"] == float((uninterrupted["yq_en14363_v1"] > 0.8).mean())
    assert rows[("flange_climb", "train")]["probability"] == float(uninterrupted["flange_climb"].mean())
    with pytest.raises(vj.VbiInputError, match="metric"):
        vj.campaign.campaign_report(tiny / "full", metric="uic", plots=False)


def test_growing_a_monte_carlo_campaign_runs_only_the_new_scenarios(tmp_path, monkeypatch):
    """n 4 -> 7 of a Monte Carlo sample into the same --out: the 4 finished rows are kept bit for bit (their
    chunks are not run again), only the 3 new ones run; a Latin hypercube's n cannot grow."""
    import vbi_jax.campaign._run as runner

    def config(n, method="monte-carlo"):
        sampled = textwrap.dedent(f"""
            [scenarios]
            n = {n}
            method = "{method}"
            seed = 5

            [scenarios.distributions]
            arrival_time_s = {{ dist = "uniform", low = -1.0, high = 0.5 }}
            pga_g = {{ dist = "uniform", low = 0.05, high = 0.3 }}
            seed = {{ dist = "integers", low = 0, high = 1000 }}
            """)
        text = TINY.replace('[scenarios]\nfile = "scenarios.csv"\n', sampled)
        assert "distributions" in text
        path = tmp_path / f"grow-{n}-{method}.toml"
        path.write_text(text)
        return load_config(path)

    ran = []
    original = runner.run_chunk
    monkeypatch.setattr(
        runner, "run_chunk", lambda rows, *a, **k: ran.append(rows["scenario_id"].tolist()) or original(rows, *a, **k)
    )
    out = tmp_path / "grown"
    first = run_campaign(config(4), out, progress=False)
    assert sorted(sum(ran, [])) == [0, 1, 2, 3]
    ran.clear()
    grown = run_campaign(config(7), out, progress=False)
    assert sorted(sum(ran, [])) == [4, 5, 6]  # only the new scenarios were computed
    assert grown["scenario_id"].tolist() == list(range(7)) and (grown["status"] == 0).all()
    pd.testing.assert_frame_equal(grown[grown["scenario_id"] < 4].reset_index(drop=True), first, check_exact=True)
    # the stored table: the first 4 rows of the sample of 7, unchanged
    expected = vj.campaign.sample_scenarios(7, config(7).scenarios.distributions, seed=5)
    pd.testing.assert_frame_equal(
        CampaignStore(out).scenarios.sort_values("scenario_id").reset_index(drop=True), expected, check_exact=True
    )
    ran.clear()
    again = run_campaign(config(7), out, progress=False)  # resuming the grown campaign: nothing to run
    assert ran == [] and again.equals(grown)
    with pytest.raises(vj.VbiInputError, match="different campaign"):
        run_campaign(config(5), out, progress=False)  # shrinking is another campaign

    lhs = tmp_path / "lhs"
    run_campaign(config(3, "latin-hypercube"), lhs, progress=False, max_chunks=0)
    with pytest.raises(vj.VbiInputError, match="a Latin hypercube of 6 does not contain the one of 3"):
        run_campaign(config(6, "latin-hypercube"), lhs, progress=False)


def test_campaign_verb_example_parses(tmp_path, capsys):
    from vbi_jax.cli import main

    assert main(["campaign", "--example"]) == 0
    text = capsys.readouterr().out
    (tmp_path / "ex.toml").write_text(text)
    cfg = load_config(tmp_path / "ex.toml")
    scen = vj.campaign.campaign_scenarios(cfg)
    assert len(scen) >= 20 and len(scen) > cfg.campaign.batch  # several chunks: resuming is exercised


def test_the_example_configuration_is_a_valid_campaign(tmp_path):
    # the package data file `vbi-jax campaign --example` prints, loaded as a configuration
    text = vj.campaign.example_config()
    assert text == vj.campaign.EXAMPLE_CONFIG and text.startswith("# vbi-jax campaign: ")
    (tmp_path / "example.toml").write_text(text)
    cfg = load_config(tmp_path / "example.toml")
    assert cfg.campaign.name == "example-timing" and cfg.campaign.batch == 8 and cfg.sensitivity is None
    assert (cfg.model.n_vehicles, cfg.ground.duration_s, cfg.ground.dt) == (2, 12.0, 0.01)
    scen = vj.campaign.campaign_scenarios(cfg)
    assert len(scen) == 24 and (scen["record"] == "synthetic").all()
    assert scen["arrival_time_s"].between(-4.0, 4.0).all() and scen["incidence_deg"].between(0.0, 180.0).all()
    # the optional sections and keys it shows commented out are valid, and its [safety] values are the defaults
    optional = re.sub(r"(?m)^# (\[\w+\]|\w+ += )", r"\1", text)
    assert optional.count("\n[safety]") == 1 and optional.count("\n[sensitivity]") == 1
    (tmp_path / "full.toml").write_text(optional)
    # the case files it names: the reference bridge written out, a vehicle file of one field
    vj.BridgeSpec().to_toml(tmp_path / "bridge.toml")
    (tmp_path / "vehicle.toml").write_text("car_mass = 42000.0\n")
    full = load_config(tmp_path / "full.toml")
    assert full.model.bridge == "bridge.toml" and full.model.vehicle == "vehicle.toml"
    assert full.campaign.mode == "shared" and full.sensitivity.parameters == ("speed_kmh", "secondary_damping_scale")
    contact = vj.contact.ContactParameters()  # the model's: flange angle 70 degrees, mu 0.3
    given, default = full.evaluation().resolved(contact), vj.EN14363Evaluation().resolved(contact)
    for name in ("window_m", "cutoff_hz", "filter_order", "flange_climb_distance_m", "flange_angle", "mu"):
        assert getattr(given, name) == pytest.approx(getattr(default, name), rel=1e-4), name


def test_default_batch_sizes():
    from vbi_jax.campaign import default_batch

    assert default_batch("sequential", 1000, 2) == 8  # the exact path: chunks are only for resuming
    assert default_batch("shared", 1024, 2) == 32  # wide shared batches for a large campaign
    assert default_batch("vmap", 1024, 1) == 32
    assert default_batch("shared", 128, 2) == 32  # two chunks a worker at the widest batch
    assert default_batch("shared", 64, 2) == 16  # two chunks a worker: the first (longest) and the last
    assert default_batch("shared", 40, 2) == 16  # 10 a chunk, rounded up to 8
    assert default_batch("vmap", 64, 1) == 32  # one worker: only the padding is kept small
    assert default_batch("shared", 10, 2) == 8  # never below 8
    assert default_batch("shared", 17, 1) == 24


def test_a_campaign_without_batch_takes_the_default_and_keeps_it(tmp_path):
    (tmp_path / "campaign.toml").write_text(tiny_campaign_toml("auto", batch=None, mode="shared"))
    df = pd.concat([_scenarios()] * 3, ignore_index=True)
    df["scenario_id"] = np.arange(len(df))
    df.to_csv(tmp_path / "scenarios.csv", index=False)
    cfg = load_config(tmp_path / "campaign.toml")
    assert cfg.campaign.batch is None
    run_campaign(cfg, tmp_path / "out", progress=False, workers=2, max_chunks=0)  # set up, nothing run
    store = vj.campaign.CampaignStore(tmp_path / "out")
    assert store.chunk_size == 8 and store.n_chunks == 3  # 21 scenarios: 6 a chunk (two a worker), rounded up to 8
    # resumed with one worker (whose default would be 24): the stored chunks are kept, not "a different campaign"
    run_campaign(cfg, tmp_path / "out", progress=False, workers=1, max_chunks=0)
    assert vj.campaign.CampaignStore(tmp_path / "out").chunk_size == 8


def test_bad_config_is_rejected_before_compute(tmp_path):
    (tmp_path / "bad.toml").write_text('[campaign]\nbatch = 0\n[scenarios]\nfile = "x.csv"\n')
    with pytest.raises(vj.VbiInputError, match="campaign.batch"):
        load_config(tmp_path / "bad.toml")
    with pytest.raises(vj.VbiInputError, match="not found"):
        load_config(tmp_path / "missing.toml")
    (tmp_path / "bad_safety.toml").write_text('[scenarios]\nfile = "x.csv"\n[safety]\ncutoff_hz = -20.0\n')
    with pytest.raises(vj.VbiInputError, match="safety.cutoff_hz"):
        load_config(tmp_path / "bad_safety.toml")


def test_campaign_shows_set_up_and_compilation(tiny, uninterrupted, capfd):
    # progress before the first scenario is done: the set-up and the first chunk (its compilation) each
    # on a line that counts the seconds and says how long it took
    out = run_campaign(load_config(tiny / "campaign.toml"), tiny / "shown", progress=True, max_chunks=1)
    err = capfd.readouterr().err
    assert "set-up: bridge FE model, modes, train and track: done in" in err
    assert "first chunk: compiling the run program, then 3 scenarios: done in" in err
    same = uninterrupted.set_index("scenario_id").loc[out["scenario_id"], "derailment_v1"].to_numpy()
    assert len(out) == 3
    np.testing.assert_allclose(out["derailment_v1"].to_numpy(), same, rtol=1e-12)
