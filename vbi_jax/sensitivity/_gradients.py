"""Gradients of the smooth measures with respect to scalar model inputs, by forward or reverse mode, with
central finite differences on the same function, for one scenario or a vmapped batch.

Which mode: the measures are few (6) and so are the usual parameters (speed, three dampings). Forward mode
(`jax.jacfwd`) carries one tangent per parameter through the run alongside the primal, with no storage:
its cost grows with the number of parameters. Reverse mode (`jax.jacrev`) runs the primal, then one
backward sweep per measure through the checkpointed scan (recomputing each chunk and step): its cost
grows with the number of measures and hardly with the number of parameters. `mode="auto"` takes forward
mode when there are no more parameters than measures, reverse otherwise; for one scalar over a batch
(the smoothed exceedance probability) with many parameters reverse mode is the one to use.
"""

from __future__ import annotations

import os
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._errors import VbiInputError
from ..coupled import PeakWindow, as_peak_window
from ._parameters import apply_parameters, parameter, parameter_value
from ._response import MEASURE_DOCS, MEASURES, default_n_steps, smooth_response, window_start

_MODES = ("forward", "reverse", "auto")


def _measures_fn(system, motion, names, n_steps, k_start, rho, reference, end=None, window=PeakWindow()):
    def f(theta):
        r = smooth_response(
            apply_parameters(system, names, theta, reference),
            motion,
            n_steps=n_steps,
            k_start=k_start,
            rho=rho,
            end=end,
            window=window,
        )
        return r.ks, r

    return f


def _batched() -> bool:
    """Whether tangents and scenarios are batched by `vmap` (off the CPU) or mapped one at a time (CPU; see
    `_jac`). `VBI_JAX_VMAP_GRADIENTS=1` forces vmap."""
    return os.environ.get("VBI_JAX_VMAP_GRADIENTS") == "1" or jax.default_backend() != "cpu"


def _jac(f, theta, mode):
    """(aux, jacobian (m, p)) of `f(theta) -> (y (m,), aux)`. On the CPU the tangents (forward) or
    cotangents (reverse) are taken one after the other by `lax.map`, not batched by `vmap` as `jax.jacfwd` /
    `jax.jacrev` do: jaxlib's CPU LAPACK kernels split a batched call over the intra-op thread pool and
    wait on it, and two such calls running at once (a tangent's solve beside the primal's) can deadlock a
    small pool. Elsewhere (GPU) `jax.jacfwd` / `jax.jacrev`."""
    if _batched():
        jac, aux = (jax.jacfwd if mode == "forward" else jax.jacrev)(f, has_aux=True)(theta)
        return aux, jac
    if mode == "forward":

        def col(v):
            (_, aux), (dy, _) = jax.jvp(f, (theta,), (v,))
            return dy, aux

        dys, auxs = jax.lax.map(col, jnp.eye(theta.shape[0], dtype=theta.dtype))
        return jax.tree_util.tree_map(lambda a: a[0], auxs), dys.T
    (y, aux), pullback = jax.vjp(f, theta)
    zero_aux = jax.tree_util.tree_map(jnp.zeros_like, aux)
    rows = jax.lax.map(lambda c: pullback((c, zero_aux))[0], jnp.eye(y.shape[0], dtype=y.dtype))
    return aux, rows


@eqx.filter_jit
def _jacobian(system, motion, names, theta, n_steps, k_start, rho, reference, mode, window):
    f = _measures_fn(system, motion, names, n_steps, k_start, rho, reference, window=window)
    return _jac(f, theta, mode)


@eqx.filter_jit
def _values(system, motion, names, thetas, n_steps, k_start, rho, reference, window):
    f = _measures_fn(system, motion, names, n_steps, k_start, rho, reference, window=window)
    return jax.vmap(lambda th: f(th)[1])(thetas) if _batched() else jax.lax.map(lambda th: f(th)[1], thetas)


@eqx.filter_jit
def batch_jacobian(
    systems, motions, names: tuple, thetas, n_steps: int, k_starts, ends, rho: float = 100.0, window=PeakWindow()
):
    """(SmoothResponse, jacobian (B, m, p)) for a batch (leading axis) of systems, motions, parameter vectors
    `thetas` (B, p), window starts `k_starts` (B,) and end positions `ends` (B,) (m), by forward mode;
    scale factors relative to each scenario's own system; the vehicles' measures over their `window`
    (`smooth_response`). The campaign's gradient columns. Batched by `vmap` off the CPU; on the CPU mapped
    (see `_jac`)."""

    def one(x):
        s, m, th, k0, e = x
        return _jac(_measures_fn(s, m, names, n_steps, k0, rho, s, e, window), th, "forward")

    # on the CPU one scenario after the other (see `_jac` for why not vmap)
    xs = (systems, motions, thetas, k_starts, ends)
    return jax.vmap(lambda *x: one(x))(*xs) if _batched() else jax.lax.map(one, xs)


def _resolve_mode(mode, n_params):
    if mode not in _MODES:
        raise VbiInputError(f"expected mode in {_MODES}, got {mode!r}", field="mode")
    if mode == "auto":
        return "forward" if n_params <= len(MEASURES) else "reverse"
    return mode


def fd_steps(theta, rel_step: float) -> np.ndarray:
    """Central-difference steps: `rel_step` times |value| (times 1 for a zero value)."""
    th = np.asarray(theta, dtype=float)
    return rel_step * np.where(th != 0.0, np.abs(th), 1.0)


def sensitivities(
    system,
    motion=None,
    parameters: dict | None = None,
    *,
    mode: str = "auto",
    rho: float = 100.0,
    n_steps: int | None = None,
    check_fd: bool = False,
    fd_step: float = 1e-7,
    reference=None,
    window=None,
) -> pd.DataFrame:
    """Gradients of the smooth measures (`MEASURES`, KS aggregates) of the run of `system` under `motion`.

    The run takes `n_steps` RK4 steps, fixed whatever the parameters (see `smooth_response`).

    Arguments:
        system: the `CoupledSystem`.
        motion: the `GroundMotion`, or None for no earthquake.
        parameters: the parameters differentiated, a dict name -> value (None as a value: the system's own
            value; names from `PARAMETERS` or attribute paths into the system); default `{"speed_kmh": None}`.
        mode: "forward", "reverse" or "auto" (see the module docstring).
        rho: the KS sharpness (dimensionless, in units of each measure's scale).
        n_steps: the number of RK4 steps (default `default_n_steps`: about the production step).
        check_fd: also central finite differences on the same function.
        fd_step: the finite-difference step, relative to each value. Why so small a default step: under an
            earthquake the measures oscillate with the speed on the scale at which the high-frequency response
            changes phase (a change dV shifts the step times by about t dV / V), so central differences need
            t dV / V well below the record's sampling interval to resolve the derivative; the rounding error at
            1e-7 is still far smaller.
        reference: the system whose values scale factors multiply (default `system` itself).
        window: the vehicles' measures' window (`vbi_jax.coupled.PeakWindow`, `"deck"` / `"run"`; default
            None: each vehicle's passage of the deck, smoothly weighted outside it; see `smooth_response`).

    Returns:
        A DataFrame with one row per (measure, parameter): `measure`, `parameter`, `unit`, `parameter_value`,
        `value` (KS), `peak`, `bound` (KS - peak is in [0, bound]), `gradient` (per unit of the parameter),
        `finite_difference`, `relative_error`, `status`. Timings (s) in `df.attrs`. Raises `VbiInputError`
        for an empty `parameters`, an unknown parameter, non-finite values or `n_steps` < 1."""
    parameters = dict(parameters or {"speed_kmh": None})
    if not parameters:
        raise VbiInputError("expected at least one parameter", field="parameters")
    names = tuple(parameters)
    for nm in names:
        parameter(nm, system)
    theta = np.array([parameter_value(nm, system) if v is None else float(v) for nm, v in parameters.items()])
    if not np.all(np.isfinite(theta)):
        raise VbiInputError(f"expected finite parameter values, got {dict(zip(names, theta))}", field="parameters")
    reference = system if reference is None else reference
    n_steps = default_n_steps(system) if n_steps is None else int(n_steps)
    if n_steps < 1:
        raise VbiInputError(f"expected n_steps >= 1, got {n_steps}", field="n_steps")
    mode = _resolve_mode(mode, len(names))
    window = as_peak_window(window)
    # the window's first step from the system at the evaluation point (speed-independent anyway)
    at = apply_parameters(system, names, jnp.asarray(theta), reference)
    k0 = window_start(at, n_steps)
    tic = time.perf_counter()
    resp, jac = _jacobian(system, motion, names, jnp.asarray(theta), n_steps, k0, float(rho), reference, mode, window)
    jac = np.asarray(jax.block_until_ready(jac))
    t_grad = time.perf_counter() - tic
    fd = np.full_like(jac, np.nan)
    t_fd = float("nan")
    if check_fd:
        h = fd_steps(theta, fd_step)
        E = np.eye(len(names)) * h[:, None]
        thetas = np.concatenate([theta[None] + E, theta[None] - E])
        tic = time.perf_counter()
        vals = _values(system, motion, names, jnp.asarray(thetas), n_steps, k0, float(rho), reference, window)
        ks = np.asarray(jax.block_until_ready(vals.ks))
        t_fd = time.perf_counter() - tic
        p = len(names)
        fd = ((ks[:p] - ks[p:]) / (2.0 * h[:, None])).T  # (m, p)
    rows = []
    for i, m in enumerate(MEASURES):
        for j, nm in enumerate(names):
            g, d = float(jac[i, j]), float(fd[i, j])
            rows.append(
                {
                    "measure": m,
                    "parameter": nm,
                    "unit": MEASURE_DOCS[m][2],
                    "parameter_value": float(theta[j]),
                    "value": float(resp.ks[i]),
                    "peak": float(resp.peak[i]),
                    "bound": float(resp.bound[i]),
                    "gradient": g,
                    "finite_difference": d,
                    "relative_error": abs(g - d) / max(abs(d), 1e-300) if np.isfinite(d) else np.nan,
                    "status": int(resp.status),
                }
            )
    df = pd.DataFrame(rows)
    df.attrs.update(
        {"mode": mode, "n_steps": n_steps, "rho": float(rho), "gradient_s": t_grad, "fd_s": t_fd, "dt": float(resp.dt)}
    )
    return df


def smoothed_exceedance(values, limit: float, width: float, jacobian=None):
    """Smoothed exceedance probability over a batch: P_s = mean_i sigmoid((x_i - limit) / width).

    With a Jacobian, also dP_s/dtheta by the chain rule, which estimates d P(x > limit) / d theta as
    width -> 0 (with a bias of order width and a variance growing as 1 / width).

    Arguments:
        values: x, the batch's values of one measure (B,).
        limit: the limit, in the measure's unit.
        width: the sigmoid's width (> 0), in the measure's unit.
        jacobian: (B, p), the derivatives dx_i/dtheta, or None.

    Returns:
        P_s (a scalar JAX array), or (P_s, dP_s/dtheta (p,)) with `jacobian`. Raises `VbiInputError` unless
        `width` > 0."""
    x = jnp.asarray(values, dtype=float)
    if not width > 0:
        raise VbiInputError(f"expected width > 0, got {width!r}", field="width")
    z = (x - limit) / width
    p = jnp.mean(jax.nn.sigmoid(z))
    if jacobian is None:
        return p
    w = jax.nn.sigmoid(z) * (1.0 - jax.nn.sigmoid(z)) / width
    return p, jnp.mean(w[:, None] * jnp.asarray(jacobian), axis=0)
