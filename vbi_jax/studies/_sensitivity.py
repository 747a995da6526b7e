"""Sensitivity studies: the derailment and offload risk against speed (80 to 300 km/h) with its gradient,
the gradients with respect to bridge and suspension damping, the sensitivity of the deck's seismic response
to the train (its car-body mass); and on the paper's case, the gradients against central differences and
the cost of a gradient relative to a forward solve, forward and reverse mode."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._constants import GRAVITY
from ..bridge import BridgeSpec
from ..campaign import DEFAULT_LIMITS
from ..coupled import build_coupled_system, default_time_step
from ..ground import synthetic_ground_motion
from ..sensitivity import (
    MEASURES,
    apply_parameters,
    batch_jacobian,
    default_n_steps,
    end_position,
    sensitivities,
    smooth_response,
    smoothed_exceedance,
    window_start,
)
from ._common import out_dir, write_json

SWEEP_PARAMETERS = (
    "speed_kmh",
    "bridge_damping_scale",
    "primary_damping_scale",
    "secondary_damping_scale",
    "car_mass_scale",
)


def _system(n_vehicles, f_max, max_deck_element, approach_length=30.0):
    spec = (
        BridgeSpec()
        if max_deck_element is None
        else BridgeSpec().replace(max_deck_element=max_deck_element, pier_elements=4)
    )
    return build_coupled_system(spec, n_vehicles=n_vehicles, f_max=f_max, approach_length=approach_length)


def _motion(seed, pga_g, arrival, duration=20.0):
    return (
        synthetic_ground_motion(seed=seed, duration=duration, dt=0.005, pga_horizontal=pga_g * GRAVITY)
        .with_arrival(arrival)
        .without_metadata()
    )


def speed_sweep_study(
    out="vbi_out/sensitivity",
    *,
    speeds=(80.0, 120.0, 160.0, 200.0, 250.0, 300.0),
    arrivals=(-3.0, -1.0, 1.0, 3.0),
    pga_g: float = 0.1,
    n_vehicles: int = 1,
    f_max: float = 15.0,
    max_deck_element: float | None = 6.0,
    rho: float = 100.0,
    width: float = 0.05,
    plot: bool = True,
) -> dict:
    """For each speed (km/h), a batch of scenarios (the synthetic record, seeds and arrival times
    `arrivals`, s) run with forward-mode gradients with respect to `SWEEP_PARAMETERS`: the mean KS measures,
    the smoothed exceedance probabilities of the paper's limits (sigmoid width `width` x limit) and their
    derivatives with respect to speed (per km/h) and to the damping scales. One compilation: the step count
    is that of the slowest speed at the production step, so faster runs take smaller steps. Reduced model
    by default (`n_vehicles`, `f_max`, `max_deck_element`); the paper's case: 10, 30.0, None."""
    d = out_dir(out)
    base = _system(n_vehicles, f_max, max_deck_element)
    slow = apply_parameters(base, ("speed_kmh",), jnp.array([min(speeds)]))
    n_steps = int(np.ceil((float(slow.passage_time()) - float(slow.start_time())) / default_time_step(slow)))
    names = SWEEP_PARAMETERS
    rows, per_speed = [], []
    tic = time.perf_counter()
    for v in speeds:
        s = apply_parameters(base, ("speed_kmh",), jnp.array([float(v)]))
        systems = [s] * len(arrivals)
        motions = [_motion(7 + i, pga_g, a) for i, a in enumerate(arrivals)]
        stack = lambda xs: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *xs)  # noqa: E731
        end = end_position(s)
        k0 = window_start(s, n_steps, end)
        theta = np.array([[float(v)] + [1.0] * (len(names) - 1)] * len(arrivals))
        resp, jac = batch_jacobian(
            stack(systems),
            stack(motions),
            names,
            jnp.asarray(theta),
            n_steps,
            jnp.full(len(arrivals), k0),
            jnp.full(len(arrivals), end),
            rho,
        )
        ks, jac, status = np.asarray(resp.ks), np.asarray(jac), np.asarray(resp.status)
        for i, a in enumerate(arrivals):
            r = {"speed_kmh": v, "arrival_time_s": a, "status": int(status[i])}
            for j, m in enumerate(MEASURES):
                r[f"ks_{m}"] = ks[i, j]
                for k, nm in enumerate(names):
                    r[f"d_{m}__d_{nm}"] = jac[i, j, k]
            rows.append(r)
        summ = {"speed_kmh": v, "n": len(arrivals)}
        for j, m in enumerate(MEASURES):
            summ[f"mean_ks_{m}"] = float(ks[:, j].mean())
            for k, nm in enumerate(names):
                summ[f"mean_d_{m}__d_{nm}"] = float(jac[:, j, k].mean())
        for m in ("derailment", "offload"):
            lim = DEFAULT_LIMITS[m]
            j = MEASURES.index(m)
            p, g = smoothed_exceedance(ks[:, j], lim, width * lim, jac[:, j, :])
            summ[f"p_smooth_{m}"] = float(p)
            for k, nm in enumerate(names):
                summ[f"dp_smooth_{m}__d_{nm}"] = float(g[k])
        per_speed.append(summ)
    wall = time.perf_counter() - tic
    df, table = pd.DataFrame(rows), pd.DataFrame(per_speed)
    df.to_csv(d / "speed_sweep_scenarios.csv", index=False)
    table.to_csv(d / "speed_sweep.csv", index=False)
    if plot:
        _plot_sweep(table, d / "risk_vs_speed.png")
    summary = {
        "n_steps": n_steps,
        "n_scenarios": len(rows),
        "wall_s": wall,
        "parameters": list(names),
        "n_vehicles": n_vehicles,
        "f_max": f_max,
        "pga_g": pga_g,
        "table": table.to_dict(orient="records"),
    }
    write_json(d / "speed_sweep.json", summary)
    return summary


def _plot_sweep(table, path):
    # matplotlib loads here, for a sweep that draws (`plot=True`); the Agg backend before pyplot loads
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    v = table["speed_kmh"].to_numpy()
    for ax, m, lim in ((axes[0], "derailment", 0.8), (axes[1], "offload", 0.6)):
        y = table[f"mean_ks_{m}"].to_numpy()
        g = table[f"mean_d_{m}__d_speed_kmh"].to_numpy()
        ax.plot(v, y, "o-", label="mean KS")
        for vi, yi, gi in zip(v, y, g):  # the gradient as a tangent of +/- 15 km/h
            ax.plot([vi - 15, vi + 15], [yi - 15 * gi, yi + 15 * gi], "r-", lw=1)
        ax.axhline(lim, color="k", ls="--", lw=0.8, label="limit")
        ax.set_xlabel("speed (km/h)")
        ax.set_title(f"{m} (KS), tangents = gradient")
        ax.legend()
    ax = axes[2]
    for nm in ("bridge_damping_scale", "primary_damping_scale", "secondary_damping_scale"):
        ax.plot(v, table[f"mean_d_derailment__d_{nm}"], "o-", label=f"dQ/P / d {nm}")
    ax.set_xlabel("speed (km/h)")
    ax.set_title("damping sensitivities of Q/P (KS)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def paper_gradient_check(
    out="vbi_out/sensitivity",
    *,
    pga_g: float = 0.1,
    arrival_time_s: float = -1.0,
    parameters=("speed_kmh", "bridge_damping_scale", "primary_damping_scale", "secondary_damping_scale"),
    n_vehicles: int = 10,
    f_max: float = 30.0,
    reverse: bool = True,
    fd_step: float = 1e-7,
) -> dict:
    """The paper's case (reference bridge, `n_vehicles` at 120 km/h, modes up to `f_max`, synthetic
    `pga_g` arriving at `arrival_time_s`): forward-mode gradients against central differences on the same
    function, reverse mode against forward mode, and the wall times of one forward solve of the smooth
    measures, of the forward-mode gradient and of the reverse-mode gradient, each after its compilation
    (measured by a second call)."""
    d = out_dir(out)
    system = _system(n_vehicles, f_max, None, approach_length=60.0)
    motion = _motion(5, pga_g, arrival_time_s)
    params = {nm: None for nm in parameters}
    n = default_n_steps(system)
    k0 = window_start(system, n)
    times = {}
    tic = time.perf_counter()
    jax.block_until_ready(smooth_response(system, motion, n_steps=n, k_start=k0).ks)
    times["forward_solve_first_s"] = time.perf_counter() - tic
    tic = time.perf_counter()
    jax.block_until_ready(smooth_response(system, motion, n_steps=n, k_start=k0).ks)
    times["forward_solve_s"] = time.perf_counter() - tic
    df = sensitivities(system, motion, params, mode="forward", check_fd=True, fd_step=fd_step)
    times["forward_gradient_first_s"] = df.attrs["gradient_s"]
    times["fd_first_s"] = df.attrs["fd_s"]
    again = sensitivities(system, motion, params, mode="forward")
    times["forward_gradient_s"] = again.attrs["gradient_s"]
    out_rows = df.copy()
    if reverse:
        rev = sensitivities(system, motion, params, mode="reverse")
        times["reverse_gradient_first_s"] = rev.attrs["gradient_s"]
        rev2 = sensitivities(system, motion, params, mode="reverse")
        times["reverse_gradient_s"] = rev2.attrs["gradient_s"]
        out_rows["reverse_gradient"] = rev["gradient"].to_numpy()
    out_rows.to_csv(d / "paper_gradient_check.csv", index=False)
    p = len(parameters)
    summary = {
        "n_vehicles": n_vehicles,
        "f_max": f_max,
        "n_modes": int(system.n_modes),
        "n_steps": n,
        "n_parameters": p,
        "times": times,
        "forward_cost_ratio": times["forward_gradient_s"] / times["forward_solve_s"],
        "reverse_cost_ratio": times.get("reverse_gradient_s", np.nan) / times["forward_solve_s"],
        "max_relative_error_fd": float(out_rows["relative_error"].max()),
        "rows": out_rows.to_dict(orient="records"),
    }
    write_json(d / "paper_gradient_check.json", summary)
    return summary


def sensitivity_study(out="vbi_out/sensitivity", *, plot: bool = True, paper: bool = False) -> dict:
    """`vbi-jax study sensitivity`: the speed and damping sweep on the reduced model; with `paper=True` also
    the gradient check and cost on the paper's case (`paper_gradient_check`, about 15 minutes on 2 cores)."""
    s = speed_sweep_study(out, plot=plot)
    summary = {"speed_sweep": {k: v for k, v in s.items() if k != "table"}, "table": s["table"]}
    if paper:
        summary["paper"] = paper_gradient_check(out)
    return summary
