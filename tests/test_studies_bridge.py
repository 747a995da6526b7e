"""The bridge studies and the verbs that run them, on small settings."""

import json

import numpy as np

import vbi_jax
from vbi_jax.bridge import BridgeSpec, assemble_bridge, modal_reduction
from vbi_jax.cli import main
from vbi_jax.ground import synthetic_ground_motion
from vbi_jax.studies import bridge_seismic_study, modes_study

COARSE = BridgeSpec(max_deck_element=6.0, pier_elements=4)


def test_modes_study_writes_tables_and_figure(tmp_path):
    s = modes_study(tmp_path, n_modes=4, spec=COARSE)
    assert (tmp_path / "modes.csv").exists() and (tmp_path / "figure03_modes.png").stat().st_size > 10_000
    unc, eff = np.array(s["periods_uncracked_s"]), np.array(s["periods_effective_s"])
    assert unc.shape == eff.shape == (4,)
    # halving pier EI and deck GJ can only lengthen the periods
    assert np.all(eff >= unc * (1 - 1e-12)) and eff[0] > unc[0]
    # the table's periods are the eigen-solution's
    w, _ = assemble_bridge(COARSE.replace(stiffness="effective")).eigen(n_modes=4)
    np.testing.assert_allclose(eff, 2 * np.pi / w, rtol=1e-12)


def test_bridge_seismic_study_peaks_match_histories(tmp_path):
    motion = synthetic_ground_motion(seed=5, duration=3.0)
    s = bridge_seismic_study(tmp_path, motion=motion, spec=COARSE, f_max=15.0)
    assert s["successful"]
    import pandas as pd

    h = pd.read_csv(tmp_path / "midspan_histories.csv")
    assert abs(h["radial_mm_bridge_only"].abs().max() - s["bridge_only_peak_midspan_radial_mm"]) < 1e-9
    # the traffic mass lengthens the first period
    assert s["first_period_s"]["with_0.3Q"] > s["first_period_s"]["bridge_only"]
    for f in s["files"]:
        assert (tmp_path / f.split("/")[-1]).exists()


def test_study_verb_json(tmp_path, capsys):
    assert main(["study", "modes", "--out", str(tmp_path), "--json", "--no-plot"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["periods_effective_s"]) == 6
    assert out["periods_effective_s"] == sorted(out["periods_effective_s"], reverse=True)


def test_every_verb_has_help(capsys):
    from vbi_jax.cli import VERBS

    for verb in VERBS:
        try:
            main([verb, "--help"])
        except SystemExit as e:
            assert e.code == 0
        assert "usage: vbi-jax " + verb in capsys.readouterr().out
