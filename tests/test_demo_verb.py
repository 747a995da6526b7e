"""`vbi-jax demo`'s inputs: the campaign's ranges for PGA and speed, checked before any compute, with the
values in the units the user gave them; a speed unsafe in steady curving refused before compute."""

import re

import pytest

from vbi_jax import cli
from vbi_jax.scenario import MAX_PGA_G, MAX_SPEED_KMH


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--pga", "50"], f"expected a PGA in (0, {MAX_PGA_G:g}] g, got 50 g"),
        (["--pga", "0"], "got 0 g"),
        (["--speed", "-250"], f"expected a speed in (0, {MAX_SPEED_KMH:g}] km/h, got -250 km/h"),
        (["--speed", "501"], "got 501 km/h"),
        (["--vehicles", "0"], "expected --vehicles >= 1"),
    ],
)
def test_out_of_range_inputs_are_refused_before_compute(argv, message, capsys, tmp_path):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--no-progress", *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # nothing computed, nothing written


def test_the_help_states_the_ranges_that_are_checked(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert re.search(rf"PGA of the synthetic motion, g, in \(0, {MAX_PGA_G:g}\]", text)
    assert re.search(rf"train speed, km/h, in \(0, {MAX_SPEED_KMH:g}\]", text)


def test_the_demo_refuses_an_unsafe_speed_before_compute(capsys, tmp_path):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--no-progress", "--speed", "250"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "--speed: at this speed the train's steady curving" in err
    assert "250 km/h: cant deficiency 663 mm, steady Q/P" in err and "offload" in err
    assert "a wheel loses contact" in err and "pass --allow-unsafe" in err
    assert not out.exists()


def test_the_printed_peaks_are_the_written_ones_under_one_wheel_numbering(capsys, tmp_path):
    import json
    from types import SimpleNamespace

    import pandas as pd

    from vbi_jax._verbs.demo import demo_summary
    from vbi_jax.studies import wheel_name

    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--no-progress", "--vehicles", "2"]) == 0
    printed = capsys.readouterr().out
    written = json.loads((out / "summary.json").read_text())
    args = SimpleNamespace(seed=0, pga=0.1, speed=120.0, out=str(out))
    summary = demo_summary(written, args, 1.0, "2 CRH380A-type vehicles at 120 km/h on the reference curved bridge")
    assert [c["key"] for c in summary["checks"]] == [
        "peak_derailment_factor",
        "peak_offload_factor",
        "peak_carbody_acc_vertical_ms2",
        "peak_carbody_acc_lateral_ms2",
    ]
    for c in summary["checks"]:  # the train's peak, as summary.json holds it, named where it occurred
        assert c["value"] == written[c["key"]]
        assert f"{c['metric']}: {c['value']:.3f}" in printed
    for key in ("peak_carbody_acc_vertical", "peak_carbody_acc_lateral"):
        per = written[f"{key}_per_vehicle_ms2"]
        assert len(per) == 2 and written[f"{key}_ms2"] == max(per)
        assert per[written[f"{key}_vehicle"] - 1] == max(per)
        assert f"vehicle {written[f'{key}_vehicle']} (of 2 vehicles)" in printed
    for k in ("derailment", "offload"):
        where = wheel_name(written[f"peak_{k}_factor_vehicle"], written[f"peak_{k}_factor_wheel"])
        assert written[f"peak_{k}_factor_where"] == where and where in printed
    assert f"peak midspan vertical displacement: {written['peak_midspan_vertical_mm']:.3g} mm" in printed
    assert "peak deck vertical displacement: " in printed and "largest wheel-rail constraint residual" in printed
    assert "_mm:" not in printed and "_m:" not in printed and "peak_" not in printed  # no raw keys
    # the histories name vehicles and wheels as the printed lines do
    cols = list(pd.read_csv(out / "histories.csv", nrows=1).columns)
    assert "vehicle1_wheelset1_left_normal_kN" in cols and "vehicle2_carbody_acc_vertical_ms2" in cols
    crit = [c for c in cols if c.startswith(("derailment_", "offload_"))]
    assert len(crit) == 2 and all("_wheelset" in c and c.endswith(("_left", "_right")) for c in crit)
    _, v, _, ws, side, _ = written["peak_derailment_factor_where"].replace(",", "").split()
    assert f"derailment_vehicle{v}_wheelset{ws}_{side}" in cols
