"""The checks behind the vehicle verification cases (lateral creepage over the rail's material point, the
gravitational stiffness): that they can fail, and the hand calculation's own numbers."""

from __future__ import annotations

import numpy as np
import pytest

import vbi_jax.verify as verify


# every case also runs, and must pass, in tests/test_verify.py (the suite of `vbi-jax verify`)


def test_inclined_rail_with_the_slope_counted_twice_would_fail():
    """The check can fail: the creepage with the rail's slope counted twice, (y' - y_R' s') / s' - psi =
    -theta, is 1e6 times the case's tolerance on the lateral creepage."""
    theta = 1e-3
    r = verify.creepage_inclined_rail_case(theta)[0]
    assert theta > 1e5 * r.tolerance


def test_the_sway_hand_calculation_has_the_textbook_numbers():
    """The hand calculation itself: roll stiffness 1.4414 MN m/rad of the secondary suspension, less
    m g h1 = 0.2323 MN m/rad with gravity; the lower sway mode drops from 0.439 to 0.401 Hz."""
    from vbi_jax._constants import GRAVITY
    from vbi_jax.vehicle import VehicleParameters

    p = VehicleParameters()
    f0, fg = verify.car_sway_hand(p, 0.0), verify.car_sway_hand(p, GRAVITY)
    np.testing.assert_allclose(f0, [0.43896, 0.71460], rtol=1e-4)
    np.testing.assert_allclose(fg, [0.40072, 0.69927], rtol=1e-4)


def test_flange_default_smoothing_and_inclined_face():
    """The default smoothing leaves < 1 % of the static wheel load at the pure-rolling offset of the reference
    curve (r0 b / (lambda R) = 8.57 mm on R = 752.5 m, 0.53 mm inside the 9.1 mm clearance); a 0.5 mm
    smoothing would leave 2.7 kN there (6.3 kN at the clearance). The inclined face's upward reaction is
    |F| / tan(70 deg) = 0.364 |F|."""
    import jax.numpy as jnp

    from vbi_jax.contact import ContactParameters, flange_force
    from vbi_jax.vehicle import VehicleParameters
    from vbi_jax.vehicle._dynamics import tangential_forces
    from vbi_jax.track import Track
    from vbi_jax.vehicle import RailInput

    cp, p = ContactParameters(), VehicleParameters()
    y_pr = 0.43 * 0.75 / (0.05 * 752.5)
    P0 = float(p.nominal_wheel_load)
    left = abs(float(flange_force(y_pr, cp.flange_clearance, cp.flange_stiffness, cp.flange_smoothing)))
    assert left < 0.01 * P0
    old = abs(float(flange_force(y_pr, cp.flange_clearance, cp.flange_stiffness, 0.5e-3)))
    assert old > 2.5e3
    # a wheelset 2 mm into its right flange on straight track: the right wheel's flange pushes left and up
    from vbi_jax.vehicle import dofs

    q = jnp.zeros(38).at[dofs.wheelset_dof(0, "y")].set(-(float(cp.flange_clearance) + 2e-3))
    _, tf = tangential_forces(p, Track.straight(), q, jnp.zeros(38), RailInput.smooth(), 30.0, P0 + jnp.zeros(8))
    fl, fv = float(tf.flange[1]), float(tf.flange_vertical[1])
    assert fl == pytest.approx(float(cp.flange_stiffness) * 2e-3, rel=1e-3)
    assert fv == pytest.approx(fl / np.tan(np.deg2rad(70.0)), rel=1e-12)
