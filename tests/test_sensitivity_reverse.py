"""Reverse mode against forward mode on a tiny run, in CI: `mode="auto"` takes the reverse path above 6
parameters, and this is the suite's one test of it (its own file, so that the test runner puts its 100 s of
compilation beside the other heavy files rather than after them)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vbi_jax.sensitivity import MEASURES, apply_parameters, window_start
from helpers import small_bridge_system


@pytest.fixture(scope="module")
def tiny_run():
    """The smooth measures as a function of (speed, bridge damping scale, secondary damping scale) on a tiny
    system: 1 vehicle, 4 modes, 5 m of approach, 60 RK4 steps of 5 ms from the start of the settling run
    (-0.15 s) to the first axle 5 m onto the deck (0.15 s), under 0.15 g of synthetic shaking arriving at
    -0.2 s."""
    from vbi_jax._constants import GRAVITY
    from vbi_jax.ground import synthetic_ground_motion
    from vbi_jax.sensitivity import parameter_value, smooth_response

    system = small_bridge_system(n_vehicles=1, n_modes=4, approach_length=5.0)
    motion = synthetic_ground_motion(seed=3, duration=2.0, pga_horizontal=0.15 * GRAVITY).with_arrival(-0.2)
    motion = motion.without_metadata()
    names = ("speed_kmh", "bridge_damping_scale", "secondary_damping_scale")
    theta = jnp.asarray([parameter_value(nm, system) for nm in names])
    n_steps, end = 60, 5.0
    k0 = window_start(system, n_steps, end)

    def f(th):
        return smooth_response(
            apply_parameters(system, names, th, system), motion, n_steps=n_steps, k_start=k0, end=end
        ).ks

    return f, theta


def test_reverse_mode_equals_forward_mode_on_a_tiny_run(tiny_run):
    """Reverse mode (one pullback per measure, `jax.vjp`) against forward mode (one tangent per parameter,
    `jax.jvp`) on the same function, `smooth_response` over a 0.3 s run of a tiny system (`tiny_run`), the
    vehicle's linearisation about steady curving differentiated with the run: every entry of the 6 x 3
    Jacobian to 1e-8 of the largest entry of its row (measured: 7.5e-13). The compile time does not shrink
    with the run (the steps are a scan): about 2 minutes of this suite's time (at the suite's XLA level 0,
    `conftest.py`), the one test of the reverse path that `mode="auto"` takes above 6 parameters."""
    f, theta = tiny_run
    eye_p, eye_m = jnp.eye(theta.shape[0]), jnp.eye(len(MEASURES))
    fwd = jax.jit(lambda th, v: jax.jvp(f, (th,), (v,))[1])
    rev = jax.jit(lambda th, c: jax.vjp(f, th)[1](c)[0])
    J_fwd = np.stack([np.asarray(fwd(theta, eye_p[j])) for j in range(theta.shape[0])], axis=1)
    J_rev = np.stack([np.asarray(rev(theta, eye_m[i])) for i in range(len(MEASURES))])
    assert J_fwd.shape == J_rev.shape == (len(MEASURES), theta.shape[0])
    assert np.all(np.isfinite(J_fwd)) and np.all(np.abs(J_fwd).max(axis=1) > 0)
    scale = np.abs(J_fwd).max(axis=1, keepdims=True)
    err = np.abs(J_rev - J_fwd) / scale
    assert err.max() < 1e-8, err
