"""The running-safety evaluation as EN 14363 does it (vbi_jax.metrics._standard): the 20 Hz low-pass against
its analytic transfer function, the sliding mean against hand-made signals, Nadal's limit, the distance above
it, bad input; and the in-loop evaluation of a coupled run against the same evaluation done offline (SciPy)
on the run's saved history."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax
from vbi_jax.contact import ContactParameters
from vbi_jax.coupled import coupled_accelerations, initial_state, simulate
from vbi_jax.metrics import (
    EN14363Evaluation,
    butterworth_gain,
    butterworth_lowpass,
    distance_over_limit_step,
    evaluate_en14363_history,
    lowpass_gain,
    lowpass_steady_state,
    lowpass_step,
    nadal_limit,
    sliding_mean_init,
    sliding_mean_step,
    en14363_setup,
    window_steps,
)
from helpers import small_bridge_system

DT = 5e-3


# ------------------------------------------------------------------------------------------------ Nadal


def test_nadal_limit_values():
    g = np.deg2rad(70.0)
    assert abs(float(nadal_limit(g, 0.36)) - 1.20) < 2e-3  # (tan 70 - 0.36) / (1 + 0.36 tan 70) = 1.2003
    assert abs(float(nadal_limit(g, 0.30)) - 1.3416) < 1e-4
    # the defaults: 70 degrees and the contact parameters' mu (0.3)
    ev = EN14363Evaluation().resolved(ContactParameters())
    assert abs(ev.flange_angle - 1.2217) < 1e-4 and ev.mu == 0.3
    assert abs(ev.nadal_limit - 1.3416) < 1e-4
    # a steeper flange and less friction allow more Y/Q
    assert float(nadal_limit(np.deg2rad(75.0), 0.3)) > float(nadal_limit(g, 0.3)) > float(nadal_limit(g, 0.4))


def test_distance_over_limit_counts_and_resets():
    d = jnp.zeros(2)
    for v in ([2.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]):
        d = distance_over_limit_step(d, jnp.asarray(v), 1.0, 0.25)
    np.testing.assert_allclose(np.asarray(d), [0.0, 0.25])


# ------------------------------------------------------------------------------------------------ low-pass


@jax.jit
def _filtered(sos, x):
    filt = vbi_jax.metrics.LowPassFilter(sos)

    def body(s, xi):
        s, y = lowpass_step(filt, s, xi)
        return s, y

    return jax.lax.scan(body, lowpass_steady_state(filt, jnp.zeros(x.shape[1:])), x)[1]


@pytest.mark.parametrize("order", [2, 4])
def test_lowpass_gain_is_the_butterworth_transfer_function(order):
    # sinusoids through the scanned filter step; the steady amplitude (least squares over whole periods)
    # against |H| = 1 / sqrt(1 + (tan(pi f dt) / tan(pi fc dt))^(2n)); -3 dB at the cut-off
    f = np.array([1.0, 5.0, 10.0, 20.0, 30.0, 50.0])
    n = 4000
    t = DT * np.arange(n)
    x = np.sin(2 * np.pi * f[None, :] * t[:, None])
    filt = butterworth_lowpass(20.0, DT, order)
    y = np.asarray(_filtered(filt.sos, jnp.asarray(x)))
    tail = slice(n - 2000, n)  # 10 s: an integer number of periods of every f
    amp = []
    for j, fj in enumerate(f):
        A = np.column_stack([np.sin(2 * np.pi * fj * t[tail]), np.cos(2 * np.pi * fj * t[tail])])
        c = np.linalg.lstsq(A, y[tail, j], rcond=None)[0]
        amp.append(np.hypot(*c))
    amp = np.array(amp)
    expect = butterworth_gain(f, 20.0, DT, order)
    np.testing.assert_allclose(amp, expect, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(lowpass_gain(filt, f, DT)), expect, rtol=1e-9)
    assert abs(20 * np.log10(amp[f == 20.0][0]) - (-3.0103)) < 1e-3
    assert abs(amp[0] - 1.0) < 1e-4 and amp[-1] < (0.11 if order == 2 else 0.012)  # 50 Hz: 0.105, 0.011


# ------------------------------------------------------------------------------------------------ sliding mean


@jax.jit
def _sliding(x, count):
    st = sliding_mean_init(x[0], 32)

    def body(s, xi):
        return sliding_mean_step(s, xi, count)

    return jax.lax.scan(body, st, x[1:])[1]


def test_sliding_mean_of_constant_plus_sinusoid_is_the_constant():
    # window 20 samples (a traced count in a 32-sample ring), period 10 samples: the mean is the constant
    k = np.arange(400)
    x = 0.7 + 0.3 * np.sin(2 * np.pi * k / 10.0 + 0.4)
    x[0] = 0.7  # the ring starts full of x[0]: steady at the constant
    m = np.asarray(_sliding(jnp.asarray(x), 20))
    np.testing.assert_allclose(m[20:], 0.7, atol=1e-12)
    assert np.ptp(m[:20]) > 1e-3  # before the window is full of the new signal it is not
    # a period that does not divide the window leaves a ripple
    y = 0.7 + 0.3 * np.sin(2 * np.pi * k / 7.0)
    y[0] = 0.7
    assert np.ptp(np.asarray(_sliding(jnp.asarray(y), 20))[50:]) > 1e-3


@pytest.mark.parametrize("count", [12, 32])
def test_sliding_mean_of_a_step_ramps_linearly_over_the_window(count):
    x = np.zeros(120)
    x[41:] = 1.0  # the step enters at output sample 40 (x[0] is the state before the first step)
    m = np.asarray(_sliding(jnp.asarray(x), count))
    j = np.arange(count)
    np.testing.assert_allclose(m[40 + j], (j + 1) / count, atol=1e-14)
    np.testing.assert_allclose(m[:40], 0.0, atol=0.0)
    np.testing.assert_allclose(m[40 + count :], 1.0, atol=1e-14)


def test_window_steps():
    assert window_steps(2.0, 120 / 3.6, DT) == 12  # 2 m / (33.3 m/s x 5 ms) = 12.0
    assert window_steps(2.0, 300 / 3.6, DT) == 5  # 4.8
    assert window_steps(0.01, 300 / 3.6, DT) == 1  # at least one sample


def test_flange_climb_flag_from_the_distance_above_nadal():
    # two wheels: Y/Q 1.5 (above Nadal's 1.34 at 70 degrees, mu 0.3) over 3 m and over 1 m, 0.3 elsewhere
    V = 120 / 3.6
    setup = en14363_setup(EN14363Evaluation(mu=0.3), DT, V, 50e3)
    n = 400
    t = DT * np.arange(n)
    ds = V * DT
    Q = np.full((n, 2), 50e3)
    Y = 0.3 * Q
    for w, length in ((0, 3.0), (1, 1.0)):
        k = int(round(length / ds))
        Y[100 : 100 + k, w] = 1.5 * Q[100 : 100 + k, w]
    pos = ds * np.arange(n)[:, None] + np.zeros((1, 2))
    pk = jax.jit(evaluate_en14363_history)(setup, t, Y, Q, pos)
    assert abs(float(pk.nadal_limit) - 1.3416) < 1e-4
    # offline: the SciPy filter of the same forces, the longest run of samples above the limit x V dt
    from scipy import signal

    sos = signal.butter(4, 20.0, fs=1.0 / DT, output="sos")
    zi = signal.sosfilt_zi(sos)[:, :, None]
    yq_f = np.abs(signal.sosfilt(sos, Y, axis=0, zi=zi * Y[0])[0]) / signal.sosfilt(sos, Q, axis=0, zi=zi * Q[0])[0]
    runs = []
    for w in range(2):
        above = np.concatenate([[0], (yq_f[:, w] > float(pk.nadal_limit)).astype(int), [0]])
        edges = np.flatnonzero(np.diff(above))
        runs.append(ds * np.max(edges[1::2] - edges[::2]))
    d = np.asarray(pk.nadal_distance)
    np.testing.assert_allclose(d, runs, atol=1e-9)
    # the low-pass shortens the time above the limit by its rise time (about 3 steps here), no more
    assert 3.0 - 4 * ds < d[0] <= 3.0 and 1.0 - 4 * ds < d[1] <= 1.0, d
    assert list(np.asarray(pk.flange_climb)) == [True, False]  # 2.5 m > 2 m, 0.5 m < 2 m
    # the 2 m (12-sample) sliding mean, offline; it reaches a 3 m plateau (plus the filter's overshoot, about
    # 10 % for a 4th-order Butterworth step); of a 1 m one it is about half plateau, half base: 0.9
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(np.concatenate([np.repeat(yq_f[:1], 11, axis=0), yq_f]), axis=0)])
    yq = np.asarray(pk.yq)
    np.testing.assert_allclose(yq, ((c[12:] - c[:-12]) / 12).max(axis=0), atol=1e-9)
    assert 1.5 < yq[0] < 1.5 * 1.11 and abs(yq[1] - 0.9) < 0.05, yq


def test_bad_inputs_raise_naming_the_field(curved_small):
    cases = [
        (dict(window_m=-2.0), "window_m"),
        (dict(cutoff_hz=0.0), "cutoff_hz"),
        (dict(filter_order=0), "filter_order"),
        (dict(flange_angle=2.0), "flange_angle"),
        (dict(mu=-0.1), "mu"),
        (dict(flange_climb_distance_m=-1.0), "flange_climb_distance_m"),
    ]
    for kw, field in cases:
        with pytest.raises(vbi_jax.VbiInputError, match=field):
            EN14363Evaluation(**kw).validate()
    with pytest.raises(vbi_jax.VbiInputError, match="cutoff_hz.*Nyquist"):
        butterworth_lowpass(150.0, DT)
    # a run whose step's Nyquist frequency is below the cut-off has nothing to filter: the identity
    from vbi_jax.metrics import en14363_setup

    ident = en14363_setup(EN14363Evaluation(cutoff_hz=150.0), DT, 33.3, 6e4, contact=ContactParameters())
    np.testing.assert_array_equal(np.asarray(ident.filter.sos), [[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    with pytest.raises(vbi_jax.VbiInputError, match="safety.window"):
        EN14363Evaluation.from_dict({"window": 2.0})
    with pytest.raises(vbi_jax.VbiInputError, match="safety.window_m"):
        EN14363Evaluation.from_dict({"window_m": -1.0})


# ------------------------------------------------------------------------------------------------ coupled run


@pytest.fixture(scope="module")
def curved_small():
    # the system (and run) of tests/test_coupled.py: the compiled program is shared within a session
    return small_bridge_system(n_vehicles=2, n_modes=6, irregularity=True, approach_length=15.0)


def test_in_loop_evaluation_equals_offline_on_the_history(curved_small):
    from scipy import signal

    from vbi_jax.coupled import jitted_linearisation

    system = curved_small
    # every vehicle over the whole run (the default deck window would leave the second vehicle, still
    # before the deck at 0.5 s, without a sample)
    res = simulate(system, t_end=0.5, save_every=1, peak_window="run")
    sd = res.en14363
    h = res.history
    # the forces at the run's start (the evaluation starts steady there), then every step's end
    lin = jitted_linearisation(system)
    t0 = float(system.start_time())
    y0 = initial_state(system, lin)
    aux0 = jax.jit(coupled_accelerations)(system, t0, y0, None, lin)[2]
    t = np.asarray(h["time_s"])
    Y, P = np.asarray(h["lateral_force"]), np.asarray(h["wheel_load"])
    Y0, P0 = np.asarray(aux0.Q), np.asarray(aux0.P)
    np.testing.assert_allclose(np.diff(t), DT, atol=1e-12)

    sos = signal.butter(4, 20.0, fs=1.0 / DT, output="sos")

    def lowpass(x, x0):
        zi = signal.sosfilt_zi(sos)[:, :, None, None] * x0[None, None]
        return signal.sosfilt(sos, x, axis=0, zi=zi)[0]

    Yf, Pf = lowpass(Y, Y0), lowpass(P, P0)
    V = float(system.train.speed)
    w = int(round(2.0 / (V * DT)))
    assert w == int(sd.window_steps) == 12

    def sliding(r, r0):
        rr = np.concatenate([np.repeat(r0[None], w - 1, axis=0), r])
        c = np.concatenate([np.zeros((1,) + r.shape[1:]), np.cumsum(rr, axis=0)])
        return (c[w:] - c[:-w]) / w

    yq_f = np.abs(Yf) / np.maximum(Pf, 1.0)
    yq = sliding(yq_f, np.abs(Y0) / np.maximum(P0, 1.0))
    Pn = float(system.train.vehicle.nominal_wheel_load)
    off = sliding((Pn - Pf) / Pn, (Pn - P0) / Pn)
    # the peaks count the windows that lie wholly in t >= 0 (no sample of the settling run)
    counted = (t - (w - 1) * DT >= -1e-9)[:, None, None]
    assert counted[:, 0, 0].sum() == (t >= 0.0).sum() - (w - 1)
    yq_c = np.where(counted, yq, -np.inf)
    np.testing.assert_allclose(np.asarray(sd.yq), yq_c.max(axis=0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(sd.offload), np.where(counted, off, -np.inf).max(axis=0), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.asarray(sd.yq_time), t[yq_c.argmax(axis=0)])
    # the position: the wheel's track arc length then, nominal plus its wheelset's longitudinal DOF (here
    # the steady state's -0.185 m, which changes by about a millimetre over the run)
    arc = jax.vmap(lambda tt: vbi_jax.vehicle.wheel_arc_lengths(system.train, tt, y0.qv))(jnp.asarray(t))
    idx = yq_c.argmax(axis=0)
    expect_pos = np.take_along_axis(np.asarray(arc), idx[None], axis=0)[0]
    np.testing.assert_allclose(np.asarray(sd.yq_position), expect_pos, atol=5e-3)
    # the distance above Nadal's limit (none on this smooth, slow case) and the limit itself
    over = yq_f > float(sd.nadal_limit)
    assert float(np.max(sd.nadal_distance)) == 0.0 and not over[t >= 0].any()
    mu = float(system.train.vehicle.contact.mu)
    assert abs(float(sd.nadal_limit) - float(nadal_limit(np.deg2rad(70.0), mu))) < 1e-12
    # the sliding mean of the filtered ratio stays below the instantaneous peak (per vehicle)
    assert np.all(np.asarray(sd.yq).max(axis=1) <= np.asarray(res.peaks.derailment).max(axis=1))
    assert np.all(np.asarray(sd.yq) > 0.0)


def test_embankment_heading_reference_is_required_and_its_summary_carries_both():
    from vbi_jax.track import Track
    from vbi_jax.vehicle import Train, simulate_embankment
    from vbi_jax.vehicle._embankment import summarise

    with pytest.raises(TypeError, match="heading_reference_s"):
        simulate_embankment(Train.make(n_vehicles=1), Track.straight(), duration=0.1)
    # the summary of a hand-made history: the paper's instantaneous peak and the standard's beside it
    n = 200
    t = DT * np.arange(n)
    P = np.full((n, 1, 8), 60e3)
    Q = np.zeros((n, 1, 8))
    Q[80:82, 0, 3] = 40e3  # a 2-sample spike of Q/P 0.67 on wheel 4: the 12-sample mean of its filtered ratio is small
    setup = en14363_setup(EN14363Evaluation(), DT, 120 / 3.6, 60e3, contact=ContactParameters())
    sd = jax.jit(evaluate_en14363_history)(setup, t, Q, P, np.zeros((n, 1, 8)))
    h = dict(
        derailment_factor=np.abs(Q) / P,
        offload_factor=(60e3 - P) / 60e3,
        offload_factor_quasistatic=0 * P,
        car_acc_lateral=np.zeros((n, 1)),
        car_acc_vertical=np.zeros((n, 1)),
        P=P,
        gap=0 * P,
        en14363={k: np.asarray(v) for k, v in vars(sd).items()},
    )
    pk = summarise(h)
    assert abs(pk["derailment_factor"] - 40 / 60) < 1e-12
    assert 0.05 < pk["derailment_factor_en14363"] < 0.15  # about 2/12 of 0.67, spread by the filter
    assert (pk["derailment_factor_en14363_vehicle"], pk["derailment_factor_en14363_wheel"]) == (0, 3)
    assert pk["flange_climb"] is False and abs(pk["nadal_limit"] - 1.3416) < 1e-4
    assert abs(pk["offload_factor_sliding_mean"]) < 1e-12
