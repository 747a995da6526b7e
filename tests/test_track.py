"""Track stage: spectra against the table and formulas, sample variance against the integral of S,
analytic derivatives against finite differences, rail combination, curve geometry."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

import vbi_jax  # noqa: F401  (float64)
from vbi_jax import GRAVITY
from vbi_jax._errors import VbiInputError
from vbi_jax.track import (
    COMPONENTS,
    Track,
    balance_speed,
    german_spectrum,
    german_spectrum_parameters,
    irregularity_at,
    rail_irregularities,
    sample_irregularity,
    stack_irregularities,
    unbalanced_acceleration,
)

from helpers import rel_err


def test_spectrum_constants_match_table():
    low, high = german_spectrum_parameters("low"), german_spectrum_parameters("high")
    assert low["Av"] == 4.032e-7 and high["Av"] == 1.080e-6  # not swapped
    assert low["Aa"] == 2.119e-7 and high["Aa"] == 6.125e-7
    assert low["Ag"] == 5.32e-8 and high["Ag"] == 1.032e-7
    for c in (low, high):
        assert (c["Wc"], c["Wr"], c["Ws"]) == (0.8246, 0.0206, 0.4380)


@pytest.mark.parametrize("W", [0.05, 0.5, 3.0])
def test_spectrum_functions_equal_formulas(W):
    Av, Aa, Ag, Wc, Wr, Ws = 1.080e-6, 6.125e-7, 1.032e-7, 0.8246, 0.0206, 0.4380
    base = Wc**2 / ((W**2 + Wr**2) * (W**2 + Wc**2))
    ref = dict(
        vertical=Av * base,
        alignment=Aa * base,
        cross_level=Av / 0.75**2 * base * W**2 / (W**2 + Ws**2),
        gauge=Ag * base * W**2 / (W**2 + Ws**2),
    )
    for comp, value in ref.items():
        assert rel_err(german_spectrum(comp, "high")(W), value) < 1e-13


def test_bad_names_raise():
    with pytest.raises(VbiInputError, match="spectrum"):
        sample_irregularity(0, spectrum="medium")
    with pytest.raises(VbiInputError, match="component"):
        german_spectrum("twist")
    with pytest.raises(VbiInputError, match="wavelength"):
        sample_irregularity(0, wavelength_min=100.0)
    with pytest.raises(VbiInputError, match="n_terms"):
        sample_irregularity(0, n_terms=0)


# contact_and_track.md, German high-speed spectra, low interference (A in m rad, W in rad/m), written here
_LOW = dict(Av=4.032e-7, Aa=2.119e-7, Ag=5.32e-8, Wc=0.8246, Wr=0.0206, Ws=0.4380)


def _spectrum_low(component, W):
    c = _LOW
    base = c["Wc"] ** 2 / ((W**2 + c["Wr"] ** 2) * (W**2 + c["Wc"] ** 2))
    ws = W**2 / (W**2 + c["Ws"] ** 2)
    return {
        "vertical": c["Av"] * base,
        "alignment": c["Aa"] * base,
        "cross_level": c["Av"] / 0.75**2 * base * ws,
        "gauge": c["Ag"] * base * ws,
    }[component]


def test_sample_variance_equals_integral_of_spectrum():
    """Variances of r, r' and r'' of a sample over one full period of its difference frequencies against the
    spectral moments integral W^(2k) S(W) dW over the sampled band (k = 0, 1, 2), by quadrature of the
    spectrum written from the reference document: to 1 % for r, 3 % for the derivatives (r'' weighs the
    band's short-wave end, where S ~ W^-4 makes W^4 S flat)."""
    n = 512
    W_l, W_u = 2 * np.pi / 80.0, 2 * np.pi / 1.0
    dW = (W_u - W_l) / n
    # one full period of the difference frequencies m dW, 4 points per shortest wavelength (no aliasing to 0)
    s = jnp.arange(0.0, 2 * np.pi / dW, 0.25)

    @jax.jit
    def variances(irr):
        one = lambda x: jnp.stack([getattr(irregularity_at(irr, x), c) for c in COMPONENTS])  # noqa: E731  (4, 3)
        return jnp.var(jax.lax.map(one, s, batch_size=256), axis=0)

    moments = np.array(
        [
            [
                quad(lambda W: W ** (2 * k) * _spectrum_low(c, W), W_l, W_u, limit=400, points=[0.0206, 0.438, 0.8246])[
                    0
                ]
                for k in range(3)
            ]
            for c in COMPONENTS
        ]
    )
    for seed in (1, 2, 3):
        irr = sample_irregularity(seed, "low", n_terms=n, wavelength_min=1.0, wavelength_max=80.0)
        var = np.asarray(variances(irr))  # (4 components, r / r' / r'')
        print(seed, np.round(var / moments, 4))
        # measured ratios 0.996 to 1.000 for r with these seeds
        np.testing.assert_allclose(var[:, 0] / moments[:, 0], 1.0, atol=0.01)
        np.testing.assert_allclose(var[:, 1:] / moments[:, 1:], 1.0, atol=0.03)
        # the vertical profile of the low spectrum over 1-80 m has a standard deviation of about 2.07 mm
        assert 2.0e-3 < np.sqrt(var[0, 0]) < 2.15e-3


def test_analytic_derivatives_match_finite_differences():
    irr = sample_irregularity(7, "high", n_terms=256)
    h = 1e-3
    for s0 in (0.0, 13.7, 250.3):
        v0, vp, vm = (irregularity_at(irr, s0 + d) for d in (0.0, h, -h))
        for comp in COMPONENTS:
            a0, ap, am = (np.asarray(getattr(v, comp)) for v in (v0, vp, vm))
            fd1 = (ap[0] - am[0]) / (2 * h)
            fd2 = (ap[0] - 2 * a0[0] + am[0]) / h**2
            fd2b = (ap[1] - am[1]) / (2 * h)
            scale1 = np.sum(np.abs(irr.amplitudes) * irr.wavenumbers, axis=-1).max()
            assert abs(a0[1] - fd1) < 1e-5 * scale1 + 1e-6 * abs(a0[1])
            assert abs(a0[2] - fd2b) < 1e-4 * abs(a0[2]) + 1e-9
            assert abs(a0[2] - fd2) < 1e-3 * abs(a0[2]) + 1e-8
    # and jax.grad of the value agrees with the analytic derivative
    g = jax.grad(lambda s: irregularity_at(irr, s).vertical[0])(13.7)
    assert rel_err(g, irregularity_at(irr, 13.7).vertical[1]) < 1e-10


def test_rail_combination_and_zero_track():
    irr = sample_irregularity(3, "low", n_terms=128)
    s = jnp.array([0.0, 5.0, 11.0])
    v = irregularity_at(irr, s)
    left, right = rail_irregularities(irr, s)
    assert left.shape == (3, 2, 3)
    np.testing.assert_allclose(left[:, 0], v.alignment + v.gauge / 2, rtol=1e-14)
    np.testing.assert_allclose(right[:, 0], v.alignment - v.gauge / 2, rtol=1e-14)
    np.testing.assert_allclose(left[:, 1], v.vertical + 0.75 * v.cross_level, rtol=1e-14)
    np.testing.assert_allclose(right[:, 1], v.vertical - 0.75 * v.cross_level, rtol=1e-14)
    # gauge = left - right, cross level = height difference / (2 b)
    np.testing.assert_allclose(left[:, 0] - right[:, 0], v.gauge, rtol=1e-12)
    np.testing.assert_allclose((left[:, 1] - right[:, 1]) / 1.5, v.cross_level, rtol=1e-12)
    zl, zr = rail_irregularities(None, 3.0)
    assert zl.shape == (2, 3) and not np.any(np.asarray(zl)) and not np.any(np.asarray(zr))
    # vmappable and jittable over s
    vl = jax.jit(jax.vmap(lambda x: rail_irregularities(irr, x)[0]))(s)
    np.testing.assert_allclose(vl, left, rtol=1e-10, atol=1e-15)
    # only the chosen components, scaled
    only_v = sample_irregularity(3, "low", n_terms=128, components=("vertical",), scale=2.0)
    w = irregularity_at(only_v, s)
    np.testing.assert_allclose(w.vertical, 2 * v.vertical, rtol=1e-12)
    assert not np.any(np.asarray(w.gauge))


def test_track_geometry():
    t = Track.curve(radius=750.0, cant=0.105)
    assert float(t.curvature) == 1 / 750.0 and float(Track.curve(750.0, turns="right").curvature) == -1 / 750.0
    v_b = balance_speed(t)
    assert rel_err(v_b, np.sqrt(GRAVITY * 750.0 * np.tan(0.105))) < 1e-14
    assert 27.0 < float(v_b) < 28.5  # about 100 km/h, so 120 km/h runs with cant deficiency
    assert abs(float(unbalanced_acceleration(t, v_b))) < 1e-12 * GRAVITY / np.cos(0.105) + 1e-12
    a = unbalanced_acceleration(t, 33.33)
    assert rel_err(a, 33.33**2 / 750 * np.cos(0.105) - GRAVITY * np.sin(0.105)) < 1e-14
    s = Track.straight()
    assert float(s.curvature) == 0.0 and float(balance_speed(s)) == 0.0 and np.isinf(float(s.radius))
    with pytest.raises(VbiInputError, match="radius"):
        Track.curve(radius=-5.0)
    with pytest.raises(VbiInputError, match="cant"):
        Track.curve(cant=0.5)


def test_stacked_samples_vmap_like_single_ones():
    samples = [sample_irregularity(seed, "low", n_terms=64) for seed in (4, 5, 6)]
    stacked = stack_irregularities(samples)
    s = jnp.array([1.0, 2.5, 40.0])
    got = jax.jit(jax.vmap(lambda irr: rail_irregularities(irr, s)[1]))(stacked)
    for i, irr in enumerate(samples):
        np.testing.assert_allclose(got[i], rail_irregularities(irr, s)[1], rtol=1e-10, atol=1e-15)
    # different seeds give different, independent-phase samples
    assert not np.allclose(got[0], got[1])
    with pytest.raises(VbiInputError, match="n_terms"):
        stack_irregularities([samples[0], sample_irregularity(4, "low", n_terms=32)])
    # a track with an irregularity is a pytree that jit accepts
    t = Track.curve(irregularity=samples[0])
    assert rel_err(jax.jit(balance_speed)(t), balance_speed(t)) < 1e-15


def test_grid_cosine_sums_equal_the_direct_sums():
    # the tabulation's blocked complex products against the cosine sums point by point
    import jax.numpy as jnp

    from vbi_jax.track import sample_irregularity
    from vbi_jax.track._irregularity import _cosine_sums, _cosine_sums_grid

    irr = sample_irregularity(5, spectrum="high")
    s0, ds, n = -123.4, 0.05, 1000  # not a multiple of the block
    fast = _cosine_sums_grid(irr, s0, ds, n)
    ref = np.asarray(_cosine_sums(irr, jnp.asarray(s0 + ds * np.arange(n))))
    assert fast.shape == ref.shape
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-11 * float(np.max(np.abs(ref))))


def test_tabulated_irregularity_matches_cosine_sums():
    # the quintic Hermite table against the analytic cosine sums (an independent evaluation), off-grid
    import numpy as np
    from vbi_jax.track import irregularity_at, sample_irregularity, tabulate_irregularity

    irr = sample_irregularity(4, spectrum="high", n_terms=512)
    tab = tabulate_irregularity(irr, -50.0, 150.0, ds=0.05)
    s = np.linspace(-49.97, 149.93, 3001)
    a = irregularity_at(irr, s)
    b = irregularity_at(tab, s)
    for f in ("vertical", "alignment", "cross_level", "gauge"):
        va, vb = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        for d in range(3):
            scale = np.max(np.abs(va[:, d]))
            assert np.max(np.abs(va[:, d] - vb[:, d])) < 1e-5 * scale, (f, d)
    # zero outside the table
    out = irregularity_at(tab, np.array([-60.0, 200.0]))
    assert float(np.abs(np.asarray(out.vertical)).max()) == 0.0


def test_tapered_table_is_the_product_with_a_smoothstep():
    import numpy as np
    from vbi_jax.track import irregularity_at, sample_irregularity, tabulate_irregularity

    irr = sample_irregularity(2, n_terms=256)
    tab = tabulate_irregularity(irr, 0.0, 100.0, ds=0.05, taper_start=10.0, taper_length=20.0)
    s = np.array([5.0, 12.3, 20.0, 27.7, 45.0])
    x = np.clip((s - 10.0) / 20.0, 0, 1)
    w = 10 * x**3 - 15 * x**4 + 6 * x**5
    a = np.asarray(irregularity_at(irr, s).vertical)[:, 0]
    b = np.asarray(irregularity_at(tab, s).vertical)[:, 0]
    np.testing.assert_allclose(b, w * a, atol=1e-9)
    # r' of the table is the derivative of r (central differences of the table itself)
    h = 1e-4
    sm = np.array([15.0, 25.0])
    d = (
        np.asarray(irregularity_at(tab, sm + h).vertical)[:, 0]
        - np.asarray(irregularity_at(tab, sm - h).vertical)[:, 0]
    ) / (2 * h)
    np.testing.assert_allclose(np.asarray(irregularity_at(tab, sm).vertical)[:, 1], d, rtol=1e-4, atol=1e-9)
