"""The conventional (bridge-only) seismic analysis: modal path against a direct integration of the full FE
system, against a closed-form SDOF, and the EC8 traffic mass."""

import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.bridge import (
    assemble_bridge,
    bridge_seismic_response,
    direct_seismic_response,
    modal_reduction,
    traffic_mass_model,
    REFERENCE_TRAFFIC_MASS_PER_LENGTH,
)
from vbi_jax.ground import GroundMotion

from helpers import SMALL_BRIDGE, small_bridge_motion


T_END = 3.0


@pytest.fixture(scope="module")
def coarse():
    model = assemble_bridge(SMALL_BRIDGE)
    motion = small_bridge_motion(seed=3, duration=6.0, dt=0.005)
    return model, motion


@pytest.fixture(scope="module")
def direct(coarse):
    model, motion = coarse
    return direct_seismic_response(model, motion, t_end=T_END, dt=0.005)


@pytest.fixture(scope="module")
def modal30(coarse):
    return modal_reduction(coarse[0], f_max=30.0)


def test_modal_with_all_modes_equals_direct_integration(coarse, direct):
    # Rayleigh damping is classical, so all modes reproduce the full system exactly (same integrator)
    model, motion = coarse
    modal = modal_reduction(model, n_modes=model.n_dofs)
    rm = bridge_seismic_response(modal, motion, t_end=T_END, dt=0.005)
    rd = direct
    assert rm.successful and rd.successful
    for key in ("vertical_m", "radial_m"):
        a, b = rm.midspan[key].to_numpy(), rd.midspan[key].to_numpy()
        assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(b))


def test_truncated_modal_model_converges_to_direct_integration(coarse, direct, modal30):
    model, motion = coarse
    rd = direct
    errs = []
    for modal in (modal_reduction(model, f_max=10.0), modal30):
        rm = bridge_seismic_response(modal, motion, t_end=T_END, dt=0.005)
        errs.append(
            max(
                np.max(np.abs(rm.midspan[k] - rd.midspan[k])) / np.max(np.abs(rd.midspan[k]))
                for k in ("vertical_m", "radial_m")
            )
        )
    assert errs[1] < errs[0]
    assert errs[1] < 0.02, errs  # modes up to 30 Hz: within 2 % of the full system


def test_single_mode_under_harmonic_ground_motion_matches_closed_form(coarse):
    # one mode, a long harmonic ground acceleration at that mode's frequency: steady amplitude
    # |q| = Gamma a0 / (2 zeta omega^2) (resonance of a damped SDOF)
    model, _ = coarse
    modal = modal_reduction(model, n_modes=1)
    w, z = float(modal.omega[0]), float(modal.zeta[0])
    dt = 0.002
    t = np.arange(0.0, 60.0, dt)
    a0 = 0.1
    acc = np.zeros((3, t.size))
    acc[1] = a0 * np.sin(w * t)  # lateral (Y): the first mode is radial
    motion = GroundMotion(jnp.asarray(acc), dt)
    r = bridge_seismic_response(modal, motion, t_end=59.0, dt=dt, save_dt=dt)
    gamma = float(modal.participation[0, 1])
    q_ss = abs(gamma) * a0 / (2 * z * w**2)
    phi_mid = abs(float(r.midspan["radial_m"].abs().max()))  # includes the mode-shape value at midspan
    from vbi_jax.bridge import deck_point_modes

    shape = abs(float(deck_point_modes(modal, 0.5 * float(modal.length))[0, 1]))
    late = r.midspan["radial_m"].to_numpy()[t[: r.time.size] > 45.0]
    assert abs(np.max(np.abs(late)) / (q_ss * shape) - 1.0) < 0.01
    assert phi_mid >= np.max(np.abs(late))


def test_adaptive_reference_solver_agrees_with_generalized_alpha(coarse):
    model, motion = coarse
    modal = modal_reduction(model, f_max=8.0)
    ra = bridge_seismic_response(modal, motion, t_end=1.5, dt=0.0025)
    rk = bridge_seismic_response(modal, motion, t_end=1.5, dt=0.001, solver="kvaerno5", rtol=1e-7, atol=1e-10)
    for key in ("vertical_m", "radial_m"):
        a, b = ra.midspan[key].to_numpy(), rk.midspan[key].to_numpy()
        assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 0.01


def test_traffic_mass_adds_exactly_and_lengthens_periods(coarse):
    model, _ = coarse
    loaded = traffic_mass_model(model)
    # the line mass follows the straight chord elements, so the reference length is the chords' sum
    xyz = model.node_xyz[model.deck_nodes]
    chords = np.sum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))
    added = 0.3 * REFERENCE_TRAFFIC_MASS_PER_LENGTH * chords
    dm = loaded.total_mass(include_restrained=True) - model.total_mass(include_restrained=True)
    np.testing.assert_allclose(dm, added, rtol=1e-10)
    w0, phi = model.eigen(n_modes=3)
    w1, _ = loaded.eigen(n_modes=3)
    assert np.all(w1 < w0)
    # first-order perturbation of well-separated modes: omega^2 / (1 + phi^T dM phi), phi mass-normalised
    delta = np.einsum("im,ij,jm->m", phi, loaded.M - model.M, phi)
    np.testing.assert_allclose(w1, w0 / np.sqrt(1 + delta), rtol=2e-3)
    # Rayleigh: the old first mode bounds the new first frequency from above
    assert w1[0] <= w0[0] / np.sqrt(1 + delta[0]) * (1 + 1e-12)


def test_deformed_shape_and_spectra(coarse, modal30):
    model, motion = coarse
    r = bridge_seismic_response(modal30, motion, t_end=T_END)
    shape = r.deck_displacement(2.0)
    assert shape["s_m"].iloc[0] == 0.0 and abs(shape["s_m"].iloc[-1] - model.length) < 1e-9
    # abutments restrain vertical and radial translation
    assert abs(shape["vertical_m"].iloc[0]) < 1e-12 and abs(shape["radial_m"].iloc[-1]) < 1e-12
    mid = shape.iloc[(shape["s_m"] - model.length / 2).abs().argmin()]
    t_idx = np.argmin(np.abs(r.time - 2.0))
    assert abs(mid["radial_m"] - r.midspan["radial_m"].iloc[t_idx]) < 1e-12
    spec = r.fourier()
    assert {"frequency_hz", "vertical", "radial"} <= set(spec.columns)


def test_bad_inputs_are_named(coarse):
    model, motion = coarse
    modal = modal_reduction(model, n_modes=2)
    with pytest.raises(vbi_jax.VbiInputError, match="solver"):
        bridge_seismic_response(modal, motion, solver="rk99")
    with pytest.raises(vbi_jax.VbiInputError, match="dt"):
        bridge_seismic_response(modal, motion, dt=-1.0)
    with pytest.raises(vbi_jax.VbiInputError, match="motion"):
        bridge_seismic_response(modal, np.zeros((3, 10)))
