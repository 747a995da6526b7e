"""The vehicle's contact from the wheel and rail profiles' tables (`ContactParameters.model = "profile"`,
`vbi_jax.vehicle.with_profile_contact`): the knife-edge limit (a coned wheel of conicity 0.05 on a rail with
a 5 mm crown against the knife-edge model), S1002 on 60E1 at 1:40 at rest and in steady curving on the
reference curve against the quasi-static balance, the constraint's consistency, and gradients through a
short run (the embankment's integrator, `_integrate`, differentiated directly)."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vbi_jax import GRAVITY
from vbi_jax._errors import VbiInputError
from vbi_jax.cli import main
from vbi_jax.contact import ContactParameters, WheelRailPair, WheelsetDimensions, build_contact_table
from vbi_jax.metrics import derailment_factor
from vbi_jax.scenario import steady_curving
from vbi_jax.studies import embankment_study
from vbi_jax.track import Track, sample_irregularity, unbalanced_acceleration
from vbi_jax.vehicle import (
    RailInput,
    Train,
    VehicleParameters,
    contact_constraint,
    simulate_embankment,
    steady_state,
)
from vbi_jax.vehicle._embankment import _integrate
from vbi_jax.vehicle._profile_contact import _T, _cubic, _per_wheel, with_profile_contact

CONICITY, CROWN, HALF_GAUGE = 0.05, 0.005, 0.75
SPEED = 120.0 / 3.6
#: a curve on which the knife-edge model's wheelsets stay off their flanges at 120 km/h (7.3 mm at most,
#: inside the 9.1 mm clearance): on the reference curve (R = 750 m) they run on their flange springs at any
#: speed, and without them they would run 25 to 40 mm out
WIDE_CURVE = Track.curve(4000.0, 0.03)
REFERENCE_CURVE = Track.curve(750.0, 0.105)

_steady = jax.jit(steady_state)


def _crown_rail() -> np.ndarray:
    """A rail whose head is a 5 mm arc up to 30 deg, then straight flanks: a knife edge for a coned wheel."""
    end = CROWN * np.sin(np.radians(30.0))
    y = np.linspace(-end, end, 201)
    arc = np.column_stack([y, CROWN - np.sqrt(CROWN**2 - y**2)])
    t = np.linspace(0.0, 0.1, 501)[1:]
    flank = np.column_stack([end + t, arc[-1, 1] + np.tan(np.radians(30.0)) * t])
    return np.vstack([flank[::-1] * [-1.0, 1.0], arc, flank])


@pytest.fixture(scope="module")
def knife_limit():
    """(knife-edge vehicle, profile vehicle): the knife-edge model with the rail crown of the profile's rail
    in its Hertz ellipse and its flange out of reach, and a coned wheel without flange on the crown rail,
    placed so that the crown lies `HALF_GAUGE` from the track centre and the cone's tape circle on it."""
    s = np.linspace(-0.09, 0.09, 361)
    wheel = np.column_stack([s, -CONICITY * s])
    first = WheelsetDimensions(nominal_radius=0.43)
    gauge_point = 0.5 * first.gauge - WheelRailPair(wheel, _crown_rail(), first).rail_lateral_origin
    pair = WheelRailPair(wheel, _crown_rail(), dataclasses.replace(first, gauge=2.0 * (HALF_GAUGE + gauge_point)))
    assert pair.rail_lateral_origin == pytest.approx(HALF_GAUGE, abs=1e-9)
    table = build_contact_table(pair, max_shift=0.02, shift_step=5e-5, pose="tread")
    knife = VehicleParameters(contact=ContactParameters(rail_crown_radius=CROWN, flange_clearance=0.05))
    return knife, with_profile_contact(knife, table=table)


@pytest.fixture(scope="module")
def s1002():
    """The reference vehicle with S1002 wheels on 60E1 rails at 1:40 (gauge 1.435 m, back-to-back 1.360 m)."""
    return with_profile_contact(VehicleParameters())


def _wheelsets(q):
    return np.asarray(q[18:38]).reshape(4, 5)


# ------------------------------------------------------------------------------------------- knife-edge limit


def test_knife_edge_limit_steady_curving(knife_limit):
    """Steady running on straight track and on a curve of 4000 m at 120 km/h: the coned wheel on the 5 mm
    crown, through the contact tables, gives the knife-edge model's wheelset offsets and rolls within 0.5 %
    (measured 0.17 % and 0.14 %), yaw within 2 % (1.1 %: the longitudinal creepage's lever is the contact's
    distance from the wheelset centre, b - y, not b), lateral wheel forces within 0.5 % or 30 N (9 N) and
    wheel loads within 0.1 % (0.014 %: both models put the load at the rail and tilt the creep force with
    the tread), each wheelset's total load within 0.1 %."""
    knife, profile = knife_limit
    for track in (Track.straight(), WIDE_CURVE):
        qk, fk = _steady(knife, track, SPEED)
        qp, fp = _steady(profile, track, SPEED)
        wk, wp = _wheelsets(qk), _wheelsets(qp)
        np.testing.assert_allclose(wp[:, 1], wk[:, 1], rtol=0.005, atol=2e-6)
        np.testing.assert_allclose(wp[:, 4], wk[:, 4], rtol=0.02, atol=5e-6)
        np.testing.assert_allclose(wp[:, 3], wk[:, 3], rtol=0.005, atol=1e-6)
        np.testing.assert_allclose(fp.lateral, fk.lateral, rtol=0.005, atol=30.0)
        np.testing.assert_allclose(fp.wheel_load, fk.wheel_load, rtol=1e-3)
        np.testing.assert_allclose(
            np.asarray(fp.wheel_load).reshape(4, 2).sum(1), np.asarray(fk.wheel_load).reshape(4, 2).sum(1), rtol=1e-3
        )
        assert float(jnp.abs(fp.flange_vertical).max()) == 0.0  # the cone has no flange
    assert wk[0, 1] < -7e-3  # the curve does move the wheelsets


def test_knife_edge_limit_short_run(knife_limit):
    """One second at 120 km/h on the 4000 m curve with a low-level irregularity: the instantaneous Y/Q peak
    within 2 % of the knife-edge model's (measured 0.4 %), its EN 14363 sliding mean within 2 % (0.2 %), the
    car body's lateral and vertical accelerations within 8 % and 2 % (4.5 %, 0.2 %), the offload factor
    within 10 % (5 %: the load transfer of the steady test), every wheel's Q within 0.6 kN (0.25) and P within
    1.5 kN (1.1) of its history."""
    knife, profile = knife_limit
    irregularity = sample_irregularity(0, spectrum="low", n_terms=256, wavelength_min=1.0, wavelength_max=80.0)
    track = Track.curve(4000.0, 0.03, irregularity=irregularity)
    runs = [
        simulate_embankment(
            Train.make(p, n_vehicles=1, speed=SPEED),
            track,
            duration=1.0,
            dt=1e-3,
            save_every=2,
            heading_reference_s=0.0,
        )
        for p in (knife, profile)
    ]
    (hk, pk), (hp, pp) = ((h, h["peaks"]) for h in runs)
    assert pp["derailment_factor"] == pytest.approx(pk["derailment_factor"], rel=0.02)
    assert pp["derailment_factor_en14363"] == pytest.approx(pk["derailment_factor_en14363"], rel=0.02)
    assert pp["car_acc_lateral"] == pytest.approx(pk["car_acc_lateral"], rel=0.08)
    assert pp["car_acc_vertical"] == pytest.approx(pk["car_acc_vertical"], rel=0.02)
    assert pp["offload_factor"] == pytest.approx(pk["offload_factor"], rel=0.10)
    assert np.abs(hp["Q"] - hk["Q"]).max() < 600.0
    assert np.abs(hp["P"] - hk["P"]).max() < 1500.0
    assert pp["max_gap"] < 1e-7


# ------------------------------------------------------------------------------------------- S1002 on 60E1


def test_s1002_at_rest(s1002):
    """Steady running on straight track: the wheel loads sum to the weight (1e-9), each is weight / 8, each
    wheelset's lateral forces cancel (Q/P of the two wheels opposite, the normal's lateral part tan(delta)
    about 1:40 balanced by the spin creep); the wheelset centred, no flange load; the constraint's W_N along
    the table's contact angle: dg/dy = -sigma tan(delta) within 0.002 from 2 to 4 mm of shift (measured
    0.0014; the smoothing of 0.5 mm blends the angle towards the gauge corner's beyond, 0.007 at 4.5 mm; the
    table's angle is a mean over the slices near the least gap, which on the conformal tread near the centre
    differs by up to 0.008)."""
    q, cf = _steady(s1002, Track.straight(), SPEED)
    weight = float(s1002.total_mass) * GRAVITY
    P, Q = np.asarray(cf.wheel_load), np.asarray(cf.lateral)
    assert P.sum() == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(P, weight / 8.0, rtol=1e-6)
    np.testing.assert_allclose(Q.reshape(4, 2).sum(1), 0.0, atol=1e-6)
    assert np.all(np.abs(Q / P) < 0.03)
    assert np.abs(_wheelsets(q)[:, 1]).max() < 1e-9
    assert float(jnp.abs(cf.flange_vertical).max()) == 0.0
    # the gap's gradient against the table's contact angle, at shifts across the tread (no contact jump)
    pc = s1002.contact.profile
    for shift in (-4e-3, -3e-3, -2e-3, 2e-3, 3e-3, 4e-3):
        qs = jnp.zeros(38).at[19::5].set(shift)
        tread = _cubic(pc.tread, jnp.full(4, shift), pc.shift_start, pc.shift_step)
        slope = jnp.asarray([1.0, -1.0] * 4) * jnp.tan(_per_wheel(tread[_T["contact_angle"]]))
        roll, height = _cubic(pc.pose, jnp.full(4, shift), pc.shift_start, pc.shift_step)
        qs = qs.at[21::5].set(roll).at[20::5].set(pc.centred_height - height)  # on the tread pose
        ck = contact_constraint(s1002, Track.straight(), qs, jnp.zeros(38), RailInput.smooth(), SPEED)
        W_y = np.stack([np.asarray(ck.W[19 + 5 * w, 2 * w : 2 * w + 2]) for w in range(4)]).ravel()
        np.testing.assert_allclose(W_y, -np.asarray(slope), atol=2e-3, err_msg=str(shift))
        np.testing.assert_allclose(ck.gap, 0.0, atol=1e-12)


def test_s1002_reference_curve(s1002):
    """Steady curving on the reference curve (R = 750 m, cant 0.105, 120 km/h): the rails' net lateral force
    the quasi-static unbalance m (V^2/R cos - g sin) within 2e-4 m g, the loads' sum m (g cos + V^2/R sin)
    within 1e-4; both bogies' leading wheelsets run on the outer wheel's gauge corner (offsets between the
    rigid contact's jumps to the gauge corner at 4.9 mm and to the flange at 6.25 mm), their flanges off the
    rail, the trailing ones 1 to 2.5 mm out; the outer leading wheel's Y/Q 0.122 (the knife-edge model's
    0.320, its wheelset on the flange spring at 11.3 mm), the inner one's -0.152 (-0.311)."""
    q, cf = _steady(s1002, REFERENCE_CURVE, SPEED)
    mass = float(s1002.total_mass)
    Q, P = np.asarray(cf.lateral), np.asarray(cf.wheel_load)
    a = float(unbalanced_acceleration(REFERENCE_CURVE, SPEED))
    assert Q.sum() == pytest.approx(mass * a, abs=2e-4 * mass * GRAVITY)
    cant, c = 0.105, 1.0 / 750.0
    assert P.sum() == pytest.approx(mass * (GRAVITY * np.cos(cant) + SPEED**2 * c * np.sin(cant)), rel=1e-4)
    y = _wheelsets(q)[:, 1]
    assert np.all((-6.25e-3 < y[0::2]) & (y[0::2] < -4.9e-3))
    assert np.all((-2.5e-3 < y[1::2]) & (y[1::2] < -1.0e-3))
    ratio = Q / P
    assert 0.08 < ratio[1] < 0.14 and -0.17 < ratio[0] < -0.11
    assert float(jnp.abs(cf.flange_vertical).max()) == 0.0


def test_the_runs_steady_state_is_the_exact_one_where_the_flanges_touch(s1002):
    """The runs' linearisation solves steady curving as Newton's method on the exact forces (and the check
    before compute reads its wheel forces, `steady_curving`): with the profiles it reaches the exact steady
    state (`steady_state`, Newton on the exact model) at 160 km/h on the reference curve, where the outer
    wheels run on their flanges (unlimited Newton steps on the linearised model overshot there: a wheel load
    of -2.5e8 N), as at 120 km/h and at 250 km/h, where a wheel lifts."""
    kmh = [120.0, 160.0, 250.0]
    table = steady_curving(s1002, kmh, track=REFERENCE_CURVE)
    for i, v in enumerate(kmh):
        _, cf = _steady(s1002, REFERENCE_CURVE, v / 3.6)
        Q, P = np.asarray(cf.lateral), np.asarray(cf.wheel_load)
        np.testing.assert_allclose(table["min_wheel_load_N"].iloc[i], P.min(), rtol=1e-8, err_msg=str(v))
        qp = float(np.asarray(derailment_factor(Q, P)).max())
        np.testing.assert_allclose(table["derailment_factor"].iloc[i], qp, rtol=1e-8, err_msg=str(v))
    assert list(table["contact_loss"]) == [False, False, True]


def test_constraint_gap_where_the_wheelsets_run_onto_their_flanges(s1002):
    """One vehicle on the irregular reference curve (low-level irregularity of seed 0) for 2.9 s in 5 ms RK4
    steps, Baumgarte rate 60 1/s (the coupled path's): both leading wheelsets run onto their flanges, beyond
    7 mm (across the tread pose's kink at 6.25 mm, where the tread point reaches the flange root, within a
    step or two), the largest constraint gap stays below 2 um (measured 0.39 um; the drift tolerance is
    10 um; a Gaussian of 0.3 mm on the pose leaves 17 um)."""
    irregularity = sample_irregularity(0, spectrum="low", n_terms=256, wavelength_min=1.0, wavelength_max=80.0)
    track = Track.curve(750.0, 0.105, irregularity=irregularity)
    h = simulate_embankment(
        Train.make(s1002, n_vehicles=1, speed=SPEED),
        track,
        duration=2.9,
        dt=5e-3,
        save_every=1,
        heading_reference_s=0.0,
        baumgarte=60.0,
        en14363_evaluation=None,
    )
    y = np.asarray(h["q"])[:, 0, 18:38].reshape(-1, 4, 5)[:, :, 1]
    assert np.all(y[:, 0::2].min(axis=0) < -7e-3)
    assert np.abs(np.asarray(h["gap"])).max() < 2e-6


def test_profile_model_is_validated(s1002):
    """A contact model outside the two is refused with a suggestion; the profile model without its tables too."""
    with pytest.raises(VbiInputError, match="did you mean 'profile'"):
        ContactParameters(model="profiles").validate()
    with pytest.raises(VbiInputError, match="needs its tables"):
        ContactParameters(model="profile").validate()


# ------------------------------------------------------------------------------------------- gradients


def test_gradient_through_a_short_run_vmapped_over_speeds(s1002):
    """jax.grad of the outer leading wheel's peak Y/Q over 0.2 s on the irregular reference curve with respect to
    the speed, vmapped over two speeds: finite, and equal to a central difference within 2 %."""
    irregularity = sample_irregularity(1, spectrum="high", n_terms=64, wavelength_min=2.0, wavelength_max=40.0)
    track = Track.curve(750.0, 0.105, irregularity=irregularity)
    track = eqx.tree_at(
        lambda t: (t.curvature, t.cant, t.half_gauge),
        track,
        tuple(jnp.asarray(float(v)) for v in (track.curvature, track.cant, track.half_gauge)),
    )
    train = Train.make(s1002, n_vehicles=1, speed=SPEED)
    q0, cf0 = _steady(s1002, REFERENCE_CURVE, SPEED)
    y0 = jnp.concatenate([q0, jnp.zeros(38)])[None, :]
    n_steps, dt = 200, 1e-3
    ts = jnp.arange(0, n_steps + 1, 5) * dt

    def peak(speed):
        tr = eqx.tree_at(lambda t: t.speed, train, speed)
        _, cf, _, _ = _integrate(
            tr,
            track,
            None,
            y0,
            ts,
            jnp.asarray(dt),
            jnp.asarray(0.0),
            jnp.asarray(20.0),
            jnp.asarray(2.0),
            cf0.normal,
            n_steps,
        )
        return jnp.max(cf.lateral[:, 0, 1] / cf.wheel_load[:, 0, 1])

    speeds = jnp.asarray([SPEED, SPEED + 2.0])
    grads = jax.vmap(jax.grad(peak))(speeds)
    assert np.all(np.isfinite(np.asarray(grads)))
    h = 1e-3
    for v, g in zip(speeds, grads):
        fd = (peak(v + h) - peak(v - h)) / (2 * h)
        assert float(g) == pytest.approx(float(fd), rel=0.02, abs=1e-5)


def test_study_contact_option_is_checked(capsys):
    """`vbi-jax study NAME --contact ...`: an unknown model is refused by the parser, a study without a contact
    option refuses it, before any compute; `embankment_study` refuses an unknown model, naming it."""
    with pytest.raises(SystemExit):
        main(["study", "embankment", "--contact", "profiles"])
    assert main(["study", "modes", "--contact", "profile", "--no-plot"]) == 2
    assert "--contact does not apply" in capsys.readouterr().err
    with pytest.raises(VbiInputError, match="unknown contact model 'wheel'"):
        embankment_study(contact="wheel")
