"""The coupled train-bridge solver on small cases, against independent references: the static FE solution,
the weight of the vehicle, a second integrator, and the constraint itself."""

import math

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.bridge import BridgeSpec, PierSpec, TrackSpec, assemble_bridge, modal_reduction
from vbi_jax.coupled import (STATUS_NONFINITE, build_coupled_system, coupled_accelerations, initial_state, simulate,
                             status_text)
from vbi_jax.ground import synthetic_ground_motion

G = 9.81  # the vehicle model's gravity (vehicle._kinematics.gravity_in_frame)

# a straight, level two-span bridge (no cant): the static limit has a closed answer in the FE model
STRAIGHT = BridgeSpec(spans=(30.0, 30.0), radius=math.inf, piers=(PierSpec(height=15.0, tangential_top=4.0,
                      tangential_base=4.15, radial_top=6.0, radial_base=6.0, wall_thickness=0.5),),
                      track=TrackSpec(cant=0.0), max_deck_element=3.0, pier_elements=4)
SPEED = 10.0


@pytest.fixture(scope="module")
def slow_crossing():
    model = assemble_bridge(STRAIGHT)
    modal = modal_reduction(model, f_max=40.0)
    system = build_coupled_system(STRAIGHT, modal=modal, n_vehicles=1, speed=SPEED, irregularity=False,
                                  approach_length=2.0)
    res = simulate(system, t_end=2.5, dt=1e-3, save_every=20)
    return model, system, res


def test_wheel_loads_sum_to_the_vehicle_weight(slow_crossing):
    _, system, res = slow_crossing
    assert int(res.status) == 0, status_text(res.status)
    weight = float(system.train.vehicle.total_mass) * G
    P = np.asarray(res.history["wheel_load"])[:, 0, :]
    total = P.sum(axis=1)
    assert np.max(np.abs(total / weight - 1.0)) < 2e-3
    # straight level track: left and right wheels carry equal loads
    assert np.max(np.abs(P[:, 0::2] - P[:, 1::2])) < 1e-3 * weight / 8


def test_slow_crossing_deflection_equals_the_static_fe_solution(slow_crossing):
    # quasi-static (alpha = v / (2 f L) << 1): the deck under the wheel loads, solved on the full FE model
    # with the loads distributed to the two nearest deck nodes (an independent discretisation of the load)
    model, system, res = slow_crossing
    t = np.asarray(res.history["time_s"])
    i = int(np.argmin(np.abs(t - 2.0)))
    from vbi_jax.vehicle import wheel_arc_lengths

    sigma = np.asarray(wheel_arc_lengths(system.train, t[i]))[0]
    P = np.asarray(res.history["wheel_load"])[i, 0]
    lat = np.where(np.arange(8) % 2 == 0, float(system.rail_lateral[0]), float(system.rail_lateral[1]))
    f = np.zeros(model.n_dofs)
    s_nodes = model.deck_s
    for sk, pk, ek in zip(sigma, P, lat):
        if not 0.0 <= sk <= s_nodes[-1]:
            continue
        j = min(np.searchsorted(s_nodes, sk, side="right") - 1, len(s_nodes) - 2)
        xi = (sk - s_nodes[j]) / (s_nodes[j + 1] - s_nodes[j])
        for node, w in ((model.deck_nodes[j], 1 - xi), (model.deck_nodes[j + 1], xi)):
            rz, rt = model.dof_index(node, 2), model.dof_index(node, 3)
            if rz >= 0:
                f[rz] -= w * pk
            if rt >= 0:
                f[rt] -= w * pk * ek  # the offset load twists the deck: (0, e, h) x (0, 0, -P)
    u = np.linalg.solve(model.K, f)
    # the wheels are on the first span: compare the deflection at its midpoint
    static = model.deck_displacement(u, [15.0])[0, 2]
    from vbi_jax.bridge import deck_point_modes

    qb = np.asarray(res.history["qb"])[i]
    dyn = float(np.asarray(deck_point_modes(system.modal, 15.0))[:, 2] @ qb)
    assert static < 0 and dyn < 0
    assert abs(dyn / static - 1.0) < 0.03


def test_constraint_holds_over_the_run(slow_crossing):
    _, _, res = slow_crossing
    assert float(res.peaks.max_gap) < 1e-6  # m


@pytest.fixture(scope="module")
def curved_small():
    spec = BridgeSpec(max_deck_element=6.0, pier_elements=4)
    system = build_coupled_system(spec, n_vehicles=2, n_modes=6, irregularity=True, approach_length=15.0)
    return system


def test_production_path_agrees_with_an_adaptive_high_order_integrator(curved_small):
    system = curved_small
    motion = synthetic_ground_motion(seed=1, duration=3.0).without_metadata()
    prod = simulate(system, motion, t_end=1.0, dt=1e-3, save_every=10)
    # second method: adaptive Tsit5 on the same vector field, tight tolerances, same save times
    from vbi_jax.coupled._simulate import _vector_field

    y0 = initial_state(system)
    t0 = float(system.start_time())
    ts = np.asarray(prod.history["time_s"])
    sol = dfx.diffeqsolve(dfx.ODETerm(_vector_field), dfx.Tsit5(), t0, float(ts[-1]), 1e-4,
                          (y0.qv, y0.qv_dot, y0.qb, y0.qb_dot), args=(system, motion),
                          saveat=dfx.SaveAt(ts=jnp.asarray(ts)),
                          stepsize_controller=dfx.PIDController(rtol=1e-8, atol=1e-10), max_steps=100_000)
    qb_ref = np.asarray(sol.ys[2])
    qb = np.asarray(prod.history["qb"])
    assert np.max(np.abs(qb - qb_ref)) < 1e-3 * np.max(np.abs(qb_ref))
    from vbi_jax.coupled import CoupledState

    aux = jax.vmap(lambda t, a, b, c, d: coupled_accelerations(system, t, CoupledState(a, b, c, d), motion)[2])(
        jnp.asarray(ts), *sol.ys)
    P_ref = np.asarray(aux.P)
    P = np.asarray(prod.history["wheel_load"])
    assert np.max(np.abs(P - P_ref)) < 1e-3 * np.max(np.abs(P_ref))


def test_embankment_to_deck_transition_is_smooth(curved_small):
    # the first wheelset enters the deck at t = 0: its normal force has no jump beyond the step-to-step
    # variation of the surrounding run
    system = curved_small
    res = simulate(system, t_end=0.5, dt=1e-3, save_every=1)
    t = np.asarray(res.history["time_s"])
    P = np.asarray(res.history["wheel_load"])[:, 0, 0]
    dP = np.abs(np.diff(P))
    at = int(np.argmin(np.abs(t)))
    window = dP[max(at - 100, 0): at + 100]
    assert dP[at - 2: at + 2].max() <= 2.0 * np.percentile(window, 99)


def test_failure_is_reported_not_raised(curved_small):
    # a step far above the stability limit: non-finite state, flagged in the status
    res = simulate(curved_small, t_end=0.2, dt=0.05)
    assert int(res.status) & STATUS_NONFINITE
    assert "non-finite" in status_text(res.status)


def test_bad_inputs():
    with pytest.raises(vbi_jax.VbiInputError, match="speed"):
        build_coupled_system(BridgeSpec(max_deck_element=6.0, pier_elements=4), n_modes=2, speed=-1.0)
