"""The campaign report on synthetic results tables (no solver): the interval stated, the train-level events
first, one line per vehicle, exceedance per record, speed and PGA bin against hand counts, rows before the
earthquake counted apart, the fragility fit only with enough outcomes and its bootstrap band against a known
lognormal fragility, the throughput record, and every plot's text inside its figure."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text
from scipy import stats

from vbi_jax import Status
from vbi_jax.campaign import (
    CampaignStore,
    bootstrap_fragility,
    campaign_report,
    counted_results,
    exceedance_by_group,
    exceedance_table,
    fragility_fit_problem,
)

RECORDS = ["Managua ESSO", "Kobe KJMA", "Northridge Sylmar", "Chi-Chi TCU068"]


def _results(n=96, n_vehicles=10, seed=3, theta=0.25, beta=0.4):
    """A results table: 4 records, 3 speeds, 6 PGA levels; the derailment factor of every vehicle exceeds 0.8
    with probability Phi(ln(PGA / theta) / beta) (the train's outcome then follows that fragility)."""
    rng = np.random.default_rng(seed)
    pga = np.tile([0.05, 0.1, 0.2, 0.3, 0.4, 0.6], n // 6)
    fails = rng.uniform(size=n) < stats.norm.cdf(np.log(pga / theta) / beta)
    cols = {
        "scenario_id": np.arange(n),
        "record": np.tile(RECORDS, n // 4),
        "pga_g": pga,
        "speed_kmh": np.repeat([200.0, 250.0, 300.0], n // 3),
        "arrival_time_s": rng.uniform(-2.0, 2.0, n),
    }
    for v in range(1, n_vehicles + 1):
        cols[f"derailment_v{v}"] = np.where(fails & (rng.uniform(size=n) < 0.5) | (fails & (v == 1)), 0.9, 0.3)
        cols[f"offload_v{v}"] = rng.uniform(0.0, 0.5, n)
        cols[f"car_acc_vertical_v{v}"] = rng.uniform(0.0, 2.4, n)
        cols[f"car_acc_lateral_v{v}"] = rng.uniform(0.0, 1.0, n)
        cols[f"contact_loss_time_s_v{v}"] = np.nan
    return pd.DataFrame(cols).assign(
        contact_loss_time_s=np.nan, contact_loss_vehicle=np.nan, status=0, status_text="ok"
    )


def _store(tmp_path, res, throughput=None):
    scen = res[["scenario_id", "record", "pga_g", "speed_kmh", "arrival_time_s"]]
    store = CampaignStore(tmp_path / "c")
    store.initialise({"campaign": {"name": "synthetic"}}, scen, len(res))
    store.write_chunk(0, res)
    if throughput is not None:
        (tmp_path / "c" / "throughput.json").write_text(json.dumps(throughput))
    return tmp_path / "c"


def _train_failed(res):
    qp = res[[c for c in res if c.startswith("derailment_v")]].max(axis=1)
    off = res[[c for c in res if c.startswith("offload_v")]].max(axis=1)
    return (qp > 0.8) | (off > 0.6)


# ------------------------------------------------------------------------------------------------ text


def test_report_text_states_the_interval_and_shows_the_train_first(tmp_path):
    res = _results()
    rep = campaign_report(_store(tmp_path, res), plots=False)
    text = rep["text"]
    lines = text.splitlines()
    assert rep["interval"] == "Wilson score interval, 95 % (two-sided)" and rep["interval"] in lines[0]
    # the train's events come before the per-vehicle table, which has one line per vehicle
    i_train = lines.index("train (any vehicle exceeds the limit):")
    i_vehicle = next(j for j, s in enumerate(lines) if s.startswith("per vehicle:"))
    assert i_train < i_vehicle
    body = lines[i_vehicle + 2 : i_vehicle + 2 + 11]
    assert [s.split()[0] for s in body[:10]] == [str(v) for v in range(1, 11)] and body[10] == ""
    # the train's running-safety event first, then each limit, with the hand count
    failed = _train_failed(res)
    train = rep["train"]
    assert train[0]["measure"] == "running_safety"
    assert (train[0]["n"], train[0]["k"]) == (96, int(failed.sum()))
    assert [t["measure"] for t in train[1:]] == ["derailment", "offload", "car_acc_vertical", "car_acc_lateral"]
    acc = (res[[f"car_acc_vertical_v{v}" for v in range(1, 11)]] > 2.0).any(axis=1)
    assert train[3]["k"] == int(acc.sum()) and train[3]["probability"] == pytest.approx(acc.mean(), rel=1e-12)
    lo, hi = stats.binomtest(int(acc.sum()), 96).proportion_ci(0.95, method="wilson")
    assert (train[3]["ci_low"], train[3]["ci_high"]) == pytest.approx((lo, hi), rel=1e-12)
    # the full per-vehicle table in the report folder
    full = json.loads((tmp_path / "c" / "report" / "exceedance.json").read_text())
    assert full["interval"] == rep["interval"] and len(full["rows"]) == 4 * 11
    assert (tmp_path / "c" / "report" / "report.txt").read_text().strip() == text


def test_exceedance_per_record_speed_and_pga_bin(tmp_path):
    res = _results()
    rep = campaign_report(_store(tmp_path, res), plots=False)
    failed = _train_failed(res)
    by_record = pd.DataFrame(rep["exceedance_by_record"]).set_index("value")
    assert sorted(by_record.index) == sorted(RECORDS)
    for name, grp in failed.groupby(res["record"]):
        assert by_record.loc[name, ["n", "k"]].tolist() == [len(grp), int(grp.sum())]
    by_speed = pd.DataFrame(rep["exceedance_by_speed_kmh"])
    assert by_speed["value"].tolist() == [200.0, 250.0, 300.0] and by_speed["n"].tolist() == [32, 32, 32]
    np.testing.assert_allclose(by_speed["probability"], failed.groupby(res["speed_kmh"]).mean(), rtol=1e-12)
    # 6 PGA levels, at most `bins` (8): per level
    by_pga = pd.DataFrame(rep["exceedance_by_pga_g"])
    assert by_pga["value"].tolist() == [0.05, 0.1, 0.2, 0.3, 0.4, 0.6]
    np.testing.assert_array_equal(by_pga["k"], failed.groupby(res["pga_g"]).sum())
    text = rep["text"]
    assert "per record:" in text and "per speed:" in text and "per PGA:" in text
    # more levels than bins: per bin, [low, high) and the last closed
    binned = campaign_report(tmp_path / "c", plots=False, bins=2)
    by_bin = pd.DataFrame(binned["exceedance_by_pga_g"])
    assert by_bin["bin_high"].tolist() == pytest.approx([0.325, 0.6])
    assert by_bin["n"].tolist() == [64, 32] and by_bin["k"].tolist() == [
        int(failed[res["pga_g"] < 0.325].sum()),
        int(failed[res["pga_g"] > 0.325].sum()),
    ]
    assert "per PGA bin:" in binned["text"] and "[0.325, 0.6]" in binned["text"]
    row = next(s for s in text.splitlines() if s.strip().startswith("Kobe KJMA"))
    assert row.split()[2:4] == [str(by_record.loc["Kobe KJMA", "n"]), str(by_record.loc["Kobe KJMA", "k"])]


def test_exceedance_by_group_hand_counted():
    df = pd.DataFrame(
        {
            "record": ["b", "a", "b", "a", "b", None],
            "status": [0, 0, 0, int(Status.NONFINITE), int(Status.BEFORE_EARTHQUAKE), 0],
            "derailment_v1": [0.9, 0.1, 0.2, 0.9, 0.9, 0.9],
        }
    )
    g = exceedance_by_group(df, "derailment", 0.8, "record")
    # "a": row 1 (row 3 failed numerically); "b": rows 0 and 2 (row 4 before the earthquake); row 5 no record
    assert g["value"].tolist() == ["a", "b"] and g[["n", "k"]].to_numpy().tolist() == [[1, 0], [2, 1]]


# ------------------------------------------------------------------------------------ before the earthquake


def test_rows_before_the_earthquake_are_counted_apart(tmp_path):
    res = _results()
    before = [2, 40, 41, 90]  # speeds 200, 250, 250, 300 km/h
    res.loc[before, "status"] = int(Status.BEFORE_EARTHQUAKE)
    res.loc[40, "status"] = int(Status.BEFORE_EARTHQUAKE | Status.CONTACT_LOSS)
    res.loc[40, "contact_loss_time_s_v3"] = 0.001
    res.loc[before, "derailment_v1"] = 1.5  # the train's own running exceeds Q/P at vehicle 1
    ok, info = counted_results(res)
    assert (info["n_before_earthquake"], info["n_counted"], info["n_failed"]) == (4, 92, 0)
    assert info["before_earthquake"]["speeds_kmh"] == {200.0: 1, 250.0: 2, 300.0: 1}
    assert info["before_earthquake"]["vehicles"][1] == 4 and info["before_earthquake"]["vehicles"][3] >= 1
    assert info["before_earthquake"]["scenario_ids"] == before
    assert info["n_contact_loss"] == 0  # the only loss came before the earthquake
    assert not set(before) & set(ok["scenario_id"])
    # they leave both the numerator and the denominator
    rest = res.drop(index=before)
    train = exceedance_table(res).set_index(["metric", "vehicle"]).loc[("derailment", "train")]
    assert (train["n"], train["k"]) == (
        92,
        int((rest[[f"derailment_v{v}" for v in range(1, 11)]] > 0.8).any(axis=1).sum()),
    )
    rep = campaign_report(_store(tmp_path, res), plots=False)
    assert rep["n_before_earthquake"] == 4 and rep["train"][0]["n"] == 92
    assert rep["train"][0]["k"] == int(_train_failed(rest).sum())
    assert "4 before the earthquake" in rep["text"]
    assert "200 km/h (1), 250 km/h (2), 300 km/h (1)" in rep["text"]


# ------------------------------------------------------------------------------------------------ fragility


def test_fragility_band_recovers_a_known_lognormal():
    theta, beta = 0.25, 0.4
    rng = np.random.default_rng(11)
    im = rng.choice(np.geomspace(0.05, 1.0, 10), 400)
    failed = rng.uniform(size=im.size) < stats.norm.cdf(np.log(im / theta) / beta)
    assert fragility_fit_problem(im, failed) is None
    band = bootstrap_fragility(im, failed, n_resamples=300, seed=5)
    assert band.theta_low < theta < band.theta_high and band.beta_low < beta < band.beta_high
    assert band.theta_low < band.fragility.theta < band.theta_high
    assert band.theta_high / band.theta_low < 1.5  # 400 outcomes pin the median to within tens of percent
    truth = stats.norm.cdf(np.log(np.where(band.im > 0, band.im, 1.0) / theta) / beta) * (band.im > 0)
    inside = (band.curve_low - 1e-12 <= truth) & (truth <= band.curve_high + 1e-12)
    assert inside.mean() > 0.9
    assert band.n_fitted == 300
    again = bootstrap_fragility(im, failed, n_resamples=300, seed=5)  # seeded: the same band
    np.testing.assert_array_equal(again.curve_low, band.curve_low)
    assert again.theta_high == band.theta_high


def test_too_few_exceedances_give_no_fit_and_say_why(tmp_path):
    im = np.tile([0.1, 0.2, 0.3, 0.4], 10)
    failed = np.zeros(40)
    failed[[3, 19, 30]] = 1  # 3 exceedances, overlapping with survivals: a maximum-likelihood fit exists
    why = fragility_fit_problem(im, failed)
    assert why.startswith("3 exceedances and 37 non-exceedances at 4 intensity levels")
    assert "at least 5 exceedances" in why
    assert "3 intensity levels" in fragility_fit_problem(np.tile([0.1, 0.2], 10), np.arange(20) % 2)
    res = _results(seed=4)
    res["derailment_v1"] = 0.3
    for v in range(1, 11):
        res[f"derailment_v{v}"] = 0.3
    res.loc[[5, 11, 17], "derailment_v2"] = 0.95
    rep = campaign_report(_store(tmp_path, res), plots=False)
    assert rep["fragility"]["note"].startswith("not fitted: 3 exceedances and 93 non-exceedances at 6")
    assert "theta_g" not in rep["fragility"] and "not fitted: 3 exceedances" in rep["text"]


def test_report_fits_the_fragility_with_its_band(tmp_path):
    rep = campaign_report(_store(tmp_path, _results(n=240, seed=8)), plots=False)
    frag = rep["fragility"]
    assert frag["exceedances"] >= 5 and frag["non_exceedances"] >= 5 and frag["levels"] == 6
    assert frag["theta_g_band"][0] < frag["theta_g"] < frag["theta_g_band"][1]
    assert frag["theta_g_band"][0] < 0.25 < frag["theta_g_band"][1]
    assert "5-95 % bootstrap band" in rep["text"] and f"{frag['theta_g']:.3g} g" in rep["text"]


# ------------------------------------------------------------------------------------------------ throughput


def test_throughput_is_printed_or_not_recorded(tmp_path, capsys):
    from vbi_jax.cli import main

    rec = {
        "n_scenarios": 64,
        "wall_s": 131.0,
        "compile_s": 113.0,
        "scenarios_per_minute": 64 / 131.0 * 60,
        "steady_scenarios_per_minute": 260.0,
        "workers": 2,
        "mode": "vmap",
    }
    d = _store(tmp_path, _results(), throughput=rec)
    assert main(["report", str(d)]) == 0
    out = capsys.readouterr().out
    line = next(s for s in out.splitlines() if s.startswith("throughput:"))
    assert "64 scenarios in 131.0 s wall time: 29.3 scenarios a minute" in line
    assert "compilation and set-up 113.0 s" in line and "260.0 a minute after the first round of chunks" in line
    assert main(["report", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["throughput"]["compile_s"] == 113.0
    (d / "throughput.json").unlink()
    assert main(["report", str(d)]) == 0
    assert "throughput: not recorded" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------ plots


def _text_outside(fig) -> list[str]:
    """The visible texts of `fig` whose extent leaves the figure, drawn by the Agg renderer."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    # the labels of ticks outside an axis's view limits exist but are not drawn
    hidden = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            span = 1e-9 * max(abs(lo), abs(hi), 1.0)
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - span <= tick.get_loc() <= hi + span:
                    hidden.update((id(tick.label1), id(tick.label2)))
    bad = []
    for t in fig.findobj(Text):
        if id(t) in hidden or not t.get_visible() or not t.get_text().strip():
            continue
        e = t.get_window_extent(renderer)
        if e.x0 < box.x0 - 1 or e.y0 < box.y0 - 1 or e.x1 > box.x1 + 1 or e.y1 > box.y1 + 1:
            bad.append(t.get_text())
    return bad


@pytest.mark.parametrize("fit", [True, False])
def test_every_report_plot_keeps_its_text_inside_the_figure(tmp_path, monkeypatch, fit):
    from vbi_jax.campaign import _plots

    figures = {}
    finish = _plots._finish

    def keep(fig, path):
        figures[path.name] = fig
        return finish(fig, path)

    monkeypatch.setattr(_plots, "_finish", keep)
    res = _results(n=240, seed=8) if fit else _results()
    if not fit:  # perfectly separated by PGA: the reason is written on the fragility plot
        for v in range(1, 11):
            res[f"derailment_v{v}"] = np.where(res["pga_g"] > 0.25, 0.9, 0.3)
        res["record"] = "a record with a name longer than any axis label should carry, station 123"
    d = _store(
        tmp_path, res, throughput={"n_scenarios": 96, "wall_s": 40.0, "compile_s": 30.0, "scenarios_per_minute": 144.0}
    )
    (d / "timing.jsonl").write_text(
        "".join(json.dumps({"chunk": i, "n_scenarios": 8, "wall_s": 3.0}) + "\n" for i in range(12))
    )
    rep = campaign_report(d)
    assert ("theta_g" in rep["fragility"]) is fit
    expected = {"exceedance.png", "convergence.png", "fragility_pga.png", "timing.png", "exceedance_by_record.png"}
    assert expected | {f"exceedance_by_{c}.png" for c in ("speed_kmh", "pga_g", "arrival_time_s")} <= set(figures)
    for name, fig in figures.items():
        assert (d / "report" / name).is_file()
        assert not _text_outside(fig), (name, _text_outside(fig))
        titles = [fig._suptitle.get_text()] if fig._suptitle is not None else []
        titles += [a.get_title() for a in fig.axes]
        assert any(titles), name  # each plot says what it shows
    # the interval level on the probability plots
    for name in ("convergence.png", "exceedance_by_record.png", "exceedance_by_pga_g.png"):
        legend = figures[name].axes[0].get_legend()
        assert any("95 % Wilson score interval" in t.get_text() for t in legend.get_texts()), name
    assert "95 % Wilson" in figures["exceedance.png"]._suptitle.get_text().replace("\n", " ")
    if fit:
        legend = [t.get_text() for t in figures["fragility_pga.png"].axes[0].get_legend().get_texts()]
        assert any("5-95 % bootstrap band" in t for t in legend) and any("median" in t and " g" in t for t in legend)


def test_a_long_title_would_leave_the_figure():
    # the check above can fail: an unwrapped title wider than its figure is caught
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 3.0), layout="constrained")
    fig.subplots().set_title("P(any vehicle: derailment > 0.8 or offload > 0.6) per bin of earthquake arrival time (s)")
    assert _text_outside(fig)
