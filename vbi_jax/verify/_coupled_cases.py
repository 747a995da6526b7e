"""Verification cases of the coupled train-bridge solver, registered with `register_case`.

- `coupled-static`: one vehicle crossing a straight, level two-span bridge slowly (10 m/s: quasi-static):
  the normal forces (Lagrange multipliers) sum to the vehicle's weight, the deck's deflection equals the
  static solution of the full FE model under the same wheel loads (loads distributed to the nearest deck
  nodes: an independent discretisation), and the contact constraint holds.
- `coupled-paths`: the production path (its defaults: fixed-step RK4, dt = 5 ms) against an adaptive 5th-order
  integrator (diffrax Tsit5, rtol 1e-8) on the same equations, two vehicles on a coarse curved bridge under
  ground shaking.
"""

from __future__ import annotations

import math

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

from .._constants import GRAVITY
from ..bridge import BridgeSpec, PierSpec, TrackSpec, assemble_bridge, deck_point_modes, modal_reduction
from ..coupled import build_coupled_system, coupled_accelerations, initial_state, jitted_linearisation, simulate
from ..ground import synthetic_ground_motion
from ..internal import CoupledField, vector_field
from ..vehicle import wheel_arc_lengths
from ._registry import check, register_case


def straight_two_span_spec():
    return BridgeSpec(
        spans=(30.0, 30.0),
        radius=math.inf,
        piers=(
            PierSpec(
                height=15.0,
                tangential_top=4.0,
                tangential_base=4.15,
                radial_top=6.0,
                radial_base=6.0,
                wall_thickness=0.5,
            ),
        ),
        track=TrackSpec(cant=0.0),
        max_deck_element=3.0,
        pier_elements=4,
    )


def slow_crossing(speed: float = 10.0, t_end: float = 2.5):
    """(model, system, result) of the quasi-static crossing (histories every 20 ms)."""
    spec = straight_two_span_spec()
    model = assemble_bridge(spec)
    system = build_coupled_system(
        spec,
        modal=modal_reduction(model, f_max=40.0),
        n_vehicles=1,
        speed=speed,
        irregularity=False,
        approach_length=2.0,
    )
    return model, system, simulate(system, t_end=t_end, dt=1e-3, save_every=20)


def static_fe_deflection(model, system, t: float, P, s_watch: float) -> float:
    """Vertical deflection (m) at deck arc length `s_watch` of the full FE model under the wheel loads `P`
    (8,) of vehicle 0 at time `t`, each distributed to its two nearest deck nodes with its torsional moment."""
    sigma = np.asarray(wheel_arc_lengths(system.train, t))[0] * float(system.deck_scale)
    lat = np.where(np.arange(8) % 2 == 0, float(system.rail_lateral[0]), float(system.rail_lateral[1]))
    f = np.zeros(model.n_dofs)
    s_nodes = model.deck_s
    for sk, pk, ek in zip(sigma, np.asarray(P), lat):
        if not 0.0 <= sk <= s_nodes[-1]:
            continue
        j = min(np.searchsorted(s_nodes, sk, side="right") - 1, len(s_nodes) - 2)
        xi = (sk - s_nodes[j]) / (s_nodes[j + 1] - s_nodes[j])
        for node, w in ((model.deck_nodes[j], 1 - xi), (model.deck_nodes[j + 1], xi)):
            rz, rt = model.dof_index(node, 2), model.dof_index(node, 3)
            if rz >= 0:
                f[rz] -= w * pk
            if rt >= 0:
                f[rt] -= w * pk * ek  # (0, e, h) x (0, 0, -P): a moment -P e about the tangent
    u = np.linalg.solve(model.K, f)
    return float(model.deck_displacement(u, [s_watch])[0, 2])


def coupled_static_case():
    model, system, res = slow_crossing()
    weight = float(system.train.vehicle.total_mass) * GRAVITY
    P = np.asarray(res.history["wheel_load"])[:, 0, :]
    t = np.asarray(res.history["time_s"])
    i = int(np.argmin(np.abs(t - 2.0)))
    static = static_fe_deflection(model, system, t[i], P[i], 15.0)
    dyn = float(np.asarray(deck_point_modes(system.modal, 15.0))[:, 2] @ np.asarray(res.history["qb"])[i])
    return [
        check(
            "coupled-static wheel loads / weight (worst time)",
            P.sum(axis=1)[np.argmax(np.abs(P.sum(axis=1) - weight))],
            weight,
            2e-3,
            unit="N",
            note="sum of the normal-contact multipliers against m g",
        ),
        check(
            "coupled-static left-right difference",
            float(np.max(np.abs(P[:, 0::2] - P[:, 1::2]))),
            0.0,
            1e-3 * weight / 8,
            relative=False,
            unit="N",
            note="straight level track: symmetric loads",
        ),
        check(
            "coupled-static deflection vs static FE",
            dyn,
            static,
            0.03,
            unit="m",
            note="10 m/s crossing against K u = f on the full FE model",
        ),
        check(
            "coupled-static constraint residual",
            float(res.peaks.max_gap),
            0.0,
            1e-5,
            relative=False,
            unit="m",
            note="max |g_N| over the run; the bound is simulate's drift_tolerance (Baumgarte a = 20 1/s)",
        ),
    ]


def coupled_paths_case():
    system = build_coupled_system(
        BridgeSpec(max_deck_element=6.0, pier_elements=4), n_vehicles=2, n_modes=6, approach_length=15.0
    )
    motion = synthetic_ground_motion(seed=1, duration=3.0).without_metadata()
    prod = simulate(system, motion, t_end=1.0, save_every=2)  # the production default: RK4, dt = 5 ms
    linear = jitted_linearisation(system)  # simulate's own compiled linearisation: compiled once
    y0 = initial_state(system, linear)
    ts = jnp.asarray(prod.history["time_s"])
    sol = dfx.diffeqsolve(
        dfx.ODETerm(vector_field),
        dfx.Tsit5(),
        float(system.start_time()),
        float(ts[-1]),
        1e-4,
        y0,
        args=CoupledField(system, motion, linear),
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=dfx.PIDController(rtol=1e-8, atol=1e-10),
        max_steps=200_000,
    )
    aux = jax.vmap(lambda t, st: coupled_accelerations(system, t, st, motion, linear)[2])(ts, sol.ys)
    qb, qb_ref = np.asarray(prod.history["qb"]), np.asarray(sol.ys.qb)
    P, P_ref = np.asarray(prod.history["wheel_load"]), np.asarray(aux.P)
    Q, Q_ref = np.asarray(prod.history["lateral_force"]), np.asarray(aux.Q)
    after = np.asarray(ts) >= 0.0
    return [
        check(
            "coupled-paths modal coordinates",
            float(np.max(np.abs(qb - qb_ref))),
            0.0,
            1e-3 * float(np.max(np.abs(qb_ref))),
            relative=False,
            note="RK4 dt = 5 ms vs adaptive Tsit5",
        ),
        check(
            "coupled-paths wheel loads",
            float(np.max(np.abs(P - P_ref))),
            0.0,
            1e-3 * float(np.max(np.abs(P_ref))),
            relative=False,
            unit="N",
            note="RK4 dt = 5 ms vs adaptive Tsit5",
        ),
        check(
            "coupled-paths peak Q/P",
            float(np.max(np.abs(Q[after]) / P[after])),
            float(np.max(np.abs(Q_ref[after]) / P_ref[after])),
            2e-3,
            note="RK4 dt = 5 ms vs adaptive Tsit5",
        ),
    ]


register_case("coupled-static", coupled_static_case)
register_case("coupled-paths", coupled_paths_case)
