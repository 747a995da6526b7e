"""The verification suite (`vbi_jax.verify`, `vbi-jax verify`): every case against its independent reference,
the NumPy Fryba series against the verification.md table, the public moving-load API and the verb."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from helpers import rel_err
from vbi_jax._errors import VbiInputError
from vbi_jax.cli import main
from vbi_jax.verify import _coupled_dynamic as cd
from vbi_jax.verify import (
    BIGGS,
    FRYBA_TABLE,
    SPRUNG_MASS_CASE_GRAVITY,
    VEHICLE,
    biggs_modal,
    check,
    critical_speed,
    fryba_daf,
    moving_force_case,
    moving_force_response,
    register_case,
    registered_cases,
    run_case,
    run_verification,
    sprung_mass_response,
    unregister_case,
)

STATIC = lambda P: P * BIGGS["length"] ** 3 / (48 * BIGGS["youngs_modulus"] * BIGGS["inertia"])  # noqa: E731


@pytest.fixture(scope="module")
def suite():
    """Every registered case, run once through the same machinery as `vbi-jax verify`."""
    return run_verification()


# ------------------------------------------------------------------------------------------- the suite
@pytest.mark.parametrize(
    "group",
    [
        "moving-force",
        "fryba-series",
        "sprung-mass",
        "integrators",
        "frequencies",
        "large-radius",
        "dt-convergence",
        "mode-convergence",
        "coupled-static",
        "coupled-paths",
        "creepage-inclined-rail",
        "creepage-translating-rail",
        "creepage-deck-slope",
        "gravity-car-sway",
        "gravity-load-transfer",
        "coupled-fryba",
        "coupled-vehicle-mass",
    ],
)
def test_every_case_passes(suite, group):
    rows = suite[suite.group == group]
    assert len(rows) > 0
    bad = rows[~rows.passed]
    assert bad.empty, bad[["case", "computed", "reference", "error", "tolerance"]].to_string()
    assert np.all(rows.error <= rows.tolerance)


def test_suite_covers_all_registered_cases(suite):
    assert set(suite.group) == set(registered_cases())
    assert list(suite.columns[:7]) == ["group", "case", "computed", "reference", "error", "tolerance", "passed"]


def test_moving_force_against_table_within_one_percent(suite):
    rows = suite[suite.group == "moving-force"]
    assert len(rows) == len(FRYBA_TABLE)
    np.testing.assert_allclose(rows.computed.to_numpy(), list(FRYBA_TABLE.values()), rtol=1e-2)
    # far better than the 1 % asked: 10 modes and T/2048 against a 3-decimal table
    assert rows.error.max() < 1e-3
    assert np.all(rows.tolerance == 0.01)


def test_sprung_mass_numbers(suite):
    rows = suite[suite.group == "sprung-mass"].set_index("case")
    assert rel_err(rows.loc["sprung-mass peak midspan deflection", "computed"], 2.408) < 0.02
    assert rel_err(rows.loc["sprung-mass peak acceleration of the mass", "computed"], 0.148) < 0.02
    assert rel_err(rows.loc["sprung-mass moving-force peak midspan deflection", "computed"], 2.397) < 0.01
    # the sprung mass loads the beam a little more than the constant force (DAF 1.091 vs 1.087)
    assert (
        rows.loc["sprung-mass peak midspan deflection", "computed"]
        > rows.loc["sprung-mass moving-force peak midspan deflection", "computed"]
    )


def test_frequency_cases_cover_the_closed_forms(suite):
    rows = suite[suite.group == "frequencies"]
    for prefix in ("simple span", "two-span", "cantilever", "torsion shaft"):
        sel = rows[rows.case.str.startswith(prefix)]
        assert len(sel) >= 2 and np.all(sel.error < 5e-3), prefix


# ------------------------------------------------------------------------------------------- references
@pytest.mark.parametrize("alpha,table", list(FRYBA_TABLE.items()))
def test_fryba_series_reproduces_table(alpha, table):
    assert abs(fryba_daf(alpha) - table) < 1e-3


def test_fryba_series_limits():
    assert abs(fryba_daf(1e-3) - 1.0) < 2e-3  # quasi-static crossing: the static deflection
    assert abs(fryba_daf(0.615) - 1.732) < 1e-3  # verification.md: the maximum, near alpha = 0.615
    assert abs(fryba_daf(0.1163) - 1.0865) < 1e-3  # 100 km/h on the Biggs beam
    with pytest.raises(VbiInputError):
        fryba_daf(1.0)  # resonance of the series
    with pytest.raises(VbiInputError):
        fryba_daf(-0.2)


# ------------------------------------------------------------------------------------------- public API
def test_moving_force_response_api_and_static_shape():
    modal = biggs_modal()
    P, alpha = 1e5, 0.3
    r = moving_force_response(modal, P, alpha * critical_speed(), n_steps=2048)
    assert r.t.shape == (2049,) and r.deflection.shape == (2049, 3) and r.q.shape == (2049, modal.n_modes)
    np.testing.assert_allclose(np.asarray(r.deflection[:, 1]), np.asarray(r.midspan), rtol=0, atol=1e-15)
    assert float(r.t[-1]) == pytest.approx(BIGGS["length"] / (alpha * critical_speed()), rel=1e-12)
    assert rel_err(float(r.peak_midspan) / STATIC(P), fryba_daf(alpha)) < 1e-2
    assert np.all(np.isfinite(np.asarray(r.deflection)))
    # dt instead of n_steps: the step is T / ceil(T / dt)
    r2 = moving_force_response(modal, P, alpha * critical_speed(), dt=float(r.t[-1]) / 2048)
    assert r2.t.shape == (2049,)
    np.testing.assert_allclose(np.asarray(r2.midspan), np.asarray(r.midspan), rtol=1e-12, atol=1e-18)


def test_soft_sprung_mass_tends_to_the_moving_force():
    # a very soft suspension (0.07 Hz) barely changes the wheel load: the beam sees M g moving
    modal = biggs_modal()
    v = VEHICLE
    soft = sprung_mass_response(modal, v["mass"], 1e3, 0.0, v["speed"], n_steps=2000)
    assert rel_err(float(soft.peak_midspan), 2.397e-3) < 1e-3
    assert float(soft.peak_acceleration) < 1e-3  # m/s^2
    np.testing.assert_allclose(np.asarray(soft.contact_force[1:-1]), v["mass"] * SPRUNG_MASS_CASE_GRAVITY, rtol=1e-4)


def test_bad_input_raises_before_compute():
    modal = biggs_modal()
    with pytest.raises(VbiInputError):
        moving_force_response(modal, 1.0, -3.0, dt=1e-3)
    with pytest.raises(VbiInputError):
        moving_force_response(modal, 1.0, 10.0)  # neither dt nor n_steps
    with pytest.raises(VbiInputError):
        moving_force_response(modal, 1.0, 10.0, dt=1e-3, n_steps=10)  # both
    with pytest.raises(VbiInputError):
        moving_force_response("not a bridge", 1.0, 10.0, dt=1e-3)
    with pytest.raises(VbiInputError):
        sprung_mass_response(modal, 0.0, 1e6, 0.0, 20.0, dt=1e-3)
    with pytest.raises(VbiInputError):
        run_verification(["no-such-case"])
    with pytest.raises(VbiInputError):
        register_case("moving-force", lambda: [])  # already registered
    with pytest.raises(VbiInputError):
        moving_force_case([0.33])  # no table value: use the series


def test_check_record_semantics():
    r = check("x", 1.01, 1.0, 0.02)
    assert r.passed and r.relative and r.error == pytest.approx(0.01)
    r = check("y", 3e-4, 0.0, 1e-4, relative=False)
    assert not r.passed and r.error == pytest.approx(3e-4)
    assert not check("z", float("nan"), 1.0, 1.0).passed


# ------------------------------------------------------------------------------------------- the verb
def test_verb_single_alpha_json(capsys):
    rc = main(["verify", "moving-force", "--alpha", "0.615", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert isinstance(out, list) and len(out) == 1
    assert set(out[0]) == {"case", "computed", "reference", "tolerance", "passed"}
    assert out[0]["reference"] == pytest.approx(fryba_daf(0.615), abs=1e-12)
    assert abs(out[0]["computed"] - 1.732) < 1e-2 and out[0]["passed"] is True


def test_verb_text_output(suite, capsys):
    rc = main(["verify", "fryba-series", "large-radius"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "computed" in text and "reference" in text and "tolerance" in text
    assert "9 of 9 checks passed" in text


def test_verb_failing_case_gives_nonzero_exit(suite, capsys):
    # the moving-force case with an impossible tolerance, registered through the public hook
    register_case("impossible-moving-force", functools.partial(moving_force_case, tolerance=1e-12))
    try:
        rc = main(["verify", "impossible-moving-force", "--json"])
        out = json.loads(capsys.readouterr().out)
    finally:
        unregister_case("impossible-moving-force")
    assert rc == 1
    assert len(out) == len(FRYBA_TABLE) and not any(o["passed"] for o in out)
    assert all(math.isfinite(o["computed"]) for o in out)
    rc = main(["verify", "impossible-moving-force"])
    assert rc == 2  # unregistered again: unknown case
    rc = main(["verify", "sprung-mass", "--alpha", "0.3"])
    assert rc == 2  # --alpha belongs to moving-force


# ------------------------------------------------------------------------------------------- the coupled solver
# against the dynamic references of tests/test_verify_coupled_dynamic.py; the runs are those of the suite above
# (`coupled_dynamic_run` computes each once per process)
def _rows(name):
    rows = run_case(name)
    for r in rows:
        print(
            f"{r.case}: computed {r.computed:.6g} reference {r.reference:.6g} error {r.error:.3g} "
            f"tolerance {r.tolerance:g}"
        )
    return rows


def test_coupled_solver_light_vehicle_follows_frybas_series():
    """A light, stiffly suspended vehicle at alpha = 0.3: the midspan deflection history of the coupled run
    equals Fryba's series summed over the four axle loads to 2 % of the peak (measured 0.3 %: the vehicle's
    0.2 % of the span's mass shifts the span's frequency that little), the peak to 2 %, status ok."""
    assert "coupled-fryba" in registered_cases()
    rows = _rows("coupled-fryba")
    assert len(rows) == 3 and all(r.passed for r in rows)
    r = cd.coupled_dynamic_run("light")
    assert r["mass_ratio"] < 0.005 and np.max(r["midspan"]) > 0.0
    # the axle loads hardly change: the vehicle acts as four moving forces
    np.testing.assert_allclose(r["axle_loads"], r["axle_load"], rtol=5e-3)


def test_coupled_solver_heavy_vehicle_against_planar_model():
    """The CRH380A-type vehicle, 20 % of the span's mass, at alpha = 0.2: the moving-force series misses
    the interaction by more than its 2 % tolerance, while the independent planar vehicle-bridge model
    agrees with the coupled run (midspan 1 %, car-body acceleration 2 %, axle loads 1 % of the static)."""
    rows = _rows("coupled-vehicle-mass")
    assert len(rows) == 4 and all(r.passed for r in rows)
    r = cd.coupled_dynamic_run("heavy")
    dev_run = cd._history_error(r["midspan"], r["fryba"])
    dev_ref = cd._history_error(r["planar_midspan"], r["fryba"])
    print(f"moving-force series off by {dev_run:.4f} (coupled) / {dev_ref:.4f} (planar)")
    assert dev_run > 0.025 and dev_ref > 0.025  # the vehicle's mass matters here
    assert dev_run == pytest.approx(dev_ref, rel=0.1)  # and both see the same effect
    # the loads vary: a test that could see a wrong suspension or a wrong unsprung mass
    assert np.ptp(r["planar_axle_loads"]) > 0.02 * r["axle_load"] and np.max(np.abs(r["planar_car_acc"])) > 0.02


def test_coupled_dynamic_cases_in_the_verify_verb(capsys):
    rc = main(["verify", "coupled-fryba", "coupled-vehicle-mass", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(out) == 7 and all(o["passed"] for o in out)
