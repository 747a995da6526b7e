"""Track irregularities: German high-speed spectra and the spectral representation method."""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._errors import VbiInputError, check_positive

COMPONENTS = ("vertical", "alignment", "cross_level", "gauge")

# German high-speed spectra (contact_and_track.md): A in m rad, W in rad/m.
GERMAN_SPECTRA = {
    "low": dict(Av=4.032e-7, Aa=2.119e-7, Ag=5.32e-8, Wc=0.8246, Wr=0.0206, Ws=0.4380),
    "high": dict(Av=1.080e-6, Aa=6.125e-7, Ag=1.032e-7, Wc=0.8246, Wr=0.0206, Ws=0.4380),
}
# Half gauge (m) by which the cross-level spectrum is normalised (rad^2/(rad/m)).
SPECTRUM_HALF_GAUGE = 0.75


def german_spectrum_parameters(spectrum: str = "low") -> dict[str, float]:
    """The constants Av, Aa, Ag (m rad) and Wc, Wr, Ws (rad/m) of the German high-speed spectrum
    `spectrum` ("low" or "high" interference)."""
    if spectrum not in GERMAN_SPECTRA:
        raise VbiInputError(
            f"unknown spectrum {spectrum!r}; expected one of {sorted(GERMAN_SPECTRA)}", field="spectrum"
        )
    return dict(GERMAN_SPECTRA[spectrum])


def german_spectrum(component: str, spectrum: str = "low") -> Callable[[ArrayLike], Array]:
    """One-sided German high-speed spectrum S(W) of `component` as a callable of the wavenumber W (rad/m).

    - vertical: Av Wc^2 / ((W^2 + Wr^2)(W^2 + Wc^2)), m^2/(rad/m);
    - alignment: Aa Wc^2 / ((W^2 + Wr^2)(W^2 + Wc^2)), m^2/(rad/m);
    - cross_level: (Av / b^2) Wc^2 W^2 / ((W^2 + Wr^2)(W^2 + Wc^2)(W^2 + Ws^2)), rad^2/(rad/m), b = 0.75 m;
    - gauge: Ag Wc^2 W^2 / ((W^2 + Wr^2)(W^2 + Wc^2)(W^2 + Ws^2)), m^2/(rad/m).

    One-sided: the variance of the profile is the integral of S over W > 0.

    Arguments:
        component: "vertical", "alignment", "cross_level" or "gauge".
        spectrum: "low" (default) or "high" interference.

    Returns:
        The callable S: W (rad/m, array-like) -> S(W), a JAX array of W's shape, in the units above. Raises
        `VbiInputError` for an unknown `component` or `spectrum`.
    """
    c = german_spectrum_parameters(spectrum)
    if component not in COMPONENTS:
        raise VbiInputError(f"unknown component {component!r}; expected one of {COMPONENTS}", field="component")
    Wc2, Wr2, Ws2 = c["Wc"] ** 2, c["Wr"] ** 2, c["Ws"] ** 2
    amplitude = {
        "vertical": c["Av"],
        "alignment": c["Aa"],
        "cross_level": c["Av"] / SPECTRUM_HALF_GAUGE**2,
        "gauge": c["Ag"],
    }[component]
    with_ws = component in ("cross_level", "gauge")

    def S(W):
        W2 = jnp.asarray(W, dtype=float) ** 2
        base = amplitude * Wc2 / ((W2 + Wr2) * (W2 + Wc2))
        return base * W2 / (W2 + Ws2) if with_ws else base

    return S


class Irregularity(eqx.Module):
    """A sample of the four track irregularities as cosine sums (spectral representation method).

    Each component c of `COMPONENTS` = (vertical, alignment, cross_level, gauge) is
    r_c(s) = sum_k amplitudes[c, k] cos(wavenumbers[c, k] s + phases[c, k]), with s the arc length (m).
    Components left out of the sample have zero amplitudes. Vertical, alignment and gauge are in m, cross
    level in rad.

    **Fields**: `wavenumbers` W_k (rad/m), `amplitudes` sqrt(2 S(W_k) dW) (m or rad), `phases` (rad), all of
    shape (4, n_terms); `half_gauge` b (m) by which the cross level turns into rail heights (static);
    `spectrum` and `components` (static, for the record).
    """

    wavenumbers: Float[Array, "*batch 4 n"]  # *batch: samples stacked by `stack_irregularities`
    amplitudes: Float[Array, "*batch 4 n"]
    phases: Float[Array, "*batch 4 n"]
    half_gauge: float = eqx.field(static=True, default=0.75)
    spectrum: str = eqx.field(static=True, default="low")
    components: tuple[str, ...] = eqx.field(static=True, default=COMPONENTS)

    @property
    def n_terms(self) -> int:
        return self.wavenumbers.shape[-1]


class IrregularityValue(eqx.Module):
    """The irregularities at one arc length: each field is `(r, r', r'')` with the s-derivatives (1/m, 1/m^2).

    `vertical`, `alignment`, `gauge` in m, `cross_level` in rad.
    """

    vertical: Float[Array, "*s 3"]
    alignment: Float[Array, "*s 3"]
    cross_level: Float[Array, "*s 3"]
    gauge: Float[Array, "*s 3"]


def sample_irregularity(
    seed: int,
    spectrum: str = "low",
    n_terms: int = 1024,
    wavelength_min: float = 1.0,
    wavelength_max: float = 80.0,
    components: tuple[str, ...] = COMPONENTS,
    scale: float = 1.0,
    half_gauge: float = 0.75,
) -> Irregularity:
    """Sample track irregularities from the German high-speed spectra (Shinozuka and Deodatis 1991).

    Wavenumbers W_k = W_l + (k - 1/2) dW, dW = (W_u - W_l) / n_terms, with W_l = 2 pi / `wavelength_max`,
    W_u = 2 pi / `wavelength_min` (m); amplitudes sqrt(2 S(W_k) dW) * `scale`; phases independent uniform on
    [0, 2 pi) from `numpy.random.default_rng(seed)`. The variance of each component is then
    sum_k S(W_k) dW, the integral of the one-sided S over the window. The sample repeats after about
    2 pi / dW (m): raise `n_terms` for longer tracks. Set-up (NumPy), not jittable.

    Arguments:
        seed: the seed of `numpy.random.default_rng` that draws the phases.
        spectrum: "low" (default) or "high" interference.
        n_terms: the number of cosines per component.
        wavelength_min, wavelength_max: the window of wavelengths (m), 1 m to 80 m by default.
        components: those of "vertical", "alignment", "cross_level", "gauge" sampled (default all four; one
            name may be given as a string); the others get zero amplitudes.
        scale: the factor on all amplitudes (>= 0; 1: the spectrum as it is).
        half_gauge: b (m), which converts cross level to rail heights in `rail_irregularities`.

    Returns:
        The `Irregularity`, arrays of shape (4, n_terms). Raises `VbiInputError` for an unknown `spectrum` or
        component, `n_terms` not a positive integer, wavelengths not finite and > 0 or not
        `wavelength_min < wavelength_max`, a negative `scale` or a `half_gauge` not > 0.
    """
    german_spectrum_parameters(spectrum)
    if isinstance(components, str):
        components = (components,)
    for c in components:
        if c not in COMPONENTS:
            raise VbiInputError(f"unknown component {c!r}; expected some of {COMPONENTS}", field="components")
    if not isinstance(n_terms, (int, np.integer)) or n_terms < 1:
        raise VbiInputError(f"expected a positive integer, got {n_terms!r}", field="n_terms")
    lmin = check_positive(wavelength_min, "wavelength_min")
    lmax = check_positive(wavelength_max, "wavelength_max")
    if not lmin < lmax:
        raise VbiInputError(
            f"expected wavelength_min < wavelength_max, got {lmin!r} >= {lmax!r}", field="wavelength_min"
        )
    scale = check_positive(scale, "scale", allow_zero=True)
    half_gauge = check_positive(half_gauge, "half_gauge")
    W_l, W_u = 2.0 * np.pi / lmax, 2.0 * np.pi / lmin
    dW = (W_u - W_l) / n_terms
    W = W_l + (np.arange(n_terms) + 0.5) * dW
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(len(COMPONENTS), n_terms))
    amps = np.zeros((len(COMPONENTS), n_terms))
    for i, c in enumerate(COMPONENTS):
        if c in components:
            amps[i] = scale * np.sqrt(2.0 * np.asarray(german_spectrum(c, spectrum)(W)) * dW)
    return Irregularity(
        wavenumbers=jnp.asarray(np.broadcast_to(W, amps.shape).copy()),
        amplitudes=jnp.asarray(amps),
        phases=jnp.asarray(phases),
        half_gauge=half_gauge,
        spectrum=spectrum,
        components=tuple(components),
    )


def _cosine_sums(irr: Irregularity, s) -> Float[Array, "*s 4 3"]:
    s = jnp.asarray(s, dtype=float)[..., None, None]
    W, A = irr.wavenumbers, irr.amplitudes
    arg = W * s + irr.phases
    c, sn = jnp.cos(arg), jnp.sin(arg)
    r = jnp.sum(A * c, axis=-1)
    dr = -jnp.sum(A * W * sn, axis=-1)
    ddr = -jnp.sum(A * W * W * c, axis=-1)
    return jnp.stack([r, dr, ddr], axis=-1)


def _cosine_sums_grid(irr: Irregularity, s0: float, ds: float, n: int, block: int = 64) -> np.ndarray:
    """`_cosine_sums` on the uniform grid s0 + ds j, j < n (NumPy, set-up): (n, 4, 3). The grid is cut into
    blocks of `block` points; within a block starting at s_b, exp(i W (s_b + m ds)) = exp(i W s_b) exp(i W m ds),
    so each component is one complex matrix product (blocks x terms) @ (terms x block) instead of n x terms
    cosines and sines: about 15 times faster here, equal to 1e-13 (both factors are evaluated directly)."""
    W = np.asarray(irr.wavenumbers, dtype=float)  # (4, K)
    A = np.asarray(irr.amplitudes, dtype=float)
    ph = np.asarray(irr.phases, dtype=float)
    nb = -(-n // block)
    sb = s0 + ds * block * np.arange(nb)  # (nb,)
    E = np.exp(1j * W[:, :, None] * (ds * np.arange(block))[None, None, :])  # (4, K, block)
    out = np.empty((4, nb * block, 3))
    for c in range(4):
        U = A[c] * np.exp(1j * (W[c][None, :] * sb[:, None] + ph[c][None, :]))  # (nb, K)
        for d, f in enumerate((1.0, 1j * W[c], -W[c] * W[c])):
            out[c, :, d] = ((U * f) @ E[c]).real.reshape(-1)
    return np.moveaxis(out[:, :n], 0, 1)


class TabulatedIrregularity(eqx.Module):
    """An irregularity sample tabulated at set-up on a uniform grid for O(1) evaluation per point: per
    interval and component, the quintic Hermite polynomial matching (r, r', r'') of the cosine sums at both
    ends, so r, r' and r'' are continuous and agree with the sums to the interpolation error (of order
    (ds W_max)^6 relative; about 1e-7 at ds = 0.05 m and 1 m wavelengths). Zero outside [s0, s0 + n ds].

    Fields: `s0` (m), `ds` (m), `coefficients` (n, 4, 6) in powers of the local coordinate (m), and the
    static `half_gauge`, `spectrum`, `components` of the sample it came from. Build with
    `tabulate_irregularity`."""

    s0: Float[Array, ""]
    ds: Float[Array, ""]
    coefficients: Float[Array, "n 4 6"]
    half_gauge: float = eqx.field(static=True, default=0.75)
    spectrum: str = eqx.field(static=True, default="low")
    components: tuple[str, ...] = eqx.field(static=True, default=COMPONENTS)


def tabulate_irregularity(
    irr: Irregularity,
    s_min: float,
    s_max: float,
    ds: float = 0.05,
    *,
    taper_start: float | None = None,
    taper_length: float = 20.0,
) -> TabulatedIrregularity:
    """Tabulate `irr` over [s_min, s_max] (m) with step `ds` (m) (set-up, once).

    With `taper_start` (m), the sample is faded in by the C2 smoothstep w(x) = 10x^3 - 15x^4 + 6x^5,
    x = (s - taper_start) / taper_length, clipped to [0, 1] (the product rule carries w into r' and r''):
    zero irregularity before `taper_start`, the full sample after `taper_start + taper_length`. A train that
    starts on smooth rails then meets the irregularity without an initial jolt."""
    ds = check_positive(ds, "ds")
    if not s_max > s_min:
        raise VbiInputError(f"expected s_max > s_min, got [{s_min}, {s_max}]", field="s_max")
    n = int(np.ceil((s_max - s_min) / ds))
    grid = s_min + ds * np.arange(n + 1)
    v = _cosine_sums_grid(irr, float(s_min), float(ds), n + 1)  # (n + 1, 4, 3), as _cosine_sums(grid)
    if taper_start is not None:
        L = check_positive(taper_length, "taper_length")
        x = np.clip((grid - taper_start) / L, 0.0, 1.0)
        w = 10 * x**3 - 15 * x**4 + 6 * x**5
        w1 = (30 * x**2 - 60 * x**3 + 30 * x**4) / L
        w2 = (60 * x - 180 * x**2 + 120 * x**3) / L**2
        r, r1, r2 = v[..., 0], v[..., 1], v[..., 2]
        w, w1, w2 = w[:, None], w1[:, None], w2[:, None]
        v = np.stack([w * r, w1 * r + w * r1, w2 * r + 2 * w1 * r1 + w * r2], axis=-1)
    f0, f1 = v[:-1], v[1:]
    h = ds
    c0, c1, c2 = f0[..., 0], f0[..., 1], 0.5 * f0[..., 2]
    A = f1[..., 0] - (c0 + c1 * h + c2 * h * h)
    B = f1[..., 1] - (c1 + 2 * c2 * h)
    C = f1[..., 2] - 2 * c2
    c3 = (10 * A - 4 * B * h + 0.5 * C * h * h) / h**3
    c4 = (-15 * A + 7 * B * h - C * h * h) / h**4
    c5 = (6 * A - 3 * B * h + 0.5 * C * h * h) / h**5
    coef = np.stack([c0, c1, c2, c3, c4, c5], axis=-1)
    return TabulatedIrregularity(
        jnp.asarray(float(s_min)),
        jnp.asarray(float(ds)),
        jnp.asarray(coef),
        half_gauge=irr.half_gauge,
        spectrum=irr.spectrum,
        components=irr.components,
    )


def _table_values(tab: TabulatedIrregularity, s):
    n = tab.coefficients.shape[0]
    u = (s - tab.s0) / tab.ds
    i = jnp.clip(jnp.floor(u).astype(int), 0, n - 1)
    x = (s - (tab.s0 + i * tab.ds))[..., None]  # (..., 1) local coordinate, m
    c = tab.coefficients[i]  # (..., 4, 6)
    r = c[..., 0] + x * (c[..., 1] + x * (c[..., 2] + x * (c[..., 3] + x * (c[..., 4] + x * c[..., 5]))))
    r1 = c[..., 1] + x * (2 * c[..., 2] + x * (3 * c[..., 3] + x * (4 * c[..., 4] + x * 5 * c[..., 5])))
    r2 = 2 * c[..., 2] + x * (6 * c[..., 3] + x * (12 * c[..., 4] + x * 20 * c[..., 5]))
    inside = ((u >= 0) & (u <= n))[..., None, None]
    return jnp.where(inside, jnp.stack([r, r1, r2], axis=-1), 0.0)


def irregularity_at(irr: Irregularity | TabulatedIrregularity | None, s: Float[ArrayLike, "*s"]) -> IrregularityValue:
    """The four irregularities and their first and second s-derivatives at arc length `s` (m), from the
    analytic derivatives of the cosine sums (or their tabulation). `irr` None gives zeros. Pure jnp,
    broadcasts over `s`."""
    s = jnp.asarray(s, dtype=float)
    if irr is None:
        vals = jnp.zeros(s.shape + (4, 3))
    elif isinstance(irr, TabulatedIrregularity):
        vals = _table_values(irr, s)
    else:
        vals = _cosine_sums(irr, s)
    return IrregularityValue(*(vals[..., i, :] for i in range(4)))


def rail_irregularities(
    irr: Irregularity | None, s: Float[ArrayLike, "*s"]
) -> tuple[Float[Array, "*s 2 3"], Float[Array, "*s 2 3"]]:
    """Deviations of the left and right rails at arc length `s` (m): `(left, right)`, each of shape (2, 3) =
    [(y, y', y''), (z, z', z'')] with the s-derivatives.

    Convention: y is the lateral deviation of the rail's contact point towards the **left** (+n, the side of
    the centre of a left-hand curve), z the vertical deviation **upwards** (rail head raised), both in m.
    With b = `irr.half_gauge`:
    left y = alignment + gauge/2, right y = alignment - gauge/2 (gauge > 0 widens the track);
    left z = vertical + b cross_level, right z = vertical - b cross_level (cross level > 0: left rail high,
    a positive rotation about the forward tangent).
    `irr` None gives zeros.
    """
    v = irregularity_at(irr, s)
    b = 0.0 if irr is None else irr.half_gauge
    half_g = 0.5 * v.gauge
    bc = b * v.cross_level
    left = jnp.stack([v.alignment + half_g, v.vertical + bc], axis=-2)
    right = jnp.stack([v.alignment - half_g, v.vertical - bc], axis=-2)
    return left, right


def stack_irregularities(samples: list[Irregularity]) -> Irregularity:
    """Stack samples of equal `n_terms`, `spectrum`, `components` and `half_gauge` along a new leading axis,
    so that one compiled function can `jax.vmap` over them (e.g. one sample per scenario seed)."""
    if not samples:
        raise VbiInputError("expected at least one Irregularity", field="samples")
    first = samples[0]
    for i, irr in enumerate(samples):
        same = (irr.n_terms, irr.spectrum, irr.components, irr.half_gauge) == (
            first.n_terms,
            first.spectrum,
            first.components,
            first.half_gauge,
        )
        if not same:
            raise VbiInputError(
                f"sample {i} differs from sample 0 in n_terms, spectrum, components or half_gauge", field="samples"
            )
    return Irregularity(
        wavenumbers=jnp.stack([s.wavenumbers for s in samples]),
        amplitudes=jnp.stack([s.amplitudes for s in samples]),
        phases=jnp.stack([s.phases for s in samples]),
        half_gauge=first.half_gauge,
        spectrum=first.spectrum,
        components=first.components,
    )
