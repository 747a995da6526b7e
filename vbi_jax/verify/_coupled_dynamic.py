"""Dynamic references of the coupled train-bridge solver (`vbi_jax.coupled.simulate`, production path).

Both cases run the whole coupled machinery (`build_coupled_system` with a `ModalBridge` of a straight simply
supported span, the 38-DOF vehicle linearised about steady running, the wheel-rail constraints, the joint
Schur-complement solve, RK4) and compare its midspan deflection history with references that know nothing
of that code:

- `coupled-fryba`: a light, stiffly suspended vehicle (5 % of the CRH380A-type masses, 0.22 % of the span's
  mass; primary 4 and secondary 10 times stiffer in frequency) at the speed parameter alpha = V / c_cr = 0.3.
  The vehicle then acts as its four axle loads (each a quarter of its weight) moving at V, each entering at
  its own time: the reference is Fryba's series (`reference/verification.md` section 1, 31 modes,
  undamped) for each axle, continued as the free vibration of every mode after the axle has left the span,
  summed over the axles (`fryba_passage_history`). Tolerance 2 % of the peak on the whole history.
- `coupled-vehicle-mass`: the CRH380A-type vehicle (20 % of the span's mass) at alpha = 0.2, where the
  moving-force series is 3.5 % off: the reference is an independent vertical-plane model written here
  (`planar_vehicle_bridge`: car body and two bogies in bounce and pitch on the primary and secondary
  vertical springs and dampers, four unsprung wheelsets riding on the deck, the same 5 analytic
  sin(j pi x / L) modes with the moving contact's convective terms), integrated by SciPy's DOP853 at
  rtol 1e-9. The vehicle is given one height for every body and attachment point (`flat_vehicle`), so that
  its pitch does not couple to its longitudinal DOFs and the planar model is its exact vertical
  idealisation. Compared: the midspan deflection (1 % of the peak), the car body's vertical acceleration
  (2 % of its peak) and the axle loads away from the instants an axle enters or leaves the span (1 % of the
  static axle load).

Common set-up: a 25 m span, 50 elements, its first 5 vertical modes, smooth rails on the deck axis
(no offset, no rail height, no cant), no rail transition beyond the deck ends (the moving-force idealisation:
the load enters at the support), 30 m/s, dt = 1 ms, Baumgarte rate 1000 1/s (the rail's slope jumps at a
deflected deck end; the constrained wheel follows that kink within about 2 ms, so the constraint residual
stays below 1e-5 m). Both cases have the same array shapes: one compilation serves both.
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import numpy as np
from scipy.integrate import solve_ivp

from ..bridge import TrackSpec, assemble_bridge, modal_reduction
from ..coupled import build_coupled_system, simulate
from ..vehicle import vehicle_parameters
from ._cases import beam_spec, select_modes
from ._registry import check, register_case

SPAN = 25.0  # m
N_ELEMENTS = 50
N_MODES = 5  # vertical modes kept by the coupled model
SPEED = 30.0  # m/s
DT = 1e-3  # s
SAVE_EVERY = 5
BAUMGARTE = 1000.0  # 1/s

#: the two spans: mass per length (kg/m) and the speed parameter alpha = V / c_cr of the run
LIGHT_CASE = dict(mass_per_length=50e3, alpha=0.3)
HEAVY_CASE = dict(mass_per_length=11.2e3, alpha=0.2)


def span_rigidity(mass_per_length: float, alpha: float, length: float = SPAN, speed: float = SPEED) -> float:
    """E I (N m^2) of the simple span of `length` and `mass_per_length` on which `speed` is the speed
    parameter `alpha` = V / c_cr, c_cr = omega_1 L / pi, omega_1 = (pi / L)^2 sqrt(E I / mu)."""
    omega1 = math.pi * speed / (alpha * length)
    return (omega1 * length**2 / math.pi**2) ** 2 * mass_per_length


def fryba_passage_history(
    t, *, length: float, rigidity: float, mass_per_length: float, speed: float, loads, delays, n_modes: int = 31
) -> np.ndarray:
    """Midspan deflection (m, positive down) of an undamped simply supported beam under constant forces
    `loads` (N, down) entering at s = 0 at times `delays` (s) and crossing at `speed` (m/s), at times `t`.

    Per force and mode j (modal mass mu L / 2, omega_j = (j pi / L)^2 sqrt(EI / mu), Omega_j = j pi V / L):
    while on the span (0 <= tau = t - delay <= T = L / V), Fryba's solution
    q_j = 2 P / (mu L) / (omega_j^2 - Omega_j^2) [sin(Omega_j tau) - (Omega_j / omega_j) sin(omega_j tau)]
    (verification.md section 1, the series of `fryba_midspan`); after it has left, the free vibration from
    q_j(T), q_j'(T); before it enters, 0. The midspan deflection is sum_j q_j sin(j pi / 2), summed over the
    forces. NumPy, independent of the FE, modal and coupled solvers."""
    t = np.asarray(t, dtype=float)
    L, V, T = float(length), float(speed), float(length) / float(speed)
    w = np.zeros_like(t)
    for j in range(1, int(n_modes) + 1, 2):  # even modes do not move the midspan
        om = (j * math.pi / L) ** 2 * math.sqrt(rigidity / mass_per_length)
        Om = j * math.pi * V / L
        sj = math.sin(j * math.pi / 2)
        for P, d in zip(loads, delays):
            tau = t - float(d)
            a = 2.0 * float(P) / (mass_per_length * L) / (om**2 - Om**2)
            on = a * (np.sin(Om * tau) - Om / om * np.sin(om * tau))
            qT = a * (math.sin(Om * T) - Om / om * math.sin(om * T))
            vT = a * Om * (math.cos(Om * T) - math.cos(om * T))
            off = qT * np.cos(om * (tau - T)) + vT / om * np.sin(om * (tau - T))
            w += sj * np.where(tau < 0.0, 0.0, np.where(tau <= T, on, off))
    return w


def planar_vehicle_bridge(
    t_out,
    *,
    length: float,
    rigidity: float,
    mass_per_length: float,
    n_modes: int,
    speed: float,
    axle_offsets,
    wheelset_mass: float,
    bogie_mass: float,
    bogie_pitch_inertia: float,
    car_mass: float,
    car_pitch_inertia: float,
    primary_stiffness: float,
    primary_damping: float,
    secondary_stiffness: float,
    secondary_damping: float,
    half_wheelbase: float,
    half_bogie_spacing: float,
    gravity: float,
    rtol: float = 1e-9,
    atol: float = 1e-13,
):
    """An independent vertical-plane vehicle-bridge model (NumPy / SciPy), the reference of the
    `coupled-vehicle-mass` case.

    Bridge: undamped simple span, analytic modes sqrt(2 / (mu L)) sin(j pi x / L), j = 1..`n_modes`.
    Vehicle (deviations from the static equilibrium on rigid rails, gravity balanced by the springs'
    preload): car body bounce z_c and pitch theta_c, bogies z_b, theta_b, four unsprung wheelsets of mass
    m_w riding on the rail, z_w = w(x_k) (0 off the span), x_k = V t - `axle_offsets`[k]. Per wheelset a
    primary spring k_p and damper c_p (the axle's two boxes together) to its bogie at +-`half_wheelbase`;
    per bogie a secondary spring k_s and damper c_s (both sides) to the car body at +-`half_bogie_spacing`.
    The normal force of axle k is N0 + m_w z_w'' - F_p (F_p the primary force on the wheelset, up), with
    z_w'' = phi.q'' + 2 V phi'.q' + V^2 phi''.q; the deck receives it downward:
    (I + m_w sum_k phi_k phi_k^T) q'' = -omega^2 q - sum_k phi_k [N0 + m_w (2 V phi_k'.q' + V^2 phi_k''.q) - F_pk].

    Integrated by DOP853 (`rtol`, `atol`) piecewise between the instants an axle enters or leaves the span
    (the rail's slope jumps there, and the wheelset's velocity with it). Returns (midspan deflection, m,
    positive down; axle loads (nt, 4), N; car body vertical acceleration, m/s^2) at `t_out`."""
    t_out = np.asarray(t_out, dtype=float)
    L, V, n = float(length), float(speed), int(n_modes)
    offsets = np.asarray(axle_offsets, dtype=float)
    kj = np.arange(1, n + 1) * math.pi / L
    om2 = (kj**2 * math.sqrt(rigidity / mass_per_length)) ** 2
    c = math.sqrt(2.0 / (mass_per_length * L))
    lever = np.array([half_wheelbase, -half_wheelbase, half_wheelbase, -half_wheelbase])  # pitch + = front up
    bogie_of = np.array([0, 0, 1, 1])
    E = np.array([half_bogie_spacing, -half_bogie_spacing])
    m_w, m_b, I_b, m_c, I_c = wheelset_mass, bogie_mass, bogie_pitch_inertia, car_mass, car_pitch_inertia
    N0 = (m_c + 2 * m_b + 4 * m_w) * gravity / 4.0

    def shapes(t):
        x = V * t - offsets
        on = ((x >= 0.0) & (x <= L))[:, None]
        s = np.where(on, c * np.sin(np.outer(x, kj)), 0.0)
        return s, np.where(on, c * kj * np.cos(np.outer(x, kj)), 0.0), -(kj**2) * s

    def parts(t, y):
        q, qd, v, vd = y[:n], y[n : 2 * n], y[2 * n : 2 * n + 6], y[2 * n + 6 :]
        s, ds, dds = shapes(t)
        zw, zwd = s @ q, s @ qd + V * (ds @ q)
        zb, thb, zbd, thbd = v[[2, 4]], v[[3, 5]], vd[[2, 4]], vd[[3, 5]]
        Fp = primary_stiffness * (zb[bogie_of] + lever * thb[bogie_of] - zw) + primary_damping * (
            zbd[bogie_of] + lever * thbd[bogie_of] - zwd
        )  # on the wheelset, up
        Fs = secondary_stiffness * (v[0] + E * v[1] - zb) + secondary_damping * (
            vd[0] + E * vd[1] - zbd
        )  # on the bogie
        acc = np.empty(6)
        acc[0], acc[1] = -Fs.sum() / m_c, -(E * Fs).sum() / I_c
        for i in range(2):
            sel = bogie_of == i
            acc[2 + 2 * i] = (Fs[i] - Fp[sel].sum()) / m_b
            acc[3 + 2 * i] = -(lever[sel] * Fp[sel]).sum() / I_b
        conv = 2 * V * (ds @ qd) + V**2 * (dds @ q)
        qdd = np.linalg.solve(np.eye(n) + m_w * s.T @ s, -om2 * q - s.T @ (N0 + m_w * conv - Fp))
        return qdd, acc, s, conv, Fp

    def rhs(t, y):
        qdd, acc, *_ = parts(t, y)
        return np.concatenate([y[n : 2 * n], qdd, y[2 * n + 6 :], acc])

    times = np.concatenate([offsets / V, (offsets + L) / V])
    breaks = np.unique(np.concatenate([[t_out[0], t_out[-1]], times[(times > t_out[0]) & (times < t_out[-1])]]))
    y = np.zeros(2 * n + 12)
    mid = c * np.sin(kj * L / 2)
    W, P, A = np.empty(t_out.size), np.empty((t_out.size, 4)), np.empty(t_out.size)
    for a, b in zip(breaks[:-1], breaks[1:]):
        idx = np.flatnonzero((t_out >= a) & (t_out <= b))
        ev = np.unique(np.concatenate([t_out[idx], [b]]))
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", t_eval=ev, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"planar_vehicle_bridge: {sol.message}")
        for i in idx:
            yi = sol.y[:, int(np.searchsorted(sol.t, t_out[i]))]
            qdd, acc, s, conv, Fp = parts(t_out[i], yi)
            W[i] = -(mid @ yi[:n])
            P[i] = N0 + m_w * (s @ qdd + conv) - Fp
            A[i] = acc[0]
        y = sol.y[:, -1]
    return W, P, A


def light_vehicle(
    mass_scale: float = 0.05, primary_frequency_scale: float = 4.0, secondary_frequency_scale: float = 10.0
):
    """The CRH380A-type vehicle with every mass and inertia times `mass_scale`, its primary and secondary
    springs stiffened so that their frequencies rise by the given factors, their dampers scaled to keep the
    damping ratios, and the yaw dampers (no spring) scaled with the masses (the same decay rates: stiffer,
    they would be faster than RK4 at 1 ms can follow)."""
    p = vehicle_parameters("crh380a")
    f = float(mass_scale)
    scale = {
        n: f for n in ("car_mass", "car_inertia", "bogie_mass", "bogie_inertia", "wheelset_mass", "wheelset_inertia")
    }
    sp, ss = float(primary_frequency_scale), float(secondary_frequency_scale)
    scale.update(
        primary_stiffness=f * sp**2,
        primary_damping=f * sp,
        secondary_stiffness=f * ss**2,
        secondary_damping=f * ss,
        yaw_damper_damping=f,
    )
    names = tuple(scale)
    return eqx.tree_at(lambda q: tuple(getattr(q, n) for n in names), p, tuple(getattr(p, n) * scale[n] for n in names))


def flat_vehicle(params):
    """`params` with every body's centre of mass and every suspension attachment at the wheel-centre height
    (primary, bogie, secondary bottom and top, car body): the pitch of a body then moves its attachment
    points vertically only, and the vertical dynamics on straight track are exactly the planar model's."""
    names = ("primary_height", "bogie_height", "secondary_bottom_height", "secondary_top_height", "car_height")
    return eqx.tree_at(
        lambda q: tuple(getattr(q, n) for n in names),
        params,
        tuple(params.wheel_radius + 0.0 * getattr(params, n) for n in names),
    )


def _span(mass_per_length: float, alpha: float):
    EI = span_rigidity(mass_per_length, alpha)
    spec = beam_spec(
        SPAN,
        youngs_modulus=EI,
        inertia=1.0,
        mass_per_length=mass_per_length,
        max_element=SPAN / N_ELEMENTS,
        track=TrackSpec(outward_offset=0.0, rail_height=0.0, cant=0.0),
    )
    modal = select_modes(modal_reduction(assemble_bridge(spec), 40), "vertical", N_MODES)
    return spec, modal, EI


def axle_offsets(params) -> np.ndarray:
    """Distances (m) of the four axles behind the leading one."""
    hs, hw = float(params.half_bogie_spacing), float(params.half_wheelbase)
    return np.array([0.0, 2 * hw, 2 * hs, 2 * (hs + hw)])


def _run(case: dict, vehicle):
    spec, modal, EI = _span(case["mass_per_length"], case["alpha"])
    system = build_coupled_system(
        spec,
        modal=modal,
        vehicle=vehicle,
        n_vehicles=1,
        speed=SPEED,
        irregularity=False,
        approach_length=0.0,
        rail_transition_length=0.0,
        baumgarte=BAUMGARTE,
    )
    res = simulate(system, dt=DT, save_every=SAVE_EVERY)
    h = res.history
    return dict(
        system=system,
        result=res,
        rigidity=EI,
        modal=modal,
        t=np.asarray(h["time_s"]),
        midspan=-np.asarray(h["midspan_vertical_m"]),
        axle_loads=np.asarray(h["wheel_load"])[:, 0, :].reshape(-1, 4, 2).sum(-1),
        car_acc=np.asarray(h["car_acc_vertical"])[:, 0],
        status=int(res.status),
        max_gap=float(res.peaks.max_gap),
    )


def coupled_dynamic_runs() -> dict:
    """The two coupled runs and their references: {"light": `coupled_dynamic_run("light")`, "heavy": ...}."""
    return {key: coupled_dynamic_run(key) for key in ("light", "heavy")}


@functools.lru_cache(maxsize=2)
def coupled_dynamic_run(key: str) -> dict:
    """One coupled run and its references, computed once per process: "light" (the `coupled-fryba` case) or
    "heavy" (`coupled-vehicle-mass`). A dict with the run (`t`, `midspan` (m, down +), `axle_loads` (nt, 4),
    `car_acc`, `status`, `max_gap`, `system`, `rigidity`), the static `axle_load`, `mass_ratio`, Fryba's
    series `fryba` at the same times, and for "heavy" the planar model's `planar_midspan`,
    `planar_axle_loads`, `planar_car_acc` and the mask `away_from_entries`."""
    if key == "light":
        case, vehicle = LIGHT_CASE, light_vehicle()
    elif key == "heavy":
        case, vehicle = HEAVY_CASE, flat_vehicle(_crh380a())
    else:
        raise ValueError(f"expected 'light' or 'heavy', got {key!r}")
    r = _run(case, vehicle)
    p = vehicle
    axle = 2.0 * float(p.nominal_wheel_load)  # each axle a quarter of the weight (P0 = weight / 8)
    offs = axle_offsets(p)
    r["axle_load"] = axle
    r["fryba"] = fryba_passage_history(
        r["t"],
        length=SPAN,
        rigidity=r["rigidity"],
        mass_per_length=case["mass_per_length"],
        speed=SPEED,
        loads=[axle] * 4,
        delays=offs / SPEED,
    )
    if key == "heavy":
        g = float(p.nominal_wheel_load) * 8.0 / float(p.total_mass)  # the model's g
        W, P, A = planar_vehicle_bridge(
            r["t"],
            length=SPAN,
            rigidity=r["rigidity"],
            mass_per_length=case["mass_per_length"],
            n_modes=N_MODES,
            speed=SPEED,
            axle_offsets=offs,
            wheelset_mass=float(p.wheelset_mass),
            bogie_mass=float(p.bogie_mass),
            bogie_pitch_inertia=float(p.bogie_inertia[1]),
            car_mass=float(p.car_mass),
            car_pitch_inertia=float(p.car_inertia[1]),
            primary_stiffness=2 * float(p.primary_stiffness[2]),
            primary_damping=2 * float(p.primary_damping[2]),
            secondary_stiffness=2 * float(p.secondary_stiffness[2]),
            secondary_damping=2 * float(p.secondary_damping[2]),
            half_wheelbase=float(p.half_wheelbase),
            half_bogie_spacing=float(p.half_bogie_spacing),
            gravity=g,
        )
        r.update(planar_midspan=W, planar_axle_loads=P, planar_car_acc=A)
        events = np.concatenate([offs, offs + SPAN]) / SPEED
        r["away_from_entries"] = np.min(np.abs(r["t"][:, None] - events[None, :]), axis=1) > 0.01
    r["mass_ratio"] = float(p.total_mass) / (case["mass_per_length"] * SPAN)
    return r


def _crh380a():
    return vehicle_parameters("crh380a")


def _history_error(a, b) -> float:
    """max |a - b| over the history, relative to max |b|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def coupled_fryba_case():
    r = coupled_dynamic_run("light")
    note = (
        f"light stiff vehicle ({100 * r['mass_ratio']:.2f} % of the span's mass), alpha = 0.3: "
        "Fryba's series per axle (31 modes, free vibration after exit)"
    )
    return [
        check(
            "coupled-fryba midspan history: max |w - w_Fryba| / peak",
            _history_error(r["midspan"], r["fryba"]),
            0.0,
            0.02,
            relative=False,
            note=note,
        ),
        check(
            "coupled-fryba peak midspan deflection",
            float(np.max(r["midspan"])),
            float(np.max(r["fryba"])),
            0.02,
            unit="m",
            note=note,
        ),
        check(
            "coupled-fryba status (0 = ok)",
            r["status"],
            0.0,
            0.0,
            relative=False,
            note="no flag: constraint residual below 1e-5 m, no loss of contact",
        ),
    ]


def coupled_vehicle_mass_case():
    r = coupled_dynamic_run("heavy")
    dev = _history_error(r["midspan"], r["fryba"])
    note = (
        f"CRH380A-type vehicle ({100 * r['mass_ratio']:.0f} % of the span's mass), alpha = 0.2, against an "
        f"independent planar vehicle-bridge model (SciPy DOP853); the moving-force series is {100 * dev:.1f} % off"
    )
    far = r["away_from_entries"]
    return [
        check(
            "coupled-vehicle-mass midspan history: max |w - w_planar| / peak",
            _history_error(r["midspan"], r["planar_midspan"]),
            0.0,
            0.01,
            relative=False,
            note=note,
        ),
        check(
            "coupled-vehicle-mass car-body vertical acceleration: max error / peak",
            _history_error(r["car_acc"], r["planar_car_acc"]),
            0.0,
            0.02,
            relative=False,
            note=note,
        ),
        check(
            "coupled-vehicle-mass axle loads: max error / static axle load (away from entry and exit)",
            float(np.max(np.abs(r["axle_loads"] - r["planar_axle_loads"])[far]) / r["axle_load"]),
            0.0,
            0.01,
            relative=False,
            note=note + "; 10 ms around each entry and exit excluded (the constrained wheel "
            "follows the deck end's kink within ~2 ms)",
        ),
        check(
            "coupled-vehicle-mass status (0 = ok)",
            r["status"],
            0.0,
            0.0,
            relative=False,
            note="no flag: constraint residual below 1e-5 m, no loss of contact",
        ),
    ]


register_case("coupled-fryba", coupled_fryba_case)
register_case("coupled-vehicle-mass", coupled_vehicle_mass_case)
