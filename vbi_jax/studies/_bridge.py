"""Bridge studies: the paper's Figure 3 (first modes, both stiffness cases) and Figures 10-11 (the
conventional bridge-only seismic analysis, with and without EC8's 0.3 Q_k traffic mass)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..bridge import (
    BridgeSpec,
    assemble_bridge,
    bridge_seismic_response,
    deck_point_modes,
    modal_reduction,
    mode_table,
    traffic_mass_model,
)
from ._common import out_dir, paper_record, plt, write_json


def modes_study(out="vbi_out/modes", *, n_modes: int = 6, spec: BridgeSpec | None = None, plot: bool = True) -> dict:
    """Figure 3: the first `n_modes` modes of the reference bridge for the uncracked and the effective
    stiffness. Writes `modes.csv` (both cases) and `figure03_modes.png` (plan and elevation of each mode
    shape); returns a summary with the periods (s) of both cases."""
    spec = BridgeSpec() if spec is None else spec
    d = out_dir(out)
    tables, modals = [], {}
    for case in ("uncracked", "effective"):
        modal = modal_reduction(assemble_bridge(spec.replace(stiffness=case)), n_modes=n_modes)
        t = mode_table(modal)
        t.insert(0, "stiffness", case)
        tables.append(t)
        modals[case] = modal
    table = pd.concat(tables, ignore_index=True)
    table.to_csv(d / "modes.csv", index=False)
    if plot:
        _plot_modes(modals, table, d / "figure03_modes.png")
    return {
        "periods_uncracked_s": table.loc[table.stiffness == "uncracked", "period_s"].tolist(),
        "periods_effective_s": table.loc[table.stiffness == "effective", "period_s"].tolist(),
        "directions": table.loc[table.stiffness == "effective", "direction"].tolist(),
        "files": [str(d / "modes.csv")] + ([str(d / "figure03_modes.png")] if plot else []),
    }


def _plot_modes(modals, table, path):
    pyplot = plt()
    modal = modals["effective"]
    m = modal.n_modes
    s = np.linspace(0.0, float(modal.length), 415)
    fig, axes = pyplot.subplots(m, 1, figsize=(8, 1.6 * m), sharex=True)
    unc = table[table.stiffness == "uncracked"].reset_index()
    eff = table[table.stiffness == "effective"].reset_index()
    for i, ax in enumerate(np.atleast_1d(axes)):
        phi = np.asarray(jax.vmap(lambda si: deck_point_modes(modal, si))(jnp.asarray(s)))[:, i, :]
        scale = 1.0 / max(np.abs(phi[:, :3]).max(), 1e-30)
        ax.plot(s, -phi[:, 1] * scale, label="radial (outward)")
        ax.plot(s, phi[:, 2] * scale, label="vertical")
        ax.plot(s, phi[:, 0] * scale, ":", label="tangential")
        ax.set_ylabel(f"mode {i + 1}")
        ax.set_title(
            f"T = {unc.period_s[i]:.3f} s uncracked ({eff.period_s[i]:.3f} s effective), {eff.direction[i]}", fontsize=8
        )
        ax.axhline(0.0, color="0.7", lw=0.5)
    np.atleast_1d(axes)[0].legend(fontsize=7, ncol=3)
    np.atleast_1d(axes)[-1].set_xlabel("arc length s (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot.close(fig)


def bridge_seismic_study(
    out="vbi_out/bridge_seismic",
    *,
    records=None,
    motion=None,
    spec: BridgeSpec | None = None,
    stiffness: str | None = None,
    case=None,
    f_max: float = 30.0,
    dt: float = 0.005,
    snapshot_times=(1.1, 3.1, 6.2),
    plot: bool = True,
) -> dict:
    """Figures 10-11: the deck midpoint's vertical and radial displacement under the paper's record (or its
    stand-in, see `vbi_jax.studies.paper_record`), effective stiffness, without and with 0.3 Q_k; their
    Fourier spectra; the deformed shape at `snapshot_times` (without the traffic mass, as the paper).
    Writes CSV tables and `figure10_bridge_seismic.png`, `figure11_deformed_shape.png`. `stiffness`
    overrides the spec's stiffness case (default effective, as in all the paper's seismic analyses). `case`: a
    user's `vbi_jax.scenario.Case` whose bridge (a spec or an imported model, its own stiffness) is analysed
    instead of `spec`."""
    spec = (BridgeSpec() if spec is None else spec) if case is None else case.bridge.spec
    if stiffness is not None and case is None:
        spec = spec.replace(stiffness=stiffness)
    d = out_dir(out)
    label = motion.label if motion is not None and motion.label else "the ground motion passed in"
    if motion is None:
        motion, label = paper_record(records)
    model = assemble_bridge(spec) if case is None else case.bridge.fe_model()
    loaded = traffic_mass_model(model, lateral=-spec.track.outward_offset, height=spec.track.rail_height)
    results = {}
    for key, mdl in (("bridge_only", model), ("with_0.3Q", loaded)):
        modal = modal_reduction(mdl, f_max=f_max)
        results[key] = (modal, bridge_seismic_response(modal, motion, dt=dt))
    hist = pd.DataFrame({"time_s": results["bridge_only"][1].time})
    spectra = None
    for key, (_, r) in results.items():
        hist[f"vertical_mm_{key}"] = r.midspan["vertical_m"].to_numpy() * 1e3
        hist[f"radial_mm_{key}"] = r.midspan["radial_m"].to_numpy() * 1e3
        f = r.fourier()
        if spectra is None:
            spectra = pd.DataFrame({"frequency_hz": f.frequency_hz})
        spectra[f"vertical_{key}"] = f.vertical
        spectra[f"radial_{key}"] = f.radial
    hist.to_csv(d / "midspan_histories.csv", index=False)
    spectra.to_csv(d / "midspan_fourier.csv", index=False)
    shapes = pd.concat([results["bridge_only"][1].deck_displacement(t).assign(time_s=t) for t in snapshot_times])
    shapes.to_csv(d / "deformed_shapes.csv", index=False)
    summary = {
        "record": label,
        "stiffness": "imported" if case is not None and case.bridge.imported is not None else spec.stiffness,
        "f_max_hz": f_max,
        "n_modes": {k: int(v[0].n_modes) for k, v in results.items()},
        "first_period_s": {k: float(v[0].periods[0]) for k, v in results.items()},
        **{f"{k}_{name}": val for k, (_, r) in results.items() for name, val in r.peaks.items()},
        "successful": all(r.successful for _, r in results.values()),
    }
    files = ["midspan_histories.csv", "midspan_fourier.csv", "deformed_shapes.csv"]
    if plot:
        _plot_seismic(hist, spectra, d / "figure10_bridge_seismic.png")
        _plot_shapes(shapes, snapshot_times, d / "figure11_deformed_shape.png")
        files += ["figure10_bridge_seismic.png", "figure11_deformed_shape.png"]
    summary["files"] = [str(d / f) for f in files]
    write_json(d / "summary.json", summary)
    return summary


def _plot_seismic(hist, spectra, path):
    pyplot = plt()
    fig, ax = pyplot.subplots(2, 2, figsize=(10, 6))
    for row, comp in enumerate(("vertical", "radial")):
        for key, style in (("bridge_only", "-"), ("with_0.3Q", "--")):
            ax[row, 0].plot(hist.time_s, hist[f"{comp}_mm_{key}"], style, lw=0.8, label=key)
            ax[row, 1].plot(spectra.frequency_hz, spectra[f"{comp}_{key}"], style, lw=0.8, label=key)
        ax[row, 0].set_ylabel(f"{comp} (mm)")
        ax[row, 1].set_xlim(0, 15)
        ax[row, 1].set_ylabel("Fourier amplitude")
    ax[1, 0].set_xlabel("time (s)")
    ax[1, 1].set_xlabel("frequency (Hz)")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Deck midpoint, bridge-only seismic analysis (effective stiffness)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot.close(fig)


def _plot_shapes(shapes, times, path):
    pyplot = plt()
    fig, ax = pyplot.subplots(len(times), 2, figsize=(10, 2.2 * len(times)), sharex=True)
    ax = np.atleast_2d(ax)
    for i, t in enumerate(times):
        sh = shapes[shapes.time_s == t]
        ax[i, 0].plot(sh.s_m, sh.vertical_m * 1e3)
        ax[i, 0].set_ylabel(f"t = {t} s\nvertical (mm)")
        ax[i, 1].plot(sh.s_m, sh.radial_m * 1e3)
        ax[i, 1].set_ylabel("radial (mm)")
    ax[-1, 0].set_xlabel("s (m), elevation")
    ax[-1, 1].set_xlabel("s (m), plan")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot.close(fig)
