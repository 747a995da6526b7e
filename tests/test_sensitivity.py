"""Sensitivity gradients on a small model (1 vehicle, modes up to 8 Hz, 6 m deck elements) under a synthetic
earthquake: forward mode against central differences on the same function, reverse mode against forward
mode (opt-in here, VBI_SLOW_TESTS=1: its compilation takes minutes; `test_sensitivity_reverse.py` runs it on a
tiny 0.3 s run), the
KS aggregates within their bound and their peaks equal to the production path's, the speed grid fixed in
position, creep-saturation derivatives at beta = 0 and 3, the smoothed exceedance probability's
gradient against a closed form, and the verb."""

import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

from vbi_jax.cli import main
from vbi_jax.contact import ContactParameters, creep_forces, kalker_from_load
from vbi_jax.coupled import simulate
from vbi_jax.sensitivity import (
    EXAMPLE_SENSITIVITY_CONFIG,
    MEASURES,
    apply_parameters,
    default_n_steps,
    end_position,
    load_sensitivity_config,
    run_sensitivity,
    sensitivities,
    smoothed_exceedance,
    window_start,
)

PARAMS = ["speed_kmh", "bridge_damping_scale", "primary_damping_scale", "secondary_damping_scale"]


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    d = tmp_path_factory.mktemp("sens")
    cfg = EXAMPLE_SENSITIVITY_CONFIG.replace("pga_g = 0.1", "pga_g = 0.15")
    (d / "sensitivity.toml").write_text(cfg)
    return d / "sensitivity.toml"


@pytest.fixture(scope="module")
def forward(example):
    cfg = load_sensitivity_config(example)
    cfg = dataclasses.replace(cfg, sensitivity=dataclasses.replace(cfg.sensitivity, parameters=tuple(PARAMS)))
    return run_sensitivity(cfg, check_fd=True)


def _system_and_motion(example):
    import pandas as pd

    from vbi_jax.scenario import scenario_inputs, scenario_setup, scenario_table

    cfg = load_sensitivity_config(example)
    row = scenario_table(pd.DataFrame([cfg.scenario])).iloc[0]
    sc = scenario_inputs(row, scenario_setup(cfg.model, cfg.ground, cfg.base_dir))
    return sc.system, sc.motion


def test_forward_gradients_match_central_differences(forward):
    df = forward
    assert (df["status"] == 0).all()
    assert np.all(np.isfinite(df["gradient"]))
    # relative error below 1e-4 wherever the measure is sensitive to the parameter (a relative change of the
    # parameter moves the measure by more than 1e-3 of itself); elsewhere the difference is at round-off
    sens = np.abs(df["gradient"] * df["parameter_value"] / df["value"])
    strong = sens > 1e-3
    assert strong.sum() >= 16
    assert df.loc[strong, "relative_error"].max() < 1e-4, df.loc[strong].sort_values("relative_error").tail()
    weak = ~strong
    gap = np.abs(df["gradient"] - df["finite_difference"]) * df["parameter_value"] / df["value"]
    assert gap[weak].max() < 1e-7
    # the physics has the expected signs: more bridge damping, smaller deck response
    g = df.set_index(["measure", "parameter"])["gradient"]
    assert g["midspan_radial", "bridge_damping_scale"] < 0 and g["midspan_vertical", "bridge_damping_scale"] < 0


@pytest.mark.skipif(
    os.environ.get("VBI_SLOW_TESTS") != "1",
    reason="reverse mode compiles for about 2 minutes; VBI_SLOW_TESTS=1 runs it (the paper-case study checks it too)",
)
def test_reverse_mode_equals_forward_mode(example, forward):
    system, motion = _system_and_motion(example)
    df = sensitivities(system, motion, {"speed_kmh": None, "secondary_damping_scale": None}, mode="reverse")
    assert df.attrs["mode"] == "reverse"
    f = forward.set_index(["measure", "parameter"])["gradient"]
    for _, r in df.iterrows():
        np.testing.assert_allclose(r["gradient"], f[r["measure"], r["parameter"]], rtol=1e-8, atol=1e-14)


def test_ks_within_bound_and_peaks_equal_the_production_path(example, forward):
    df = forward.drop_duplicates("measure").set_index("measure")
    gap = df["value"] - df["peak"]
    assert np.all(gap >= 0.0) and np.all(gap <= df["bound"])
    # the same run through `simulate` (same step, same cubic record interpolant) gives the same peaks (without
    # the EN 14363-style evaluation, which the peaks do not depend on: a smaller program to compile)
    system, motion = _system_and_motion(example)
    res = simulate(system, motion.smooth(), dt=forward.attrs["dt"], en14363_evaluation=None)
    pk = res.peaks
    prod = {
        "derailment": float(pk.derailment.max()),
        "offload": float(pk.offload.max()),
        "car_acc_vertical": float(pk.car_acc_vertical.max()),
        "car_acc_lateral": float(pk.car_acc_lateral.max()),
        "midspan_radial": max(abs(float(pk.midspan_radial_max)), abs(float(pk.midspan_radial_min))),
        "midspan_vertical": max(abs(float(pk.midspan_vertical_max)), abs(float(pk.midspan_vertical_min))),
    }
    for m in MEASURES:
        np.testing.assert_allclose(df.loc[m, "peak"], prod[m], rtol=1e-9, err_msg=m)
    # a flanging case (120 km/h on the R = 750 m deck): the gradients above hold through the flange contact
    # with its default smoothing; the leading wheelset runs more than 1 mm into the flange
    from vbi_jax.contact import flange_force
    from vbi_jax.vehicle import dofs

    cp = system.train.vehicle.contact
    y_lead = float(res.final_state.qv[0, dofs.wheelset_dof(0, "y")])
    assert abs(y_lead) > float(cp.flange_clearance) + 1e-3
    assert abs(float(flange_force(y_lead, cp.flange_clearance, cp.flange_stiffness, cp.flange_smoothing))) > 15e3


def test_speed_changes_the_step_not_the_grid(example):
    system, _ = _system_and_motion(example)
    n = default_n_steps(system)
    fast = apply_parameters(system, ("speed_kmh",), jnp.array([150.0]))
    assert window_start(system, n) == window_start(fast, n)
    np.testing.assert_allclose(end_position(system), end_position(fast), rtol=1e-12)
    dt = lambda s: (float(s.passage_time()) - float(s.start_time())) / n  # noqa: E731
    np.testing.assert_allclose(dt(fast) / dt(system), 120.0 / 150.0, rtol=1e-12)


def test_creep_saturation_derivatives_at_beta_0_and_3():
    K = kalker_from_load(70e3, ContactParameters())
    jac = jax.jit(jax.jacfwd(lambda xi: creep_forces(xi, 70e3, K, 0.3)))
    # beta = 0: the linear Kalker matrix exactly (the saturation factor is 1 with zero slope... of |F|)
    J0 = np.asarray(jac(jnp.zeros(3)))
    lin = -np.array([[K.f11, 0.0, 0.0], [0.0, K.f22, K.f23], [0.0, -K.f23, K.f33]])
    assert np.all(np.isfinite(J0))
    np.testing.assert_allclose(J0, lin, rtol=1e-9, atol=1e-9 * float(K.f33))
    # beta = 3 (pure longitudinal creepage at the junction of the two branches): the derivative from either
    # side and central differences agree, and vanish (the force has reached mu N with zero slope)
    xi3 = 3.0 * 0.3 * 70e3 / float(K.f11)
    f = lambda x: float(creep_forces(jnp.array([x, 0.0, 0.0]), 70e3, K, 0.3)[0])  # noqa: E731
    h = 1e-6 * xi3
    fd = (f(xi3 + h) - f(xi3 - h)) / (2 * h)
    for x in (xi3 * (1 - 1e-9), xi3, xi3 * (1 + 1e-9)):
        d = float(jac(jnp.array([x, 0.0, 0.0]))[0, 0])
        assert np.isfinite(d) and abs(d - fd) < 1e-6 * float(K.f11)
    assert abs(fd) < 1e-6 * float(K.f11)


def test_smoothed_exceedance_gradient_against_the_normal_closed_form():
    # x_i = mu + sigma z_i + theta: P(x > L) = 1 - Phi((L - theta - mu) / sigma), dP/dtheta = phi(.) / sigma
    rng = np.random.default_rng(0)
    z = rng.standard_normal(200_000)
    mu, sigma, L, theta = 0.5, 0.1, 0.62, 0.0
    x = mu + sigma * z + theta
    p, g = smoothed_exceedance(x, L, 0.004, np.ones((x.size, 1)))
    u = (L - theta - mu) / sigma
    assert abs(float(p) - norm.sf(u)) < 5e-3
    assert abs(float(g[0]) - norm.pdf(u) / sigma) / (norm.pdf(u) / sigma) < 0.03
    # and it is the exact derivative of the smoothed estimate
    auto = jax.grad(lambda t: smoothed_exceedance(x + t, L, 0.004))(0.0)
    np.testing.assert_allclose(float(g[0]), float(auto), rtol=1e-10)


def test_verb_json_and_example(example, capsys, forward):
    assert main(["sensitivity", "--example"]) == 0
    assert "[sensitivity]" in capsys.readouterr().out
    assert main(["sensitivity", str(example), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["parameter"] for r in rows} == {
        "speed_kmh",
        "bridge_damping_scale",
        "primary_damping_scale",
        "secondary_damping_scale",
    }
    assert set(rows[0]) == {"measure", "parameter", "value", "gradient", "finite_difference"}
    f = forward.set_index(["measure", "parameter"])["gradient"]
    for r in rows:
        np.testing.assert_allclose(r["gradient"], f[r["measure"], r["parameter"]], rtol=1e-10)
        assert r["finite_difference"] is None


def test_bad_parameter_is_rejected_before_compute(example, tmp_path):
    from vbi_jax import VbiInputError

    bad = tmp_path / "bad.toml"
    bad.write_text(example.read_text().replace('"speed_kmh", ', '"speed_kmph", '))
    with pytest.raises(VbiInputError, match="speed_kmph"):
        run_sensitivity(load_sensitivity_config(bad))
