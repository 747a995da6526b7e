"""Accelerogram readers: the shared records against SOURCES.md, round trips of every header variant,
corruption and bad input, and the `vbi-jax record` verb."""

from __future__ import annotations

import itertools
import json
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import records_dir
from vbi_jax import cli
from vbi_jax._errors import VbiInputError
from vbi_jax import GRAVITY as G
from vbi_jax.ground import detect_format, read_at2, read_csv_record, read_knet, read_record_file

_COUNTER = itertools.count()


def _write(dirpath, text: str, name: str | None = None, newline: str = "\n"):
    p = dirpath / (name or f"f{next(_COUNTER)}.dat")
    p.write_bytes(text.replace("\n", newline).encode("latin-1"))
    return p


# ---------------------------------------------------------------------------------------------- SOURCES.md


def _sources_table():
    path = records_dir() / "SOURCES.md"
    rows = []
    header = None
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == "Folder / file":
            header = cells
            continue
        if header is None or len(cells) != len(header) or not cells[0].startswith("`"):
            continue
        row = dict(zip(header, cells))
        row["path"] = row["Folder / file"].strip("`")
        rows.append(row)
    return rows


def test_every_shared_record_matches_sources_table():
    rows = _sources_table()
    assert len(rows) >= 60
    root = records_dir()
    listed = {r["path"] for r in rows}
    on_disk = {str(p.relative_to(root)) for p in root.glob("*/*") if p.is_file()}
    assert on_disk == listed  # the table is the complete, independent reference
    for row in rows:
        rec = read_record_file(root / row["path"])
        assert rec.npts == int(row["NPTS"]), row["path"]
        assert abs(rec.dt - float(row["DT (s)"])) < 1e-12, row["path"]
        pga_ref = float(re.match(r"[\d.]+", row["PGA (g)"]).group(0))
        pga_g = rec.pga / G
        assert abs(pga_g - pga_ref) <= max(5e-5, 1e-3 * pga_ref), (row["path"], pga_g, pga_ref)
        assert abs(rec.pga - float(row["PGA (m/s2)"])) <= 6e-4, row["path"]
        if row["Format"] == "PEER AT2":
            assert rec.format == "PEER-AT2"
            assert rec.component == row["Comp. (header)"]
            assert rec.station == row["Station"]
            assert f"{rec.event}, {rec.date}" == row["Event (header)"]
            assert rec.units == "g"
        else:
            assert rec.format == "K-NET"
            assert rec.station == row["Station"]
            assert rec.component == row["Comp. (header)"]
            gal = float(re.search(r"\(([\d.]+) gal\)", row["PGA (g)"]).group(1))
            assert abs(rec.pga * 100.0 - gal) < 1.5e-3  # SOURCES: matches header Max. Acc. to 0.001 gal
            assert abs(rec.pga * 100.0 - rec.extra["header_max_acc_gal"]) < 1.5e-3
            assert abs(np.mean(rec.acc)) < 1e-12  # mean removed


def test_line_endings_of_shared_files_are_both_present():
    """The shared set really exercises CRLF and LF (so the test above covers both)."""
    eols = {r["EOL"] for r in _sources_table()}
    assert eols == {"CRLF", "LF"}


# ---------------------------------------------------------------------------------------------- AT2 round trip


def _peer_float(v: float) -> str:
    """E15.7 without the leading zero, as PEER writes: `  -.1234567E-02`."""
    if v == 0.0:
        return "   .0000000E+00"
    s = f"{v:.6E}"  # d.ddddddE±xx
    mant, exp = s.split("E")
    sign = "-" if mant.startswith("-") else ""
    digits = mant.lstrip("-").replace(".", "")
    e = int(exp) + 1
    return f"{sign}.{digits}E{e:+03d}".rjust(15)


def _dt_text(dt: float, style: int) -> str:
    return f"{dt:.4f}".lstrip("0") if style == 0 else f"{dt:.4f}"


def _at2_text(vals, dt, variant, per_line, dt_style, trailer):
    npts = len(vals)
    dts = _dt_text(dt, dt_style)
    line4 = {
        "comma": f"NPTS=   {npts}, DT=   {dts} SEC,                                   ",
        "nocomma": f"NPTS=   {npts}, DT=   {dts} SEC",
        "filter": f"NPTS=   {npts}, DT=   {dts} SEC,  -5 POLE @      .03000 HZ,   0 POLE @      .00000",
        "new": f"   {npts}    {dts}    NPTS, DT",
    }[variant]
    body = []
    for i in range(0, npts, per_line):
        body.append("".join(_peer_float(v) for v in vals[i : i + per_line]))
    lines = [
        "PEER NGA STRONG MOTION DATABASE RECORD",
        "Imperial Valley-06, 10/15/1979, Calexico Fire Station, 225",
        "ACCELERATION TIME SERIES IN UNITS OF G",
        line4,
        *body,
    ]
    return "\n".join(lines) + "\n" + trailer


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    # E15.7 fields hold two-digit exponents, as in every PEER file
    vals=st.lists(st.floats(-2.0, 2.0).map(lambda v: 0.0 if abs(v) < 1e-90 else v), min_size=1, max_size=40),
    dt=st.sampled_from([0.005, 0.01, 0.02, 0.0025]),
    variant=st.sampled_from(["comma", "nocomma", "filter", "new"]),
    per_line=st.integers(1, 8),
    dt_style=st.integers(0, 1),
    newline=st.sampled_from(["\n", "\r\n"]),
    trailer=st.sampled_from(["", "          \n", "\n\n"]),
)
def test_at2_round_trip_all_header_variants(tmp_path_factory, vals, dt, variant, per_line, dt_style, newline, trailer):
    d = tmp_path_factory.mktemp("at2", numbered=True)
    text = _at2_text(vals, dt, variant, per_line, dt_style, trailer)
    p = _write(d, text, "rec.AT2.txt", newline)  # extension is irrelevant: detected from content
    assert detect_format(p.read_bytes().decode()) == "PEER-AT2"
    rec = read_record_file(p)
    assert rec.format == "PEER-AT2"
    assert rec.npts == len(vals)
    assert rec.dt == pytest.approx(dt, abs=1e-12)
    expected = np.array([float(_peer_float(v)) for v in vals]) * G
    np.testing.assert_array_equal(rec.acc, expected)
    assert (rec.event, rec.date, rec.station, rec.component) == (
        "Imperial Valley-06",
        "10/15/1979",
        "Calexico Fire Station",
        "225",
    )


def test_peer_float_formatter_is_what_peer_writes():
    assert _peer_float(-0.001234567) == "  -.1234567E-02"
    assert float(_peer_float(0.4557130e-05)) == pytest.approx(0.4557130e-05, rel=1e-7)


# ---------------------------------------------------------------------------------------------- K-NET round trip


def _knet_text(counts, freq, sx, sy, direction="E-W", duration=None):
    if duration is None:
        duration = len(counts) / freq
    hdr = [
        "Origin Time       2014/12/31 23:49:00",
        "Lat.              35.785",
        "Long.             139.887",
        "Depth. (km)       84",
        "Mag.              4.2",
        "Station Code      CHB003",
        "Station Lat.      35.7943",
        "Station Long.     140.0564",
        "Station Height(m) 28",
        "Record Time       2014/12/31 23:50:11",
        f"Sampling Freq(Hz) {freq:g}Hz",
        f"Duration Time(s)  {duration:g}",
        f"Dir.              {direction}",
        f"Scale Factor      {sx}(gal)/{sy}",
        "Max. Acc. (gal)   8.000",
        "Last Correction   2014/12/31 23:50:12",
        "Memo.             ",
    ]
    body = ["".join(f"{c:8d} " for c in counts[i : i + 8]) for i in range(0, len(counts), 8)]
    return "\n".join(hdr + body) + "\n"


@settings(max_examples=30, deadline=None)
@given(
    counts=st.lists(st.integers(-9_000_000, 9_000_000), min_size=2, max_size=50),
    freq=st.sampled_from([100, 200, 50]),
    sx=st.sampled_from([7845, 3920]),
    sy=st.sampled_from([8223790, 6182761]),
    newline=st.sampled_from(["\n", "\r\n"]),
)
def test_knet_round_trip(tmp_path_factory, counts, freq, sx, sy, newline):
    d = tmp_path_factory.mktemp("knet", numbered=True)
    p = _write(d, _knet_text(counts, freq, sx, sy), "x.NS", newline)
    rec = read_record_file(p)
    assert rec.format == "K-NET"
    assert rec.npts == len(counts)
    assert rec.dt == pytest.approx(1.0 / freq, rel=1e-15)
    gal = np.array(counts, float) * sx / sy
    np.testing.assert_allclose(rec.acc, (gal - gal.mean()) * 0.01, rtol=1e-12, atol=1e-12)
    assert rec.station == "CHB003" and rec.component == "E-W"


# ---------------------------------------------------------------------------------------------- CSV round trip


@settings(max_examples=30, deadline=None)
@given(
    vals=st.lists(st.floats(-50, 50, allow_nan=False), min_size=2, max_size=40),
    dt=st.sampled_from([0.005, 0.01, 0.02]),
    sep=st.sampled_from([",", ";", "\t", "  "]),
    two_col=st.booleans(),
    units=st.sampled_from(["g", "m/s2", "gal", "cm/s2"]),
    newline=st.sampled_from(["\n", "\r\n"]),
    header=st.booleans(),
)
def test_csv_round_trip(tmp_path_factory, vals, dt, sep, two_col, units, newline, header):
    d = tmp_path_factory.mktemp("csv", numbered=True)
    lines = []
    if header:
        lines.append(f"time{sep}acc" if two_col else "acc")
    for k, v in enumerate(vals):
        lines.append(f"{k * dt!r}{sep}{v!r}" if two_col else f"{v!r}")
    p = _write(d, "\n".join(lines) + "\n", "r.txt", newline)
    rec = read_record_file(p, units=units, dt=None if two_col else dt)
    factor = {"g": G, "m/s2": 1.0, "gal": 0.01, "cm/s2": 0.01}[units]
    assert rec.format == "CSV"
    np.testing.assert_array_equal(rec.acc, np.array(vals) * factor)
    assert rec.dt == pytest.approx(dt, rel=1e-9)


def test_csv_units_from_header_or_an_error(tmp_path):
    p = _write(tmp_path, "time (s), acc (g)\n0, 0.5\n0.01, -0.25\n0.02, 0.0\n")
    rec = read_csv_record(p)
    np.testing.assert_allclose(rec.acc, [0.5 * G, -0.25 * G, 0.0])
    assert rec.units == "g"
    # no units anywhere: an error naming the file and the way out, not m/s^2 assumed
    p2 = _write(tmp_path, "0 1.0\n0.01 2.0\n", "bare.csv")
    with pytest.raises(VbiInputError, match="bare.csv.*units") as e:
        read_csv_record(p2)
    assert "time_s,acc_g" in str(e.value)
    assert read_csv_record(p2, units="gal").pga == pytest.approx(0.02)
    # the argument wins over the header
    assert read_csv_record(p, units="m/s2").pga == pytest.approx(0.5)


@pytest.mark.parametrize(
    "header, factor",
    [
        ("time_s,acc_g", G),
        ("time_s, acc_G", G),
        ("t,g", G),
        ("time (s), acc (g)", G),
        ("t [s]; a [m/s^2]", 1.0),
        ("time_s,acc_m/s2", 1.0),
        ("time,acc_mps2", 1.0),
        ("t s acc m/s/s", 1.0),
        ("# time, acc_cm/s2", 0.01),
        ("time_s,acc_gal", 0.01),
        ("time-s,acc-cm/s^2", 0.01),
        ("t,a (Gal)", 0.01),
    ],
)
def test_csv_units_in_common_header_spellings(tmp_path, header, factor):
    # a header `time_s,acc_g` must not be read as m/s^2 (PGA 0.0102 g instead of 0.0998 g)
    p = _write(tmp_path, f"{header}\n0,0.0998\n0.01,-0.05\n0.02,0.0\n")
    rec = read_csv_record(p)
    assert rec.pga == pytest.approx(0.0998 * factor, rel=1e-12)


def test_csv_header_with_two_acceleration_units_is_an_error(tmp_path):
    p = _write(tmp_path, "time_s,acc_g,acc_gal\n0,1\n0.01,2\n", "two.csv")
    with pytest.raises(VbiInputError, match="two.csv.*different acceleration units"):
        read_csv_record(p)


# ---------------------------------------------------------------------------------------------- corruption


def _good_at2():
    return _at2_text([0.01 * (k - 7) for k in range(23)], 0.01, "comma", 5, 0, "")


@settings(max_examples=50, deadline=None)
@given(data=st.data())
def test_random_corruption_gives_only_vbi_input_error(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("bad", numbered=True)
    kind = data.draw(st.sampled_from(["at2", "knet", "csv"]))
    if kind == "at2":
        text = _good_at2()
    elif kind == "knet":
        text = _knet_text([(-1) ** k * 100 * k for k in range(20)], 100, 7845, 8223790)
    else:
        text = "t, a\n" + "".join(f"{k * 0.01}, {np.sin(k)}\n" for k in range(20))
    op = data.draw(st.sampled_from(["truncate", "replace", "delete", "insert"]))
    i = data.draw(st.integers(0, len(text) - 1))
    if op == "truncate":
        text = text[:i]
    elif op == "replace":
        text = text[:i] + data.draw(st.sampled_from(list("xX,;.-+eE?\t 9NaN"))) + text[i + 1 :]
    elif op == "delete":
        j = data.draw(st.integers(i, min(len(text), i + 40)))
        text = text[:i] + text[j:]
    else:
        text = text[:i] + data.draw(st.sampled_from(["nan", "abc", "1e999", ",,", "-.5E-0.2", "\n\n"])) + text[i:]
    p = _write(d, text)
    try:
        rec = read_record_file(p, dt=0.01)
    except VbiInputError as exc:
        assert str(p) in str(exc)
        return
    assert np.all(np.isfinite(rec.acc)) and rec.dt > 0 and rec.npts >= 1


# ---------------------------------------------------------------------------------------------- bad input


def _bad_cases(tmp_path):
    at2 = _good_at2()
    lines = at2.splitlines()
    truncated = "\n".join(lines[:-2]) + "\n"
    nonnum = at2.replace(".1000000E-01", ".10x0000E-01", 1)
    nohdr = "\n".join(lines[:3] + lines[4:]) + "\n"
    dt0 = at2.replace("DT=   .0100", "DT=   .0000")
    dtneg = at2.replace("DT=   .0100", "DT=  -.0100")
    nan = at2.replace(".1000000E-01", "NaN", 1)
    knet_trunc = _knet_text(list(range(20)), 100, 7845, 8223790, duration=1.0)
    knet_f0 = _knet_text(list(range(20)), 100, 7845, 8223790).replace("100Hz", "0Hz")
    knet_float = _knet_text(list(range(20)), 100, 7845, 8223790).replace("       5 ", "     5.5 ")
    return {
        "truncated AT2": (truncated, {}),
        "non-numeric AT2": (nonnum, {}),
        "AT2 header without NPTS/DT": (nohdr, {}),
        "AT2 dt = 0": (dt0, {}),
        "AT2 dt < 0": (dtneg, {}),
        "AT2 NaN value": (nan, {}),
        "K-NET truncated": (knet_trunc, {}),
        "K-NET zero sampling frequency": (knet_f0, {}),
        "K-NET non-integer count": (knet_float, {}),
        "CSV NaN": ("0, 1\n0.01, nan\n0.02, 3\n", {}),
        "CSV non-numeric": ("0, 1\n0.01, 1.5q\n", {}),
        "CSV unknown units": ("0, 1\n0.01, 2\n", {"units": "furlongs/fortnight2"}),
        "CSV one column without dt": ("1\n2\n3\n", {}),
        "CSV dt <= 0": ("1\n2\n3\n", {"dt": -0.01}),
        "CSV non-uniform time": ("0, 1\n0.01, 2\n0.03, 3\n", {}),
        "CSV ragged rows": ("0, 1\n0.01\n", {}),
        "empty file": ("", {}),
        "blank file": ("  \n\n \n", {}),
    }


_BAD_CASE_NAMES = [
    "truncated AT2",
    "non-numeric AT2",
    "AT2 header without NPTS/DT",
    "AT2 dt = 0",
    "AT2 dt < 0",
    "AT2 NaN value",
    "K-NET truncated",
    "K-NET zero sampling frequency",
    "K-NET non-integer count",
    "CSV NaN",
    "CSV non-numeric",
    "CSV unknown units",
    "CSV one column without dt",
    "CSV dt <= 0",
    "CSV non-uniform time",
    "CSV ragged rows",
    "empty file",
    "blank file",
]


@pytest.mark.parametrize("case", _BAD_CASE_NAMES)
def test_bad_input_raises_naming_the_file(tmp_path, case):
    text, kw = _bad_cases(tmp_path)[case]
    p = _write(tmp_path, text, "bad_record.xyz")
    with pytest.raises(VbiInputError) as ei:
        read_record_file(p, **kw)
    assert "bad_record.xyz" in str(ei.value)
    assert ei.value.source == str(p)


def test_bad_input_messages_say_what_was_expected(tmp_path):
    cases = _bad_cases(tmp_path)
    msgs = {}
    for case in ("truncated AT2", "AT2 header without NPTS/DT", "AT2 NaN value", "CSV unknown units", "AT2 dt = 0"):
        text, kw = cases[case]
        with pytest.raises(VbiInputError) as ei:
            read_record_file(_write(tmp_path, text), **kw)
        msgs[case] = str(ei.value)
    assert "NPTS = 23" in msgs["truncated AT2"] and "only 15 values" in msgs["truncated AT2"]
    assert "NPTS" in msgs["AT2 header without NPTS/DT"]
    assert "not finite" in msgs["AT2 NaN value"]
    assert "furlongs" in msgs["CSV unknown units"] and "'g'" in msgs["CSV unknown units"]
    assert "> 0" in msgs["AT2 dt = 0"]


def test_specific_readers_and_missing_file(tmp_path):
    p = _write(tmp_path, _good_at2())
    assert read_at2(p).npts == 23
    with pytest.raises(VbiInputError, match="NPTS/DT"):
        read_at2(_write(tmp_path, "0, 1\n0.01, 2\n"))
    with pytest.raises(VbiInputError, match="Scale Factor|header"):
        read_knet(p)
    with pytest.raises(VbiInputError, match="not found"):
        read_record_file(tmp_path / "nope.AT2")
    with pytest.raises(VbiInputError, match="directory"):
        read_record_file(tmp_path)


# ---------------------------------------------------------------------------------------------- the verb


def test_record_verb_json(tmp_path, capsys):
    p1 = _write(tmp_path, _good_at2(), "a.AT2")
    p2 = _write(tmp_path, _knet_text([0, 100, -100, 50] * 5, 100, 7845, 8223790), "b.EW")
    assert cli.main(["record", str(p1), str(p2), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["format"] for o in out] == ["PEER-AT2", "K-NET"]
    assert out[0]["file"] == str(p1)
    assert out[0]["npts"] == 23 and out[0]["dt_s"] == pytest.approx(0.01)
    assert out[0]["pga_g"] == pytest.approx(0.15, rel=1e-9)  # max |0.01 (k - 7)|, k = 22
    assert out[0]["station"] == "Calexico Fire Station" and out[0]["component"] == "225"
    gal = np.array([0, 100, -100, 50] * 5) * 7845 / 8223790
    assert out[1]["pga_g"] == pytest.approx(np.max(np.abs(gal - gal.mean())) * 0.01 / G, rel=1e-9)
    for key in ("file", "format", "npts", "dt_s", "pga_g", "event", "station", "component", "units"):
        assert key in out[1]
    assert out[0]["units"] == "g"


def test_record_verb_prints_the_units_of_a_csv_file(tmp_path, capsys):
    p = _write(tmp_path, "time_s,acc_g\n0,0.0998\n0.01,-0.05\n0.02,0.0\n", "r.csv")
    assert cli.main(["record", str(p)]) == 0
    out = capsys.readouterr().out
    assert "read in g" in out and "PGA 0.09980 g" in out
    bare = _write(tmp_path, "0,0.0998\n0.01,-0.05\n", "bare.csv")
    assert cli.main(["record", str(bare)]) == 2
    assert "bare.csv" in capsys.readouterr().err
    assert cli.main(["record", str(bare), "--units", "g", "--json"]) == 0
    (o,) = json.loads(capsys.readouterr().out)
    assert o["units"] == "g" and o["pga_g"] == pytest.approx(0.0998, rel=1e-12)


def test_record_verb_table_and_bad_file(tmp_path, capsys):
    p1 = _write(tmp_path, _good_at2(), "a.AT2")
    assert cli.main(["record", str(p1)]) == 0
    out = capsys.readouterr().out
    assert "PEER-AT2" in out and "NPTS 23" in out and "0.15000 g" in out
    bad = _write(tmp_path, "", "empty.AT2")
    assert cli.main(["record", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "empty.AT2" in err and "empty" in err


def test_record_verb_on_a_shared_file(capsys):
    root = records_dir()
    f = root / "NorthwestCalif01_1938_FerndaleCityHall_RSN5" / "RSN5_NWCALIF.AB_A-FRN045.AT2"
    assert cli.main(["record", str(f), "--json"]) == 0
    (o,) = json.loads(capsys.readouterr().out)
    assert o["npts"] == 8000 and o["dt_s"] == pytest.approx(0.005)
    assert abs(o["pga_g"] - 0.1501) < 5e-5
