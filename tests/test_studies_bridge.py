"""The bridge studies and the verbs that run them, on small settings."""

import json
import sys

import numpy as np

import vbi_jax
from vbi_jax.bridge import assemble_bridge
from vbi_jax.cli import main
from vbi_jax.studies import bridge_seismic_study, modes_study

from helpers import SMALL_BRIDGE, small_bridge_motion


def test_modes_study_writes_tables_and_figure(tmp_path):
    s = modes_study(tmp_path, n_modes=4, spec=SMALL_BRIDGE)
    assert (tmp_path / "modes.csv").exists() and (tmp_path / "figure03_modes.png").stat().st_size > 10_000
    unc, eff = np.array(s["periods_uncracked_s"]), np.array(s["periods_effective_s"])
    assert unc.shape == eff.shape == (4,)
    # halving pier EI and deck GJ can only lengthen the periods
    assert np.all(eff >= unc * (1 - 1e-12)) and eff[0] > unc[0]
    # the table's periods are the eigen-solution's
    w, _ = assemble_bridge(SMALL_BRIDGE.replace(stiffness="effective")).eigen(n_modes=4)
    np.testing.assert_allclose(eff, 2 * np.pi / w, rtol=1e-12)


def test_bridge_seismic_study_peaks_match_histories(tmp_path):
    motion = small_bridge_motion(seed=5, duration=3.0)
    s = bridge_seismic_study(tmp_path, motion=motion, spec=SMALL_BRIDGE, f_max=15.0)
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


def test_help_does_not_import_jax():
    """`vbi-jax --help` and every verb's `--help` answer without importing JAX, NumPy or pandas (the package
    loads its subpackages on first use), so they answer at once."""
    import subprocess
    import sys

    from vbi_jax.cli import VERBS

    code = (
        "import sys, time\n"
        "t = time.perf_counter()\n"
        "from vbi_jax.cli import main\n"
        "for argv in [['--help']] + [[v, '--help'] for v in sys.argv[1:]]:\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit as e:\n"
        "        assert e.code == 0, (argv, e.code)\n"
        "heavy = sorted(m for m in ('jax', 'numpy', 'pandas', 'scipy') if m in sys.modules)\n"
        "print('HEAVY', heavy, 'SECONDS', time.perf_counter() - t)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, *VERBS], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = [x for x in out.stdout.splitlines() if x.startswith("HEAVY")][0]
    assert line.startswith("HEAVY []"), line
    assert float(line.split()[-1]) < 5.0  # 0.03 s here; generous for a loaded CI machine


def test_lazy_package_names_match_the_registries():
    from vbi_jax._verbs.study import STUDY_NAMES
    from vbi_jax._verbs.verify import CASE_NAMES
    from vbi_jax.studies import STUDIES
    from vbi_jax.verify._registry import _CASES

    assert STUDY_NAMES == tuple(STUDIES)
    # the package's own cases (tests may register more of their own)
    builtin = {n for n, fn in _CASES.items() if getattr(fn, "__module__", "").startswith("vbi_jax")}
    assert set(CASE_NAMES) == builtin
    # the re-exported names resolve lazily, to the subpackages' objects
    from vbi_jax.coupled import simulate
    from vbi_jax.ground import GroundMotion

    assert vbi_jax.simulate is simulate and vbi_jax.GroundMotion is GroundMotion
    assert {"simulate", "GroundMotion", "GRAVITY", "VbiInputError"} <= set(vbi_jax.__all__)
    assert "coupled" in dir(vbi_jax)
    try:
        vbi_jax.no_such_name
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("expected AttributeError")


def test_summaries_are_strict_json(tmp_path):
    """`summary.json` and every verb's --json hold null where a value is not finite (a contact loss that never
    happened is inf in the run): standard JSON, which strict readers accept (no Infinity or NaN tokens)."""
    import numpy as np

    from vbi_jax._json import dumps, json_safe
    from vbi_jax.studies._common import write_json

    obj = {
        "contact_loss_time_s": float("inf"),
        "peaks": np.array([1.5, np.nan]),
        "n": np.int64(3),
        "nested": ({"x": -np.inf},),
        "flag": np.bool_(True),
        "label": "synthetic",
    }
    assert json_safe(obj) == {
        "contact_loss_time_s": None,
        "peaks": [1.5, None],
        "n": 3,
        "nested": [{"x": None}],
        "flag": True,
        "label": "synthetic",
    }
    write_json(tmp_path / "summary.json", obj)

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    back = json.loads((tmp_path / "summary.json").read_text(), parse_constant=refuse)
    assert back["contact_loss_time_s"] is None and back["peaks"] == [1.5, None]
    assert json.loads(dumps(obj), parse_constant=refuse)["nested"] == [{"x": None}]


def test_interrupt_and_closed_pipe_end_quietly(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the campaign verb: the resume message and exit status 130, no traceback; a reader that
    closed the pipe (`vbi-jax ... | head`) ends the command quietly with status 0."""
    import io

    import vbi_jax.campaign as campaign
    from vbi_jax.campaign import EXAMPLE_CONFIG

    (tmp_path / "c.toml").write_text(EXAMPLE_CONFIG)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign, "run_campaign", interrupted)
    assert main(["campaign", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 130
    err = capsys.readouterr().err
    assert "interrupted after" in err and "rerun the same command to resume" in err and "Traceback" not in err

    class ClosedPipe(io.StringIO):
        def write(self, s):
            raise BrokenPipeError

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main(["campaign", "--example"]) == 0
