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
