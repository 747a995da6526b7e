"""`vbi-jax records [DIR]`: the record suite of a folder, as a campaign reads it, and why a record does not make
a three-component run; on the shared records and on small synthetic folders in the real formats."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from helpers import records_dir, tiny_campaign_toml

from vbi_jax.cli import main
from vbi_jax import GRAVITY as G
from vbi_jax.ground import survey_records


def _at2(path, values_g, dt, component, station="Test Station"):
    """A PEER NGA AT2 file: the 4-line header, then the values 5 per line (E15.7-style, no leading zero)."""
    lines = [
        "PEER NGA STRONG MOTION DATABASE RECORD",
        f"Synthetic-01, 1/2/2000, {station}, {component}",
        "ACCELERATION TIME SERIES IN UNITS OF G",
        f"NPTS=  {len(values_g):5d}, DT=   {dt:.4f} SEC".replace("0.", " ."),
    ]
    vals = [f"{v:15.7E}" for v in values_g]
    lines += ["".join(vals[i : i + 5]) for i in range(0, len(vals), 5)]
    path.write_text("\r\n".join(lines) + "\r\n")


def _knet(path, counts, direction, freq_hz=100):
    """A K-NET ASCII file: the 17-line header, then integer counts 8 per line."""
    hdr = [
        ("Origin Time", "2014/12/31 23:49:00"),
        ("Lat.", "35.6"),
        ("Long.", "140.1"),
        ("Depth. (km)", "84"),
        ("Mag.", "4.2"),
        ("Station Code", "TST001"),
        ("Station Lat.", "35.5"),
        ("Station Long.", "140.2"),
        ("Station Height(m)", "10"),
        ("Record Time", "2014/12/31 23:49:10"),
        ("Sampling Freq(Hz)", f"{freq_hz}Hz"),
        ("Duration Time(s)", f"{len(counts) / freq_hz:g}"),
        ("Dir.", direction),
        ("Scale Factor", "7845(gal)/8223790"),
        ("Max. Acc. (gal)", "1.0"),
        ("Last Correction", "2014/12/31 23:49:00"),
        ("Memo.", ""),
    ]
    lines = [f"{k:<18}{v}" for k, v in hdr]
    lines += [" ".join(str(c) for c in counts[i : i + 8]) + " " for i in range(0, len(counts), 8)]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture()
def suite(tmp_path):
    d = tmp_path / "records"
    rng = np.random.default_rng(3)
    good = d / "Good_RSN1"
    good.mkdir(parents=True)
    a = rng.uniform(-0.2, 0.2, size=(3, 12))
    a[0, 4] = 0.3125  # the PGA of H1, exactly representable in the file's 8 digits
    for vals, name, comp in zip(a, ("GOOD090.AT2", "GOOD180.AT2", "GOOD-UP.AT2"), ("90", "180", "UP")):
        _at2(good / name, vals, 0.01, comp)
    (good / "notes.csv").write_text("time_s,acc_g\n0,0\n0.01,0.1\n")  # not a component: ignored, as a run does
    one = d / "OneHorizontal_RSN2"
    one.mkdir()
    _at2(one / "ONE000.AT2", a[0], 0.01, "0")
    novert = d / "NoVertical_RSN3"
    novert.mkdir()
    _at2(novert / "NV000.AT2", a[0], 0.01, "0")
    _at2(novert / "NV090.AT2", a[1], 0.01, "90")
    dtdiff = d / "DtDiffers_RSN4"
    dtdiff.mkdir()
    _at2(dtdiff / "DT000.AT2", a[0], 0.01, "0")
    _at2(dtdiff / "DT090.AT2", np.repeat(a[1], 2), 0.005, "90")
    _at2(dtdiff / "DT-UP.AT2", a[2], 0.01, "UP")
    bad = d / "Truncated_RSN5"
    bad.mkdir()
    _at2(bad / "TR000.AT2", a[0], 0.01, "0")
    _at2(bad / "TR090.AT2", a[1], 0.01, "90")
    _at2(bad / "TR-UP.AT2", a[2], 0.01, "UP")
    text = (bad / "TR-UP.AT2").read_text().splitlines()
    (bad / "TR-UP.AT2").write_text("\n".join(text[:-1]) + "\n")  # the last data line lost: 10 of 12 values
    knet = d / "KNET_TST001"
    knet.mkdir()
    counts = rng.integers(-8000, -7800, size=(3, 16))
    for c, ext, direction in zip(counts, ("EW", "NS", "UD"), ("E-W", "N-S", "U-D")):
        _knet(knet / f"TST0011412312349.{ext}", c, direction)
    (d / "Empty").mkdir()
    return d, a, counts


def test_synthetic_suite_usable_and_why_not(suite):
    d, a, counts = suite
    recs = {r["record"]: r for r in survey_records(d)}
    assert list(recs) == sorted(recs)

    good = recs["Good_RSN1"]
    assert good["usable"] and good["reasons"] == []
    assert [c["component"] for c in good["components"]] == ["H1", "H2", "V"]
    assert [c["file"] for c in good["components"]] == ["GOOD090.AT2", "GOOD180.AT2", "GOOD-UP.AT2"]
    assert all(c["npts"] == 12 and c["dt_s"] == 0.01 for c in good["components"])
    assert good["components"][0]["pga_g"] == pytest.approx(0.3125, rel=1e-12)
    np.testing.assert_allclose([c["pga_g"] for c in good["components"]], np.abs(a).max(axis=1), rtol=1e-6)
    assert good["ignored"] == ["notes.csv"] and any("notes.csv" in n for n in good["notes"])
    assert (good["event"], good["station"]) == ("Synthetic-01", "Test Station")

    assert not recs["OneHorizontal_RSN2"]["usable"]
    assert "one horizontal component only" in recs["OneHorizontal_RSN2"]["reasons"]
    nv = recs["NoVertical_RSN3"]
    assert not nv["usable"] and nv["reasons"] == ["no vertical component"]
    assert any("zero vertical" in n for n in nv["notes"])  # a campaign would still run it

    # components of different dt: a run resamples them to the finest dt (GroundMotion.from_components), so
    # the record is usable; the note says what happens
    dt = recs["DtDiffers_RSN4"]
    assert dt["usable"], dt["reasons"]
    assert [c["dt_s"] for c in dt["components"]] == [0.01, 0.005, 0.01]
    assert any(n.startswith("dt differs between components") and "0.005 s" in n for n in dt["notes"])

    tr = recs["Truncated_RSN5"]
    assert not tr["usable"] and [u["file"] for u in tr["unreadable"]] == ["TR-UP.AT2"]
    assert len(tr["reasons"]) == 1 and tr["reasons"][0].startswith("unreadable file TR-UP.AT2: NPTS: truncated")
    assert "only 10 values follow" in tr["reasons"][0]
    assert [c["component"] for c in tr["components"]] == ["H1", "H2"]  # the readable ones are still listed

    kn = recs["KNET_TST001"]
    assert kn["usable"] and [c["component"] for c in kn["components"]] == ["H1", "H2", "V"]
    assert all(c["format"] == "K-NET" and c["npts"] == 16 and c["dt_s"] == 0.01 for c in kn["components"])
    gal = counts * (7845 / 8223790)
    gal = gal - gal.mean(axis=1, keepdims=True)
    np.testing.assert_allclose([c["pga_g"] for c in kn["components"]], np.abs(gal).max(axis=1) * 0.01 / G, rtol=1e-12)

    assert recs["Empty"]["reasons"] == ["no PEER AT2 or K-NET file"]


def test_records_verb_table_and_json(suite, capsys):
    d, _, _ = suite
    assert main(["records", str(d)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{d}: 7 records, 3 usable for a three-component run"
    assert out[1].split()[:3] == ["record", "event", "/"]
    row = {line.split()[0]: line for line in out[2:]}
    assert re.search(r"H1 H2 V\s+12/12/12\s+0\.01\s+0\.3125/", row["Good_RSN1"])
    assert row["OneHorizontal_RSN2"].rstrip().endswith("one horizontal component only; no vertical component")
    assert "  no  " in row["Truncated_RSN5"] and "truncated" in row["Truncated_RSN5"]
    assert re.search(r"0\.01/0\.005/0\.01", row["DtDiffers_RSN4"])

    assert main(["records", str(d), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert (rep["n_records"], rep["n_usable"]) == (7, 3)
    assert {r["record"]: r["usable"] for r in rep["records"]}["KNET_TST001"] is True


def test_records_verb_default_folder_and_errors(suite, tmp_path, monkeypatch, capsys):
    d, _, _ = suite
    monkeypatch.setenv("VBI_RECORDS", str(d))  # the default folder: as the studies find it
    assert main(["records", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["folder"] == str(d)

    assert main(["records", str(tmp_path / "missing")]) == 2
    assert "missing: records folder not found" in capsys.readouterr().err
    (tmp_path / "flat").mkdir()
    assert main(["records", str(tmp_path / "flat")]) == 2
    assert "no record sub-folders" in capsys.readouterr().err
    # a folder of component files without sub-folders is one record
    recs = survey_records(d / "Good_RSN1")
    assert len(recs) == 1 and recs[0]["record"] == "Good_RSN1" and recs[0]["usable"]

    import vbi_jax.studies

    monkeypatch.setattr(vbi_jax.studies, "find_records_dir", lambda records=None: None)
    assert main(["records"]) == 2
    assert "no records folder found" in capsys.readouterr().err


def _header_npts_dt(path):
    """NPTS and DT as the AT2 file's line 4 states them (read here with a regex of its own)."""
    line = path.read_text(encoding="latin-1").splitlines()[3]
    m = re.search(r"NPTS\s*=\s*(\d+)\s*,\s*DT\s*=\s*([.\d]+)", line)
    return int(m.group(1)), float(m.group(2))


def test_shared_records_match_their_headers():
    root = records_dir()
    recs = {r["record"]: r for r in survey_records(root)}
    fern = recs["NorthwestCalif01_1938_FerndaleCityHall_RSN5"]
    assert fern["usable"] and [c["component"] for c in fern["components"]] == ["H1", "H2", "V"]
    for c in fern["components"]:
        npts, dt = _header_npts_dt(root / fern["record"] / c["file"])
        assert (c["npts"], c["dt_s"]) == (npts, dt)
    assert (fern["components"][0]["npts"], fern["components"][0]["dt_s"]) == (8000, 0.005)
    assert fern["components"][0]["pga_g"] == pytest.approx(0.1501, abs=5e-5)  # SOURCES.md
    # the file named DWN whose header says UP is the vertical
    assert fern["components"][2]["file"] == "RSN5_NWCALIF.AB_A-FRNDWN.AT2"
    el = recs["ImperialValley02_1940_ElCentroArray9_RSN6"]
    assert [c["npts"] for c in el["components"]] == [5372, 5346, 5378]  # components differ in length
    assert any("zero-padded" in n for n in el["notes"]) and el["usable"]
    assert recs["Kobe_1995_Amagasaki_RSN1101"]["reasons"] == ["one horizontal component only", "no vertical component"]
    assert recs["LomaPrieta_1989_Corralitos_RSN753"]["reasons"] == ["no vertical component"]
    knet = recs["KNET_2014-12-31_ChibaM4.2_CHB003"]
    assert knet["usable"] and all((c["npts"], c["dt_s"]) == (6000, 0.01) for c in knet["components"])


def test_a_folder_of_csv_components_is_read_by_record_records_and_the_campaign(tmp_path, capsys):
    # a station folder of CSV components named as such (units from each header, one in gal): `record`,
    # `records` and a campaign take the same three components with the same PGAs
    from vbi_jax import Status
    from vbi_jax.campaign import load_config, run_campaign
    from vbi_jax.ground import GroundMotion

    folder = tmp_path / "records" / "MyQuake"
    folder.mkdir(parents=True)
    t = np.arange(400) * 0.01
    h1 = 0.19 * np.sin(2 * np.pi * 1.5 * t) * np.exp(-t)  # g
    h2 = 0.12 * np.cos(2 * np.pi * 2.0 * t) * np.exp(-t)  # g
    v = 40.0 * np.sin(2 * np.pi * 3.0 * t) * np.exp(-t)  # gal
    for name, col, values in (
        ("MyQuake_H1.csv", "acc_g", h1),
        ("MyQuake_H2.csv", "acc_g", h2),
        ("MyQuake_V.csv", "acc_gal", v),
    ):
        lines = [f"time_s,{col}"] + [f"{a:.4f},{b:.8f}" for a, b in zip(t, values)]
        (folder / name).write_text("\n".join(lines) + "\n")
    (folder / "readme.txt").write_text("station notes\n")  # not a component: ignored
    pga = np.array([np.max(np.abs(h1)) * G, np.max(np.abs(h2)) * G, np.max(np.abs(v)) * 0.01])

    motion = GroundMotion.from_folder(folder)
    np.testing.assert_allclose(np.asarray(motion.pga), pga, rtol=1e-6)

    assert main(["record", str(folder / "MyQuake_V.csv"), "--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["format"] == "CSV" and rec["pga_g"] == pytest.approx(pga[2] / G, rel=1e-6)

    (row,) = survey_records(tmp_path / "records")
    assert row["usable"] and row["ignored"] == ["readme.txt"]
    assert [c["file"] for c in row["components"]] == ["MyQuake_H1.csv", "MyQuake_H2.csv", "MyQuake_V.csv"]
    np.testing.assert_allclose([c["pga_g"] for c in row["components"]], pga / G, rtol=1e-6)

    (tmp_path / "campaign.toml").write_text(tiny_campaign_toml("csv-records", batch=2, mode="sequential"))
    pd.DataFrame(
        {"scenario_id": [0, 1], "record": ["MyQuake", "synthetic"], "pga_g": [0.1, 0.1], "arrival_time_s": [-0.5, -0.5]}
    ).to_csv(tmp_path / "scenarios.csv", index=False)
    cfg = load_config(tmp_path / "campaign.toml").updated({"ground": {"records": str(tmp_path / "records")}})
    out = run_campaign(cfg, tmp_path / "out", progress=False)
    assert (out["status"] == 0).all(), out["status_text"].tolist()
    assert out.loc[0, "derailment_v1"] != out.loc[1, "derailment_v1"]  # the record's own motion, not the synthetic
    assert int(Status.INPUT) not in out["status"].tolist()


def test_a_campaign_samples_every_usable_record_of_its_folder(suite, tmp_path):
    # `record = { dist = "all" }`: the usable records of `[ground] records` (the suite's three), equal weights
    from vbi_jax import VbiInputError
    from vbi_jax.campaign import campaign_scenarios, load_config, usable_records

    def config(records, record_spec, n=60):
        path = tmp_path / "all.toml"
        path.write_text(
            f"[campaign]\nname = 'all'\n[model]\nn_vehicles = 1\n[ground]\nrecords = '{records}'\n"
            f"[scenarios]\nn = {n}\nseed = 2\n[scenarios.distributions]\nrecord = {record_spec}\n"
            "arrival_time_s = { dist = 'uniform', low = 0.0, high = 1.0 }\n"
        )
        return load_config(path)

    d, _, _ = suite
    cfg = config(d, "{ dist = 'all' }")
    usable = sorted(r["record"] for r in survey_records(d) if r["usable"])
    assert usable_records(cfg) == usable == ["DtDiffers_RSN4", "Good_RSN1", "KNET_TST001"]
    counts = campaign_scenarios(cfg)["record"].value_counts()
    assert set(counts.index) == set(usable) and counts.min() >= 10  # 60 draws of 3 equally likely records

    with pytest.raises(VbiInputError, match="takes no parameters"):
        campaign_scenarios(config(d, "{ dist = 'all', p = [1.0] }"))
    lonely = tmp_path / "lonely"
    (lonely / "OneHorizontal").mkdir(parents=True)
    (lonely / "OneHorizontal" / "ONE000.AT2").write_text((d / "OneHorizontal_RSN2" / "ONE000.AT2").read_text())
    with pytest.raises(VbiInputError, match="no usable record"):
        campaign_scenarios(config(lonely, "{ dist = 'all' }"))
