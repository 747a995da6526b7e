"""The dynamic references of the coupled train-bridge solver (`vbi_jax.verify._coupled_dynamic`) on their own:
Fryba's moving-force series (and the free vibration after an axle has left) and the independent planar
vehicle-bridge model (SciPy) in its moving-force limit. The coupled solver against them is in
tests/test_verify.py (`coupled-fryba`, `coupled-vehicle-mass`), in the process that runs the whole suite, so
that the coupled runs are computed once."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

import vbi_jax  # noqa: F401  (float64)
from vbi_jax.verify import fryba_midspan
from vbi_jax.verify import _coupled_dynamic as cd


# ------------------------------------------------------------------------------------------- the references
def test_passage_history_is_frybas_series_then_free_vibration():
    L, EI, mu, V, P = 25.0, 3.2e10, 5e4, 30.0, 1e5
    alpha = V / ((math.pi / L) ** 2 * math.sqrt(EI / mu) * L / math.pi)
    T = L / V
    t = np.linspace(0.0, 2.5 * T, 801)
    w = cd.fryba_passage_history(t, length=L, rigidity=EI, mass_per_length=mu, speed=V, loads=[P], delays=[0.0])
    static = P * L**3 / (48 * EI)
    on = t <= T
    # while the force is on the span: the series of verification.md (fryba_midspan, 31 modes)
    np.testing.assert_allclose(w[on] / static, fryba_midspan(alpha, t[on] / T), rtol=0, atol=1e-12)
    # after it has left: each mode's free vibration, against a numerical integration of the modal equations
    # (modes 1 to 9: the higher ones, 1e-4 of the static, would only make the integration slow)
    w9 = cd.fryba_passage_history(
        t, length=L, rigidity=EI, mass_per_length=mu, speed=V, loads=[P], delays=[0.0], n_modes=9
    )
    j = np.arange(1, 10, 2)
    om = (j * math.pi / L) ** 2 * math.sqrt(EI / mu)

    def rhs(tt, y):
        f = np.where(tt <= T, 2 * P / (mu * L) * np.sin(j * math.pi * V * tt / L), 0.0)
        return np.concatenate([y[j.size :], f - om**2 * y[: j.size]])

    sol = solve_ivp(rhs, (0.0, T), np.zeros(2 * j.size), method="DOP853", rtol=1e-11, atol=1e-16)
    sol = solve_ivp(rhs, (T, t[-1]), sol.y[:, -1], t_eval=t[~on], method="DOP853", rtol=1e-11, atol=1e-16)
    ref = np.sin(j * math.pi / 2) @ sol.y[: j.size]
    assert np.max(np.abs(w9[~on])) > 0.1 * static  # a real free vibration
    np.testing.assert_allclose(w9[~on], ref, rtol=0, atol=1e-7 * static)
    # two forces superpose, each at its own time
    w2 = cd.fryba_passage_history(
        t, length=L, rigidity=EI, mass_per_length=mu, speed=V, loads=[P, 2 * P], delays=[0.0, 0.3]
    )
    w_b = cd.fryba_passage_history(
        t - 0.3, length=L, rigidity=EI, mass_per_length=mu, speed=V, loads=[2 * P], delays=[0.0]
    )
    np.testing.assert_allclose(w2, w + w_b, rtol=0, atol=1e-15)


def test_planar_model_without_vehicle_dynamics_is_the_moving_force_series():
    """Masses and springs 1e-4 of the reference vehicle's (same frequencies) under 1e4 g: the same axle
    loads, but no inertia or suspension force worth the name: the planar model must give Fryba's series
    (5 modes against 31: the truncation is below 1e-3 at midspan)."""
    p = cd.flat_vehicle(cd._crh380a())
    s, L, V, mu = 1e-4, cd.SPAN, cd.SPEED, 11.2e3
    EI = cd.span_rigidity(mu, 0.2)
    offs = cd.axle_offsets(p)
    t = np.linspace(0.0, (L + offs[-1]) / V, 301)
    g = 9.81 / s
    W, Pax, _ = cd.planar_vehicle_bridge(
        t,
        length=L,
        rigidity=EI,
        mass_per_length=mu,
        n_modes=cd.N_MODES,
        speed=V,
        axle_offsets=offs,
        wheelset_mass=s * float(p.wheelset_mass),
        bogie_mass=s * float(p.bogie_mass),
        bogie_pitch_inertia=s * float(p.bogie_inertia[1]),
        car_mass=s * float(p.car_mass),
        car_pitch_inertia=s * float(p.car_inertia[1]),
        primary_stiffness=s * 2 * float(p.primary_stiffness[2]),
        primary_damping=s * 2 * float(p.primary_damping[2]),
        secondary_stiffness=s * 2 * float(p.secondary_stiffness[2]),
        secondary_damping=s * 2 * float(p.secondary_damping[2]),
        half_wheelbase=float(p.half_wheelbase),
        half_bogie_spacing=float(p.half_bogie_spacing),
        gravity=g,
        rtol=1e-9,
    )
    axle = float(p.total_mass) * 9.81 / 4
    ref = cd.fryba_passage_history(
        t, length=L, rigidity=EI, mass_per_length=mu, speed=V, loads=[axle] * 4, delays=offs / V
    )
    assert np.max(np.abs(W - ref)) < 1e-3 * np.max(ref)
    np.testing.assert_allclose(Pax, axle, rtol=1e-3)
