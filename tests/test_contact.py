"""Contact stage against closed forms, Kalker's table and the worked example of contact_and_track.md."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import vbi_jax  # noqa: F401  (float64)
from vbi_jax._errors import VbiInputError
from vbi_jax.contact import (
    KALKER_TABLE_NU025,
    ContactParameters,
    KalkerCoefficients,
    contact_angle,
    creep_forces,
    flange_force,
    hertz_ellipse,
    kalker_coefficients,
    kalker_from_load,
    kalker_table_values,
    rolling_radius,
    she_saturation,
    to_paper_numbering,
)
from vbi_jax.contact._hertz import _complete_elliptic

from helpers import SHARED, rel_err

P = ContactParameters()
K70 = kalker_from_load(70e3, P)
_creep70 = jax.jit(lambda xi, N: creep_forces(xi, N, K70, 0.3))


# --- Hertz ---------------------------------------------------------------------------------------------


def test_elliptic_integrals_match_scipy():
    m = np.array([0.0, 0.1, 0.5, 0.9, 0.999])
    K, E = _complete_elliptic(jnp.asarray(m))
    np.testing.assert_allclose(K, sp.ellipk(m), rtol=1e-12)
    np.testing.assert_allclose(E, sp.ellipe(m), rtol=1e-12)


def test_hertz_worked_example():
    a, b = hertz_ellipse(70e3, 0.43, 0.30, 206e9, 0.25)
    assert rel_err(a, 6.25e-3) < 0.01
    assert rel_err(b, 4.92e-3) < 0.01
    assert rel_err(a / b, 1.27) < 0.01


def test_hertz_equal_curvature_closed_form():
    N, R, E, nu = 50e3, 0.5, 206e9, 0.25
    a, b = hertz_ellipse(N, R, R, E, nu)
    E_star = E / (2 * (1 - nu**2))
    R_star = R  # 1/R* = A + B = 1/(2R) + 1/(2R): crossed cylinders of equal radius act as a sphere on a plane
    ref = (3 * N * R_star / (4 * E_star)) ** (1 / 3)
    assert rel_err(a, ref) < 1e-10 and rel_err(b, ref) < 1e-10


def test_hertz_scaling_and_orientation_and_gradient():
    a1, b1 = hertz_ellipse(10e3)
    a8, b8 = hertz_ellipse(80e3)
    assert rel_err(a8 / a1, 2.0) < 1e-10 and rel_err(b8 / b1, 2.0) < 1e-10  # N^(1/3)
    # swapping the radii swaps the axes
    a, b = hertz_ellipse(70e3, 0.30, 0.43)
    assert rel_err(a, 4.92e-3) < 0.01 and rel_err(b, 6.25e-3) < 0.01
    # gradient with respect to the wheel radius against central differences
    g = jax.grad(lambda r: hertz_ellipse(70e3, r)[1])(0.43)
    h = 1e-5
    fd = (hertz_ellipse(70e3, 0.43 + h)[1] - hertz_ellipse(70e3, 0.43 - h)[1]) / (2 * h)
    assert rel_err(g, fd) < 1e-6


# --- Kalker --------------------------------------------------------------------------------------------


def test_kalker_worked_example():
    assert rel_err(K70.f11, 11.1e6) < 0.02
    assert rel_err(K70.f22, 10.2e6) < 0.02
    assert rel_err(K70.f23, 25.0e3) < 0.02
    assert rel_err(K70.f33, 80.0) < 0.02


def reference_kalker_table():
    """Kalker's table (nu = 0.25) as printed in reference/contact_and_track.md, parsed from the file: the
    semi-axis ratios a/b of its rows (19,) and (C11, C22, C23, C33) (19, 4). Skips when the reference
    material (../shared/reference) is not on this machine."""
    path = SHARED / "reference" / "contact_and_track.md"
    if not path.is_file():
        pytest.skip(f"{path} is not present on this machine")
    ratios, rows, inside, inverse = [], [], False, False
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not inside:
            inside = line.startswith("|") and cells[:5] == ["g", "C11", "C22", "C23", "C33"]
            continue
        if not line.startswith("|"):
            break
        if set(cells[0]) <= set("-: "):
            continue  # the header's rule
        label = cells[0]
        if "=" in label:
            name, label = (x.strip() for x in label.split("="))
            inverse = {"a/b": False, "b/a": True}[name]
        g = float(label)
        ratios.append(1.0 / g if inverse else g)
        rows.append([float(c) for c in cells[1:5]])
    assert len(rows) == 19, "expected the 19 rows a/b = 0.1 ... 1.0, b/a = 0.9 ... 0.1"
    return np.array(ratios), np.array(rows)


def test_kalker_table_equals_the_reference_document():
    ratios, table = reference_kalker_table()
    np.testing.assert_array_equal(KALKER_TABLE_NU025, table)  # the same printed decimals
    # the interpolant passes through every row of the document, at the row's own a/b
    np.testing.assert_allclose(kalker_table_values(jnp.asarray(ratios)), table, rtol=1e-12)
    # and between rows it is linear in the table's abscissa (a/b up to 1, 2 - b/a beyond)
    mid = kalker_table_values(0.55)
    np.testing.assert_allclose(mid, 0.5 * (table[4] + table[5]), rtol=1e-12)


def test_kalker_table_points():
    _, table = reference_kalker_table()
    k = kalker_coefficients(4e-3, 4e-3, 80e9)  # a = b: the a/b = 1.0 row
    c11, _, c23, c33 = table[9]
    ab = 16e-6
    assert rel_err(k.f11, 80e9 * ab * c11) < 1e-12
    assert rel_err(k.f23, 80e9 * ab**1.5 * c23) < 1e-12
    assert rel_err(k.f33, 80e9 * ab**2 * c33) < 1e-12
    k2 = kalker_coefficients(4e-3, 2e-3, 80e9)  # a/b = 2: the b/a = 0.5 row
    np.testing.assert_allclose([k2.f11 / (80e9 * 8e-6), k2.f22 / (80e9 * 8e-6)], table[14, :2], rtol=1e-12)


def test_kalker_rejects_other_poisson_ratio():
    with pytest.raises(VbiInputError, match="nu"):
        kalker_coefficients(4e-3, 4e-3, 80e9, nu=0.3)


def test_paper_numbering_mapping():
    k = KalkerCoefficients(f11=jnp.array(1.0), f22=jnp.array(2.0), f23=jnp.array(3.0), f33=jnp.array(4.0))
    d = to_paper_numbering(k)
    assert {key: float(v) for key, v in d.items()} == dict(f33=1.0, f11=2.0, f12=3.0, f22=4.0)
    # paper Eq. (18): lambda = eps [-f33 xi_x, -f11 xi_y - f12 xi_psi, f12 xi_y - f22 xi_psi] is our law
    xi = jnp.array([1e-7, -2e-7, 3e-6])
    F = creep_forces(xi, 70e3, K70, 0.3)
    p = to_paper_numbering(K70)
    lin = jnp.array([-p["f33"] * xi[0], -p["f11"] * xi[1] - p["f12"] * xi[2], p["f12"] * xi[1] - p["f22"] * xi[2]])
    beta = jnp.hypot(lin[0], lin[1]) / (0.3 * 70e3)
    np.testing.assert_allclose(F, lin * (1 - beta / 3 + beta**2 / 27), rtol=1e-6)


def test_parameters_validate():
    assert rel_err(P.G, 206e9 / 2.5) < 1e-15
    P.validate()
    for bad in (dict(mu=-0.1), dict(nu=0.6), dict(E=0.0), dict(flange_smoothing=8e-3), dict(wheel_radius=float("nan"))):
        with pytest.raises(VbiInputError):
            ContactParameters(**bad).validate()


# --- Shen-Hedrick-Elkins -------------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [0.1, 1.0, 2.9, 3.0, 3.1, 10.0])
def test_she_equals_formula(beta):
    ref = (beta - beta**2 / 3 + beta**3 / 27) / beta if beta <= 3 else 1 / beta
    assert rel_err(she_saturation(beta), ref) < 1e-14


def test_she_gradients_finite_and_continuous():
    assert float(she_saturation(0.0)) == 1.0
    d = jax.grad(she_saturation)
    assert rel_err(d(0.0), -1 / 3) < 1e-14
    assert rel_err(d(3.0), -1 / 9) < 1e-14
    assert rel_err(d(3.0 + 1e-9), -1 / 9) < 1e-7  # C1 across beta = 3
    assert np.isfinite(float(jax.grad(jax.grad(she_saturation))(3.0)))


@settings(max_examples=60, deadline=None)
@given(
    xi_x=st.floats(-0.05, 0.05),
    xi_y=st.floats(-0.05, 0.05),
    xi_sp=st.floats(-2.0, 2.0),
    N=st.floats(-1e4, 2e5),
)
def test_creep_force_within_friction_limit(xi_x, xi_y, xi_sp, N):
    F = np.asarray(_creep70(jnp.array([xi_x, xi_y, xi_sp]), N))
    assert np.all(np.isfinite(F))
    assert np.hypot(F[0], F[1]) <= 0.3 * max(N, 0.0) * (1 + 1e-12) + 1e-9


def test_creep_small_creepage_is_linear_kalker():
    xi = jnp.array([1e-6, -1e-6, 1e-5])
    F = creep_forces(xi, 70e3, K70, 0.3)
    lin = np.array([-K70.f11 * 1e-6, K70.f22 * 1e-6 - K70.f23 * 1e-5, -K70.f23 * 1e-6 - K70.f33 * 1e-5])
    # eps = 1 - beta/3 + ..., beta = |F| / (mu N) ~ 7e-4 here
    np.testing.assert_allclose(F, lin, rtol=5e-4)


def _she_reference(lin, mu, N):
    """contact_and_track.md: beta = |(F_x, F_y)| / (mu N) of the linear forces, epsilon = (beta - beta^2/3 +
    beta^3/27) / beta for beta <= 3, 1 / beta beyond; all three components (F_x, F_y, M_z) times epsilon."""
    beta = np.hypot(lin[0], lin[1]) / (mu * N)
    eps = (beta - beta**2 / 3 + beta**3 / 27) / beta if beta <= 3 else 1 / beta
    return eps * lin, beta


@pytest.mark.parametrize("beta", [0.5, 1.5, 2.5])
@pytest.mark.parametrize(
    "direction",
    [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 30.0), (0.4, -1.0, -20.0)],
    ids=["lateral", "spin", "lateral+spin", "all"],
)
def test_creep_saturation_at_intermediate_beta_with_spin(beta, direction):
    """Shen-Hedrick-Elkins at beta = 0.5, 1.5, 2.5 (the saturation's curved part) with lateral and spin
    creepage, M_z included: the creepage is scaled so that the linear Kalker forces (Kalker numbering,
    written here: F_x = -f11 xi_x, F_y = -f22 xi_y - f23 xi_spin, M_z = f23 xi_y - f33 xi_spin) have exactly
    this beta, and the law must return epsilon(beta) times them."""
    N, mu = 70e3, 0.3
    f11, f22, f23, f33 = (float(getattr(K70, n)) for n in ("f11", "f22", "f23", "f33"))

    def linear(xi):
        return np.array([-f11 * xi[0], -f22 * xi[1] - f23 * xi[2], f23 * xi[1] - f33 * xi[2]])

    d = np.array(direction) * 1e-4  # xi_spin in 1/m
    xi = d * beta / _she_reference(linear(d), mu, N)[1]
    ref, b = _she_reference(linear(xi), mu, N)
    assert b == pytest.approx(beta, rel=1e-12)
    got = np.asarray(_creep70(jnp.asarray(xi), N))
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    assert abs(got[2]) > 0.0  # M_z is there (lateral or spin creepage) and saturated alike
    # the friction circle is not reached below beta = 3: |F| = mu N (beta - beta^2/3 + beta^3/27)
    assert np.hypot(got[0], got[1]) == pytest.approx(mu * N * (beta - beta**2 / 3 + beta**3 / 27), rel=1e-9)


def test_creep_full_slip_and_direction():
    # large longitudinal creepage: fully sliding, |F| -> mu N, opposing the creepage
    F = creep_forces(jnp.array([0.2, 0.0, 0.0]), 70e3, K70, 0.3)
    beta = K70.f11 * 0.2 / (0.3 * 70e3)
    assert rel_err(-F[0], 0.3 * 70e3) < 1e-9  # eps = 1/beta -> mu N+ (N+ = N - 1 N^2 / N)
    assert beta > 3
    # beta exactly at 3: |F| = mu N (1 - 1 + 1/3) * 3
    xi3 = 3 * 0.3 * 70e3 / K70.f11
    F3 = creep_forces(jnp.array([xi3, 0.0, 0.0]), 70e3, K70, 0.3)
    assert rel_err(-F3[0], 0.3 * 70e3) < 1e-9


def test_creep_gradients_finite_and_lifted_wheel_zero():
    f = lambda xi, N: jnp.sum(creep_forces(xi, N, K70, 0.3) ** 2)  # noqa: E731
    grad = jax.jit(jax.grad(f, argnums=(0, 1)))
    g0 = grad(jnp.zeros(3), 70e3)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in g0)
    xi3 = 3 * 0.3 * 70e3 / K70.f11
    g3 = grad(jnp.array([xi3, 0.0, 0.0]), 70e3)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in g3)
    for N in (0.0, -500.0):
        F = creep_forces(jnp.array([0.01, 0.01, 0.1]), N, K70, 0.3)
        assert np.all(np.asarray(F) == 0.0)
        gN = grad(jnp.array([0.01, 0.01, 0.1]), N)
        assert all(np.all(np.isfinite(np.asarray(x))) for x in gN)
    # vmapped over four wheels with per-wheel coefficients
    k4 = kalker_from_load(jnp.array([60e3, 70e3, 80e3, 90e3]), P)
    F4 = jax.vmap(lambda xi, N, k: creep_forces(xi, N, k, 0.3))(jnp.full((4, 3), 1e-3), jnp.full(4, 70e3), k4)
    assert F4.shape == (4, 3) and np.all(np.diff(np.asarray(-F4[:, 0])) > 0)


# --- flange and geometry -------------------------------------------------------------------------------


def _flange_piecewise(y, d, k):
    return np.where(y > d, -k * (y - d), np.where(y < -d, -k * (y + d), 0.0))


def test_flange_matches_piecewise_within_bound():
    d, k, w = 9.1e-3, 1.823e7, 0.5e-3
    y = np.linspace(-0.03, 0.03, 6001)
    F = np.asarray(flange_force(jnp.asarray(y), d, k, w))
    err = np.abs(F - _flange_piecewise(y, d, k))
    bound = k * w * np.log(2)
    assert err.max() < bound
    assert err.max() > 0.99 * k * w * np.log(2)  # the bound is tight at the corners
    far = np.minimum(np.abs(y - d), np.abs(y + d)) > 5 * w
    dist = np.minimum(np.abs(y - d), np.abs(y + d))
    assert np.all(err[far] <= k * w * np.exp(-dist[far] / w) * 1.01 + 1e-9)
    assert float(flange_force(0.0, d, k, w)) == 0.0
    # restoring: opposite to the displacement
    assert float(flange_force(0.02, d, k, w)) < 0 < float(flange_force(-0.02, d, k, w))
    assert rel_err(flange_force(0.02, d, k, w), -k * (0.02 - d)) < 1e-6


def test_flange_gradients_finite():
    d, k, w = 9.1e-3, 1.823e7, 0.5e-3
    g = np.asarray(jax.vmap(jax.grad(lambda y: flange_force(y, d, k, w)))(jnp.array([-0.02, -d, 0.0, d, 0.02])))
    assert np.all(np.isfinite(np.asarray(g)))
    np.testing.assert_allclose(g[[0, 4]], -k, rtol=1e-8)
    np.testing.assert_allclose(g[[1, 3]], -k / 2, rtol=1e-6)  # half the spring at the corner
    assert abs(float(g[2])) < 1e-6 * k


def test_rolling_radius_and_contact_angle():
    y = 4e-3
    assert rel_err(rolling_radius(y, "left", P), 0.43 + 0.05 * y) < 1e-15
    assert rel_err(rolling_radius(y, "right", P), 0.43 - 0.05 * y) < 1e-15
    r = rolling_radius(jnp.array([y, y]), jnp.array([1.0, -1.0]), P)
    # wheelset displaced left: left wheel rolls on a larger radius, difference 2 * conicity * y
    assert rel_err(r[0] - r[1], 2 * 0.05 * y) < 1e-10
    assert float(contact_angle("left", P)) == 0.05
    with pytest.raises(VbiInputError):
        rolling_radius(y, "middle", P)


def test_kalker_load_scaling_under_jit():
    # a, b ~ N^(1/3) at a fixed axis ratio: f11, f22 ~ N^(2/3), f23 ~ N, f33 ~ N^(4/3)
    names, powers = ("f11", "f22", "f23", "f33"), np.array([2 / 3, 2 / 3, 1.0, 4 / 3])
    f = jax.jit(lambda N: jnp.stack([getattr(kalker_from_load(N, P), n) for n in names]))
    ref = np.array([float(getattr(K70, n)) for n in names])
    np.testing.assert_allclose(jax.jacfwd(f)(70e3), powers * ref / 70e3, rtol=1e-9)
    np.testing.assert_allclose(f(140e3), ref * 2**powers, rtol=1e-9)
