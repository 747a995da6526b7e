"""Dynamics: energy conservation, hunting stability (eigenvalues and simulations), jit/vmap, simulation
on the embankment with irregularities."""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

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
from vbi_jax.vehicle import dofs

steady = _embankment._steady_jit  # the integrator's own compiled steady state

P = vehicle_parameters("crh380a")
DUR, DT, SAVE = 1.0, 1e-3, 2  # one compiled integrator shape for all simulations here
ZERO_IRR = sample_irregularity(0, spectrum="low", n_terms=256, scale=0.0)  # same structure, no irregularity


def _sim(train, track, **kw):
    kw.setdefault("heading_reference_s", 0.0)  # no ground motion here: the heading orients nothing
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
    """The whole vehicle's linear critical speed (bisection on the largest real part of the eigenvalues),
    then two simulations started on the least stable eigenvector (0.1 mm, linear range): below v_c the
    motion decays; above it the modal amplitude of that eigenvector (the state projected on its left
    eigenvector, a smooth exponential in the linear range) grows at the eigenvalue's real part, to 5 %."""
    track = Track.straight(irregularity=ZERO_IRR)
    lo, hi = 100.0, 150.0  # stable at 100 m/s, unstable at 150 m/s (regression of the reference vehicle)
    r_lo, r_hi = max_growth_rate(P, track, lo), max_growth_rate(P, track, hi)
    assert r_lo < 1e-6 < r_hi
    while hi - lo > 1.0:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max_growth_rate(P, track, mid) < 1e-6 else (lo, mid)
    vc = 0.5 * (lo + hi)
    print(f"critical hunting speed {vc:.1f} m/s = {vc * 3.6:.0f} km/h")
    from vbi_jax.vehicle._train import _jit_jac

    v_hi = 1.35 * vc
    A = np.asarray(_jit_jac(P, track, jnp.asarray(v_hi)))
    w, left, right = scipy.linalg.eig(A, left=True, right=True)
    k = int(np.argmax(w.real))
    lat = np.array(
        [dofs.car_body_dof("y"), dofs.bogie_dof(0, "y"), dofs.bogie_dof(1, "y")]
        + [dofs.wheelset_dof(i, "y") for i in range(4)]
    )
    dof = lat[np.argmax(np.abs(right[lat, k]))]
    vec = right[:, k] * (1e-4 / abs(right[dof, k]))  # 0.1 mm on the largest lateral DOF: linear range
    res = {}
    for v in (0.75 * vc, v_hi):
        q0, _ = steady(P, track, v)
        y_ss = jnp.concatenate([q0, jnp.zeros(N_DOF)])
        h = _sim(
            Train.make(P, n_vehicles=1, speed=v),
            track,
            initial_state=(y_ss + jnp.asarray(vec.real))[None, :],
            irregularity_ramp=0.0,
        )
        y, t = h["q"][:, 0, dof], h["t"]
        win = lambda a, b: np.abs(y[(t >= a) & (t < b)]).max()  # noqa: E731
        res[v] = (win(0.0, 0.4), win(0.6, 1.0))
        if v == v_hi:
            dy = np.concatenate([h["q"][:, 0], h["qdot"][:, 0]], axis=1) - np.asarray(y_ss)[None, :]
            eta = dy @ left[:, k].conj() / (left[:, k].conj() @ right[:, k])  # modal amplitude of mode k
            fit = (t >= 0.1) & (t <= 1.0)
            slope = np.polyfit(t[fit], np.log(np.abs(eta[fit])), 1)[0]
    print("eigenvalue", w[k], "fitted growth", slope, "amplitudes below/above", res)
    a0, a1 = res[0.75 * vc]
    assert a1 < 0.8 * a0  # decays below the critical speed
    a0, a1 = res[v_hi]
    assert a1 > 1.2 * a0  # grows above it
    assert slope == pytest.approx(w[k].real, rel=0.05)  # at the eigenvalue's rate


# ------------------------------------------------------------------ a wheelset on a rigid frame: hunting


def wheelset_on_rigid_frame(
    V, *, m, inertia, kx, ky, kz, cx, cy, cz, bp, b, r0, lam, f11, f22, f23, f33, axle_load, gravitational=True
):
    """State matrix of (y, psi, y', psi') of a wheelset elastically restrained to a rigid frame moving at V
    (m/s) on straight track: an eigen-analysis written from the textbook equations (Wickens; Knothe and
    Boehm), independent of the vehicle model's code.

    Conical wheels (conicity `lam`, radius `r0`) on knife-edge rails at +-`b`: the contact condition of both
    wheels, z + s b phi - s lam (y + r0 phi) = 0, gives z = 0 and the roll phi = kappa y,
    kappa = lam / (b - lam r0), so (y, psi) are the coordinates. Per wheel s = +-1 (left, right): rolling radius
    r = r0 + s lam (y + r0 phi), creepages xi_x = (V - r V / r0 - s b psi') / V, xi_y = (y' + r phi') / V - psi,
    xi_spin = (psi' - s lam V / r0) / V; Kalker's linear law F_x = -f11 xi_x, F_y = -f22 xi_y - f23 xi_spin,
    M_z = f23 xi_y - f33 xi_spin at the contact point (0, s b, -r): generalised forces F_y on y, r F_y on
    phi, -s b F_x + M_z on psi. Primary springs and dampers per axle box at +-`bp` to the fixed frame:
    -k_y y, -k_x bp^2 psi, -k_z bp^2 phi (and the dampers alike). Gyroscopic coupling of the spin V / r0:
    I_x phi'' = M_x + I_y (V / r0) psi', I_z psi'' = M_z - I_y (V / r0) phi'. `gravitational`: the lateral
    component of the axle load through the roll of the tread normals, -W phi (W lam / (b - lam r0), the
    conical wheel's gravitational stiffness). The forces are projected on (y, psi) with q = (y, kappa y, psi);
    linearised by central differences (the forces are at most quadratic: exact to round-off)."""
    Ix, Iy, Iz = inertia
    kap = lam / (b - lam * r0)
    Om = V / r0

    def forces(u, ud):
        (y, ps), (yd, psd) = u, ud
        ph, phd = kap * y, kap * yd
        fy = mx = mz = 0.0
        for s in (1.0, -1.0):
            r = r0 + s * lam * (y + r0 * ph)
            xi_x = (V - r * Om - s * b * psd) / V
            xi_y = (yd + r * phd) / V - ps
            xi_s = (psd - s * lam * Om) / V
            Fx, Fy, Mz = -f11 * xi_x, -f22 * xi_y - f23 * xi_s, f23 * xi_y - f33 * xi_s
            fy += Fy - ky * y - cy * yd
            mx += r * Fy - (kz * ph + cz * phd) * bp**2
            mz += -s * b * Fx + Mz - (kx * ps + cx * psd) * bp**2
        if gravitational:
            fy -= axle_load * ph
        mx += Iy * Om * psd
        mz -= Iy * Om * phd
        return np.array([fy + kap * mx, mz])

    M = np.diag([m + Ix * kap**2, Iz])
    K, C, z, h = np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2), 1e-6
    for j in range(2):
        e = np.eye(2)[j] * h
        K[:, j] = -(forces(e, z) - forces(-e, z)) / (2 * h)
        C[:, j] = -(forces(z, e) - forces(z, -e)) / (2 * h)
    Mi = np.linalg.inv(M)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])


def _critical_speed(rate, lo, hi, tol=0.1):
    assert rate(lo) < 0.0 < rate(hi)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rate(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.slow
def test_wheelset_on_rigid_frame_critical_speed_against_eigen_analysis():
    """The model's own linearisation (`state_derivative` about steady running, the matrix `max_growth_rate`
    takes the eigenvalues of) with the car body and the bogies held fixed, i.e. wheelset 1 elastically
    restrained to a rigid frame, reduced to (y, psi) on its contact constraint, against the independent
    eigen-analysis `wheelset_on_rigid_frame`: the critical speed to 5 % (stable at 0.95 v_ref, unstable at
    1.05 v_ref), the hunting frequency at v_ref to 5 %.

    The model is configured to the reference's idealisation: linear creep (mu = 100: the saturation of the
    constant conicity spin creep force would take 5 % off the creep coefficients at mu = 0.3), no flange
    (stiffness 1e-3 N/m), the primary springs' bogie end at the wheel-centre height (a spring of no vertical
    extent, so the roll does not turn it), and a softer primary yaw stiffness (k_x = 2 MN/m per box) so that
    the fixed-frame wheelset has a critical speed in range (with 14.68 MN/m it is stable beyond 800 m/s)."""
    import dataclasses

    from vbi_jax.contact import kalker_from_load
    from vbi_jax.vehicle._train import _jit_jac

    kx, ky, kz = 2.0e6, 6.47e6, 1.176e6
    c = dataclasses.replace(P.contact, mu=100.0, flange_stiffness=1e-3)
    p = eqx.tree_at(
        lambda x: (x.contact, x.primary_height, x.primary_stiffness), P, (c, P.wheel_radius, jnp.array([kx, ky, kz]))
    )
    track = Track.straight(irregularity=ZERO_IRR)  # smooth; the hunting test's structure (one compile)
    kal = kalker_from_load(p.nominal_wheel_load, p.contact)  # the coefficients are inputs of both
    ref = dict(
        m=float(p.wheelset_mass),
        inertia=tuple(np.asarray(p.wheelset_inertia, float)),
        kx=kx,
        ky=ky,
        kz=kz,
        cx=float(p.primary_damping[0]),
        cy=float(p.primary_damping[1]),
        cz=float(p.primary_damping[2]),
        bp=float(p.primary_half_span),
        b=float(track.half_gauge),
        r0=float(p.wheel_radius),
        lam=float(p.contact.conicity),
        f11=float(kal.f11),
        f22=float(kal.f22),
        f23=float(kal.f23),
        f33=float(kal.f33),
        axle_load=2.0 * float(p.nominal_wheel_load),
    )
    # (y, psi, y', psi') of wheelset 1 -> the vehicle's 76-state, frame fixed, roll on the constraint
    kap = ref["lam"] / (ref["b"] - ref["lam"] * ref["r0"])
    iy, iphi, ipsi = (dofs.wheelset_dof(0, a) for a in ("y", "roll", "yaw"))
    T = np.zeros((2 * N_DOF, 4))
    S = np.zeros((4, 2 * N_DOF))
    for off, col in ((0, 0), (N_DOF, 2)):
        T[off + iy, col], T[off + iphi, col], T[off + ipsi, col + 1] = 1.0, kap, 1.0
        S[col, off + iy], S[col + 1, off + ipsi] = 1.0, 1.0

    def model_matrix(v):
        A = np.asarray(_jit_jac(p, track, jnp.asarray(float(v))))
        # the reduced motion stays on the constraint: z'' = 0, phi'' = kappa y''
        Ar = S @ A @ T
        np.testing.assert_allclose(A[N_DOF + iphi] @ T, kap * Ar[2], atol=1e-9 * np.abs(Ar[2]).max())
        return Ar

    def eig(Am):
        w = np.linalg.eigvals(Am)
        return w[np.argmax(w.real)]

    v_ref = _critical_speed(lambda v: eig(wheelset_on_rigid_frame(v, **ref)).real, 100.0, 300.0)
    # the model's critical speed lies within 5 % of the reference's: stable at 0.95 v_ref, unstable at 1.05 v_ref
    lo, hi = eig(model_matrix(0.95 * v_ref)), eig(model_matrix(1.05 * v_ref))
    w_model, w_ref = eig(model_matrix(v_ref)), eig(wheelset_on_rigid_frame(v_ref, **ref))
    x = np.array([0.95, 1.0, 1.05])  # the model's crossing by a parabola through the three, for the record
    r = np.roots(np.polyfit(x, [lo.real, w_model.real, hi.real], 2))
    v_model = v_ref * float(r[np.argmin(np.abs(r - 1.0))].real)
    print(
        f"critical speed: reference {v_ref:.2f} m/s, model about {v_model:.2f} m/s; at v_ref the least stable "
        f"eigenvalue {w_model:.4f} (model) / {w_ref:.4f} (reference) 1/s"
    )
    assert lo.real < 0.0 < hi.real
    assert abs(w_model.imag) == pytest.approx(abs(w_ref.imag), rel=0.05)  # the hunting frequency
    f_ref = abs(w_ref.imag)
    # the kinematic (Klingel) frequency V sqrt(lam / (b r0)) is the scale of the hunting frequency
    assert 0.5 < f_ref / (v_ref * np.sqrt(ref["lam"] / (ref["b"] * ref["r0"]))) < 1.5
    # and a 5 % test sees a wrong lateral stiffness, conicity or mass: each moves the critical speed by 20-30 %
    for change in (dict(ky=0.5 * ky), dict(lam=2 * ref["lam"]), dict(m=2 * ref["m"])):
        v_other = _critical_speed(lambda v: eig(wheelset_on_rigid_frame(v, **{**ref, **change})).real, 20.0, 600.0)
        assert abs(v_other / v_ref - 1.0) > 0.15, change


# ------------------------------------------------------------------ embankment: smooth track = steady state


@functools.lru_cache(maxsize=1)
def _smooth_curve_run():
    """Steady curving on the smooth curve (R = 750 m, cant 0.105 rad, 120 km/h) and a 1 s run started in it:
    (Q/P, offload) from `steady_state`'s wheel forces (max |Q| / P and max (P0 - P) / P0 over the wheels with
    P the total wheel load, tread and flange, and P0 = weight / 8, computed here), the steady wheel loads, and
    the run's output."""
    track = Track.curve(750.0, 0.105, irregularity=ZERO_IRR)  # smooth; the other runs' structure (one compile)
    v = 120 / 3.6
    _, cf = steady(P, track, v)  # steady_state, jitted
    Pw, Q = np.asarray(cf.wheel_load), np.asarray(cf.lateral)
    P0 = float(P.nominal_wheel_load)
    h = _sim(Train.make(P, n_vehicles=1, speed=v), track)
    return float(np.max(np.abs(Q) / Pw)), float(np.max((P0 - Pw) / P0)), Pw, h


def test_smooth_track_run_offload_equals_steady_curving():
    """On the smooth curve the run starts in steady curving and must stay there: its peak offload factor
    equals the one of `steady_state`'s wheel loads to 1e-3, and so does every wheel load of the history."""
    qp_ref, off_ref, Pn, h = _smooth_curve_run()
    assert qp_ref > 0.1 and off_ref > 0.05  # a real curving load case (flanging leading wheelset)
    print(f"offload run {h['peaks']['offload_factor']:.6f} steady {off_ref:.6f}")
    assert h["peaks"]["offload_factor"] == pytest.approx(off_ref, rel=1e-3)
    np.testing.assert_allclose(h["P"][:, 0], np.broadcast_to(Pn, h["P"][:, 0].shape), rtol=1e-3)


def test_smooth_track_run_derailment_factor_equals_steady_curving():
    """The run's peak Q/P (and the standard's sliding-mean Y/Q, a constant's mean) equal steady curving's
    to 1e-3."""
    qp_ref, _, _, h = _smooth_curve_run()
    pk = h["peaks"]
    print(f"Q/P run {pk['derailment_factor']:.6f} steady {qp_ref:.6f}")
    assert pk["derailment_factor"] == pytest.approx(qp_ref, rel=1e-3)
    if "derailment_factor_en14363" in pk:
        assert pk["derailment_factor_en14363"] == pytest.approx(qp_ref, rel=1e-3)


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
    W = float(P.total_mass) * vbi_jax.GRAVITY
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
    g = vbi_jax.GRAVITY
    assert out["static_wheel_load_kN"] == pytest.approx(56062.5 * g / 8 / 1e3, rel=1e-9)
    assert out["balance_speed_kmh"] == pytest.approx(3.6 * np.sqrt(g * 750.0 * np.tan(0.105)), rel=1e-9)
    assert out["max_net_lateral_track_force_at_balance_speed_kN"] < 0.3
    assert out["max_net_lateral_track_force_kN"] == pytest.approx(0.5 * 56062.5 * 0.4448 / 1e3, rel=0.02)
    assert 0.0 < out["peak_derailment_factor"] < 0.8 and 0.0 < out["peak_offload_factor"] < 0.6
