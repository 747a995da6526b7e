"""Dynamics: energy conservation, hunting stability (eigenvalues and simulations), jit/vmap, simulation
on the embankment with irregularities."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.track import Track, sample_irregularity
from vbi_jax.vehicle import (
    N_DOF,
    Train,
    kinetic_energy,
    max_growth_rate,
    potential_energy,
    simulate_embankment,
    steady_state,
    vehicle_mass_matrix,
    vehicle_parameters,
    wheel_arc_lengths,
)
from vbi_jax.vehicle import _embankment

steady = _embankment._steady_jit  # the integrator's own compiled steady state

P = vehicle_parameters("crh380a")
DUR, DT, SAVE = 1.0, 1e-3, 2  # one compiled integrator shape for all simulations here
ZERO_IRR = sample_irregularity(0, spectrum="low", n_terms=256, scale=0.0)  # same structure, no irregularity


def _sim(train, track, **kw):
    return simulate_embankment(train, track, duration=DUR, dt=DT, save_every=SAVE, **kw)


def test_energy_conserved_without_damping_and_creep():
    """Straight smooth track, all dampers, creep and flange removed (mu = 1e-9: creep forces below 1e-4 N;
    flange stiffness 1e-3 N/m): the
    relative energy 1/2 q'^T M q' + V_suspension + V_gravity is conserved (the constraint forces do no
    work), including the wheelsets' gyroscopic coupling."""
    c = dataclasses.replace(P.contact, mu=1e-9, flange_stiffness=1e-3)
    p = eqx.tree_at(
        lambda x: (x.primary_damping, x.secondary_damping, x.yaw_damper_damping, x.traction_damping_ratio, x.contact),
        P,
        (jnp.zeros(3), jnp.zeros(3), jnp.asarray(0.0), jnp.asarray(0.0), c),
    )
    track = Track.straight(irregularity=ZERO_IRR)
    v = 50.0
    q0, _ = steady(p, track, v)
    qd0 = jnp.zeros(N_DOF).at[1].set(0.015).at[3].set(0.003).at[7].set(-0.01).at[19].set(0.002).at[26].set(0.02)
    y0 = jnp.concatenate([q0, qd0])[None, :]
    h = _sim(Train.make(p, n_vehicles=1, speed=v), track, initial_state=y0, irregularity_ramp=0.0)
    q, qd = jnp.asarray(h["q"][:, 0]), jnp.asarray(h["qdot"][:, 0])
    energy = jax.jit(
        jax.vmap(lambda a, b: 0.5 * b @ vehicle_mass_matrix(p, track, a) @ b + potential_energy(p, track, a))
    )(q, qd)
    e = np.asarray(energy - energy[0])
    e_kin0 = float(0.5 * qd[0] @ vehicle_mass_matrix(p, track, q[0]) @ qd[0])
    print(f"energy drift {np.abs(e).max():.3e} J of kinetic {e_kin0:.1f} J")
    assert e_kin0 > 2.0  # J, a real test
    assert np.abs(e).max() < 1e-5 * e_kin0
    assert h["peaks"]["max_gap"] < 1e-7
    # the wheelset spin makes the kinetic energy with absolute velocities V-dependent but not the relative one
    assert float(kinetic_energy(p, track, q0, jnp.zeros(N_DOF), v)) > 0.5 * float(p.total_mass) * v * v


@pytest.mark.slow
def test_hunting_critical_speed_eigenvalues_and_simulations():
    track = Track.straight(irregularity=ZERO_IRR)
    lo, hi = 100.0, 150.0  # bracketing scan done at set-up: stable at 100 m/s, unstable at 150 m/s
    r_lo, r_hi = max_growth_rate(P, track, lo), max_growth_rate(P, track, hi)
    assert r_lo < 1e-6 < r_hi
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max_growth_rate(P, track, mid) < 1e-6 else (lo, mid)
    vc = 0.5 * (lo + hi)
    print(f"critical hunting speed {vc:.1f} m/s = {vc * 3.6:.0f} km/h")
    assert 100.0 < vc < 150.0
    # confirm with two simulations started from the unstable eigenvector at 1.35 v_c (1 mm amplitude)
    from vbi_jax.vehicle._train import _jit_jac

    v_hi = 1.35 * vc
    w, vecs = np.linalg.eig(np.asarray(_jit_jac(P, track, jnp.asarray(v_hi))))
    k = int(np.argmax(w.real))
    vec = vecs[:, k].real
    lat = np.array([1, 7, 13, 19, 24, 29, 34])  # lateral DOFs
    dof = lat[np.argmax(np.abs(vec[lat]))]
    vec = vec * (1e-3 / abs(vec[dof]))
    res = {}
    for v in (0.75 * vc, v_hi):
        q0, _ = steady(P, track, v)
        y0 = (jnp.concatenate([q0, jnp.zeros(N_DOF)]) + jnp.asarray(vec))[None, :]
        h = _sim(Train.make(P, n_vehicles=1, speed=v), track, initial_state=y0, irregularity_ramp=0.0)
        y, t = h["q"][:, 0, dof], h["t"]
        win = lambda a, b: np.abs(y[(t >= a) & (t < b)]).max()
        res[v] = (win(0.0, 0.4), win(0.6, 1.0))
    print("eigenvalue", w[k], "amplitudes below/above", res)
    a0, a1 = res[0.75 * vc]
    assert a1 < 0.8 * a0  # decays below the critical speed
    a0, a1 = res[v_hi]
    assert a1 > 1.2 * a0  # grows above it, at the eigenvalue's rate
    assert np.log(a1 / a0) / 0.6 == pytest.approx(w[k].real, rel=0.3)


def test_embankment_simulation_with_irregularities_jit_once_and_vmap():
    irr = sample_irregularity(3, spectrum="low", n_terms=256)
    track = Track.curve(750.0, 0.105, irregularity=irr)
    train = Train.make(P, n_vehicles=2, spacing=25.0, speed=120 / 3.6)
    n0 = _embankment.TRACE_COUNT[0]
    h = _sim(train, track)
    n1 = _embankment.TRACE_COUNT[0]
    # other values (speed, irregularity sample, curvature, cant): no new trace
    track2 = Track.curve(900.0, 0.08, irregularity=sample_irregularity(4, spectrum="low", n_terms=256, scale=2.0))
    h2 = _sim(train, track2, speed=30.0)
    assert _embankment.TRACE_COUNT[0] == n1 == n0 + 1
    pk = h["peaks"]
    assert h["P"].shape == (len(h["t"]), 2, 8) and h["q"].shape == (len(h["t"]), 2, N_DOF)
    assert pk["max_gap"] < 1e-6 and not pk["loss_of_contact"]
    # wheel loads stay near the quasi-static loads, the vertical equilibrium holds on average
    W = float(P.total_mass) * 9.81
    assert abs(h["P"].sum(axis=2).mean() / (W * np.cos(0.105)) - 1.0) < 0.02
    assert 0.05 < pk["offload_factor"] < 0.6 and 0.0 < pk["derailment_factor"] < 0.8
    # the two vehicles see the irregularity 25 m apart: different responses
    assert np.abs(h["P"][:, 0] - h["P"][:, 1]).max() > 100.0
    s = np.asarray(wheel_arc_lengths(train, 0.0))
    assert s[0, 0] == pytest.approx(0.0) and s[1, 0] == pytest.approx(-25.0) and s[0, 7] == pytest.approx(-20.0)
    assert np.isfinite(h2["P"]).all()


def test_steady_state_vmaps_over_scenarios():
    track = Track.curve(750.0, 0.105)
    speeds = jnp.array([20.0, 27.8, 33.3])
    q, cf = jax.jit(jax.vmap(lambda v: steady_state(P, track, v)))(speeds)
    assert q.shape == (3, N_DOF) and cf.normal.shape == (3, 8)
    q1, cf1 = steady(P, track, speeds[2])
    np.testing.assert_allclose(np.asarray(cf.normal[2]), np.asarray(cf1.normal), rtol=1e-9)
    # outer (right) wheels gain load with speed
    assert np.all(np.diff(np.asarray(cf.normal[:, 1::2]).mean(axis=1)) > 0)


def test_embankment_summary_numbers():
    out = _embankment.embankment_summary(duration=DUR, dt=DT, hunting=False)
    print(out)
    assert out["vehicle_mass_kg"] == pytest.approx(56062.5)
    assert out["static_wheel_load_kN"] == pytest.approx(56062.5 * 9.81 / 8 / 1e3, rel=1e-9)
    assert out["balance_speed_kmh"] == pytest.approx(100.25, abs=0.01)
    assert out["max_net_lateral_track_force_at_balance_speed_kN"] < 0.3
    assert out["max_net_lateral_track_force_kN"] == pytest.approx(0.5 * 56062.5 * 0.4448 / 1e3, rel=0.02)
    assert 0.0 < out["peak_derailment_factor"] < 0.8 and 0.0 < out["peak_offload_factor"] < 0.6
