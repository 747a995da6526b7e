"""Three-component ground motion (`GroundMotion`) and its evaluation at an analysis time.

Axes: rows of `acc` are the global X (longitudinal), Y (lateral) and Z (vertical, up) directions of the
bridge system, in m/s^2. Set-up methods (constructors from files, `resample`, `baseline_correct`) use NumPy;
the evaluation functions (`ground_acceleration`, `ground_velocity`, `ground_displacement`) and the
transforms `scale`, `rotate`, `with_arrival`, `scale_to_pga` are pure jnp: jittable, vmappable, differentiable.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._errors import VbiInputError, check_positive
from ._readers import ComponentRecord, detect_format, read_record_file, _read_text

AXES = ("X", "Y", "Z")


def _kinematics(xp, acc, dt, n_valid):
    """Exact velocity and displacement at the samples for the linearly interpolated acceleration, with the
    array module `xp` (NumPy at set-up, `jax.numpy` under tracing).

    v[k+1] = v[k] + dt (a[k] + a[k+1]) / 2 (the trapezoid rule, exact for piecewise-linear a) and
    d[k+1] = d[k] + dt v[k] + dt^2 (2 a[k] + a[k+1]) / 6; both start from rest (v = d = 0 at the first
    sample). Samples at and beyond `n_valid` are treated as zero acceleration.
    """
    n = acc.shape[-1]
    a = xp.where(xp.arange(n) < n_valid, acc, 0.0)
    a0, a1 = a[:, :-1], a[:, 1:]
    dv = 0.5 * dt * (a0 + a1)
    vel = xp.concatenate([xp.zeros_like(a[:, :1]), xp.cumsum(dv, axis=-1)], axis=-1)
    dd = dt * vel[:, :-1] + dt**2 * (2.0 * a0 + a1) / 6.0
    disp = xp.concatenate([xp.zeros_like(a[:, :1]), xp.cumsum(dd, axis=-1)], axis=-1)
    return vel, disp


@jax.jit
def _integrate(acc: Float[Array, "3 n"], dt, n_valid) -> tuple[Float[Array, "3 n"], Float[Array, "3 n"]]:
    """`_kinematics` of traced samples."""
    return _kinematics(jnp, acc, dt, n_valid)


def _integrate_numpy(acc, dt, n_valid: int) -> tuple[np.ndarray, np.ndarray]:
    """`_kinematics` of concrete samples at set-up (the jitted form compiles once per record length, which a
    campaign worker would pay for every record it reads)."""
    return _kinematics(np, np.asarray(acc, dtype=np.float64), dt, n_valid)


class GroundMotion(eqx.Module):
    """A three-component ground acceleration record, as it enters the jitted solver.

    **Array leaves** (so that one compiled function serves many records and scenarios):

    - `acc`: acceleration samples, rows X (longitudinal), Y (lateral), Z (vertical, up), m/s^2.
    - `vel`, `disp`: ground velocity (m/s) and displacement (m) at the samples, integrated once at
      construction (see `ground_velocity`); transformed consistently by `scale` and `rotate`.
    - `dt`: sampling interval, s (an array leaf: it may differ between records under vmap).
    - `t_start`: the analysis time at which the first sample acts (the earthquake arrival t_eq), s.
    - `n_valid`: number of samples that belong to the record (the rest is zero padding).

    **Static metadata:** `names` (one label per axis), `sources` (file per axis), `label`, `notes`
    (warnings from set-up, e.g. a missing vertical component).

    Construct with `GroundMotion(acc, dt, t_start=0.0, n_valid=None, ...)` (pure jnp), or with
    `from_components`, `from_files`, `from_folder`, `zeros`, or `vbi_jax.ground.synthetic_ground_motion`.
    """

    acc: Float[Array, "3 n"]
    vel: Float[Array, "3 n"]
    disp: Float[Array, "3 n"]
    dt: Float[Array, ""]
    t_start: Float[Array, ""]
    n_valid: Int[Array, ""]
    names: tuple[str, ...] = eqx.field(static=True, default=AXES)
    sources: tuple[str, ...] = eqx.field(static=True, default=("", "", ""))
    label: str = eqx.field(static=True, default="")
    notes: tuple[str, ...] = eqx.field(static=True, default=())
    interpolation: str = eqx.field(static=True, default="linear")

    def __init__(
        self,
        acc,
        dt,
        t_start=0.0,
        n_valid=None,
        *,
        names: Sequence[str] = AXES,
        sources: Sequence[str] = ("", "", ""),
        label: str = "",
        notes: Sequence[str] = (),
        interpolation: str = "linear",
    ):
        if isinstance(acc, (list, tuple)):
            lengths = [int(np.size(a)) if np.ndim(a) <= 1 else tuple(np.shape(a)) for a in acc]
            if len(acc) != 3 or any(np.ndim(a) != 1 for a in acc) or len(set(lengths)) > 1:
                raise VbiInputError(
                    f"acc has {len(acc)} components of lengths {lengths}; expected 3 one-dimensional components "
                    "(X, Y, Z) of one length (zero-pad the shorter ones, or use GroundMotion.from_components)",
                    source="GroundMotion",
                    field="acc",
                )
        acc = jnp.asarray(acc, dtype=jnp.float64)
        if acc.ndim != 2 or acc.shape[0] != 3 or acc.shape[1] < 2:
            raise VbiInputError(
                f"acc has shape {tuple(acc.shape)}; expected (3, n) with n >= 2 (rows X, Y, Z)",
                source="GroundMotion",
                field="acc",
            )
        if not isinstance(dt, jax.core.Tracer):
            check_positive(np.asarray(dt).reshape(-1)[0] if np.ndim(dt) else dt, "dt", source="GroundMotion")
        if not isinstance(acc, jax.core.Tracer):  # concrete inputs only: traced ones are checked where made
            bad = ~np.isfinite(np.asarray(acc))
            if bad.any():
                c, k = (int(v[0]) for v in np.nonzero(bad))
                raise VbiInputError(
                    f"acc has {int(bad.sum())} non-finite sample(s), the first in component {AXES[c]} at index {k} "
                    f"({float(np.asarray(acc)[c, k])}); expected finite accelerations (m/s^2)",
                    source="GroundMotion",
                    field="acc",
                )
        if n_valid is not None and not isinstance(n_valid, jax.core.Tracer):
            nv = np.asarray(n_valid)
            if (
                nv.ndim != 0
                or not np.issubdtype(nv.dtype, np.integer)
                and float(nv) != int(nv)
                or not 2 <= int(nv) <= acc.shape[1]
            ):
                raise VbiInputError(
                    f"n_valid = {n_valid!r}; expected an integer from 2 to the {acc.shape[1]} samples of acc",
                    source="GroundMotion",
                    field="n_valid",
                )
        if not isinstance(t_start, jax.core.Tracer) and np.ndim(t_start) == 0 and not np.isfinite(float(t_start)):
            raise VbiInputError(
                f"t_start = {t_start!r}; expected a finite time (s)", source="GroundMotion", field="t_start"
            )
        self.acc = acc
        self.dt = jnp.asarray(dt, dtype=jnp.float64)
        self.t_start = jnp.asarray(t_start, dtype=jnp.float64)
        n = acc.shape[1]
        self.n_valid = jnp.asarray(n if n_valid is None else n_valid, dtype=jnp.int64)
        if any(isinstance(x, jax.core.Tracer) for x in (acc, self.dt, self.n_valid)):
            self.vel, self.disp = _integrate(acc, self.dt, self.n_valid)
        else:
            vel, disp = _integrate_numpy(np.asarray(acc), np.asarray(self.dt), int(self.n_valid))
            # device_put, not jnp.asarray: that compiles a program per record length (`lax.stage`)
            self.vel, self.disp = jax.device_put(vel), jax.device_put(disp)
        self.names = tuple(str(s) for s in names)
        self.sources = tuple(str(s) for s in sources)
        self.label = str(label)
        self.notes = tuple(str(s) for s in notes)
        if interpolation not in ("linear", "cubic"):
            raise VbiInputError(
                f"expected interpolation 'linear' or 'cubic', got {interpolation!r}",
                source="GroundMotion",
                field="interpolation",
            )
        self.interpolation = interpolation

    # ------------------------------------------------------------------ constructors (set-up, NumPy)

    @classmethod
    def zeros(cls, n: int = 2, dt: float = 0.01, t_start: float = 0.0) -> "GroundMotion":
        """No ground motion: `n` zero samples at `dt` (s)."""
        check_positive(dt, "dt", source="GroundMotion.zeros")
        if int(n) < 2:
            raise VbiInputError(f"n = {n}; expected at least 2 samples", source="GroundMotion.zeros", field="n")
        return cls(np.zeros((3, int(n))), float(dt), float(t_start))

    @classmethod
    def from_components(
        cls,
        x: ComponentRecord,
        y: ComponentRecord,
        z: ComponentRecord | None = None,
        *,
        t_eq: float = 0.0,
        label: str | None = None,
        notes: Sequence[str] = (),
    ) -> "GroundMotion":
        """Assemble X, Y, Z from three `ComponentRecord`s (Z may be `None`: zero vertical, noted).

        Components with different dt are linearly resampled to the finest dt; components of unequal
        length are zero-padded at the end to the longest.
        """
        recs = [x, y, z]
        notes = list(notes)
        if z is None:
            notes.append("no vertical component: Z is zero")
        present = [r for r in recs if r is not None]
        dt = min(r.dt for r in present)
        arrays = []
        for r in recs:
            if r is None:
                arrays.append(None)
                continue
            a = np.asarray(r.acc, dtype=np.float64)
            if abs(r.dt - dt) > 1e-9 * dt:
                a = _resample_linear(a, r.dt, dt)
                notes.append(f"{r.component or r.source}: resampled from dt={r.dt:g} s to {dt:g} s")
            arrays.append(a)
        n = max(a.shape[0] for a in arrays if a is not None)
        acc = np.zeros((3, n))
        for i, a in enumerate(arrays):
            if a is not None:
                acc[i, : a.shape[0]] = a
        lens = sorted({a.shape[0] for a in arrays if a is not None})
        if len(lens) > 1:
            notes.append(f"components of unequal length {lens}: zero-padded at the end to {n}")
        names = tuple(_component_name(r, AXES[i]) for i, r in enumerate(recs))
        sources = tuple(r.source if r is not None else "" for r in recs)
        if label is None:
            label = ", ".join(s for s in (x.event, x.station) if s)
        return cls(acc, dt, float(t_eq), names=names, sources=sources, label=label, notes=notes)

    @classmethod
    def from_files(cls, x_file, y_file, z_file=None, *, t_eq: float = 0.0, **read_kw) -> "GroundMotion":
        """Read X, Y and (optionally) Z from files (any format, see `read_record_file`)."""
        x = read_record_file(x_file, **read_kw)
        y = read_record_file(y_file, **read_kw)
        z = read_record_file(z_file, **read_kw) if z_file is not None else None
        return cls.from_components(x, y, z, t_eq=t_eq)

    @classmethod
    def from_folder(cls, path, *, t_eq: float = 0.0, swap_horizontals: bool = False) -> "GroundMotion":
        """The three components of one station folder (PEER AT2, K-NET or CSV files).

        Files are taken in sorted file-name order (`folder_record_files`): AT2 and K-NET files by content,
        CSV files when named as components (`X_H1.csv`, `X_H2.csv`, `X_V.csv`, units from their headers);
        other files are ignored.
        A component is vertical when its header component is UP/DWN/DOWN/V/UD/U-D/VER/Z, or its file name
        ends in UP, DWN, V or UD (before the extension; for K-NET the extension `.UD`). The RSN5 file named
        DWN with header UP and the RSN230 file with header component `NA` are handled this way. The two
        horizontals in file order become X (H1) and Y (H2), unless `swap_horizontals` (for a K-NET
        folder file order gives X = E-W, Y = N-S; the paper puts N-S along X: pass `swap_horizontals=True`). With only
        two
        horizontals the vertical is zero and a note says so. The vertical is used with the sign in the
        file (Z up).
        """
        folder = Path(path)
        src = str(folder)
        files, ignored = folder_record_files(folder)
        recs = [read_record_file(f) for f in files]
        horiz, vert = split_components(recs)
        found = ", ".join(Path(r.source).name for r in recs) or "none"
        if len(vert) > 1 or len(horiz) != 2:
            raise VbiInputError(
                f"found {len(horiz)} horizontal and {len(vert)} vertical components ({found}); "
                "expected 2 horizontals and at most 1 vertical",
                source=src,
            )
        h1, h2 = (horiz[1], horiz[0]) if swap_horizontals else (horiz[0], horiz[1])
        notes = [f"ignored non-record files: {', '.join(ignored)}"] if ignored else []
        for r in vert:
            if r.component.upper() in ("DWN", "DOWN"):
                notes.append(f"{Path(r.source).name}: header component {r.component}; used as Z up as stored")
        return cls.from_components(h1, h2, vert[0] if vert else None, t_eq=t_eq, notes=notes)

    # ------------------------------------------------------------------ properties

    @property
    def n(self) -> int:
        """Number of stored samples (including any zero padding)."""
        return int(self.acc.shape[-1])

    @property
    def duration(self) -> Float[Array, ""]:
        """Record duration (n_valid - 1) dt, s."""
        return (self.n_valid - 1) * self.dt

    @property
    def time(self) -> Float[Array, " n"]:
        """Analysis times of the samples, t_start + k dt, s."""
        return self.t_start + jnp.arange(self.n) * self.dt

    @property
    def pga(self) -> Float[Array, "3"]:
        """Peak ground acceleration per component (X, Y, Z), m/s^2."""
        return jnp.max(jnp.abs(self.acc), axis=-1)

    # ------------------------------------------------------------------ jittable transforms

    def scale(self, factor) -> "GroundMotion":
        """All components times `factor` (jittable, differentiable in `factor`)."""
        f = jnp.asarray(factor, dtype=jnp.float64)
        return eqx.tree_at(lambda m: (m.acc, m.vel, m.disp), self, (self.acc * f, self.vel * f, self.disp * f))

    def scale_to_pga(self, target_m_s2, component: str = "horizontal") -> "GroundMotion":
        """Scale all components by one factor so that a chosen PGA equals `target_m_s2` (m/s^2).

        `component`: `"horizontal"` (the larger of the X and Y PGAs), `"vector"` (the peak of the
        horizontal vector sum sqrt(X^2 + Y^2)), `"X"`, `"Y"` or `"Z"`. Ratios between components are kept.
        """
        comp = str(component)
        key = comp.upper()
        if key == "HORIZONTAL":
            ref = jnp.maximum(self.pga[0], self.pga[1])
        elif key == "VECTOR":
            ref = jnp.max(jnp.hypot(self.acc[0], self.acc[1]))
        elif key in AXES:
            ref = self.pga[AXES.index(key)]
        else:
            raise VbiInputError(
                f"{comp!r}; expected 'horizontal', 'vector', 'X', 'Y' or 'Z'", source="scale_to_pga", field="component"
            )
        if not isinstance(ref, jax.core.Tracer) and float(ref) == 0.0:
            raise VbiInputError(f"the {comp} PGA is zero; cannot scale it", source="scale_to_pga", field="component")
        return self.scale(jnp.asarray(target_m_s2, dtype=jnp.float64) / ref)

    def rotate(self, angle_rad) -> "GroundMotion":
        """Horizontal components from record axes to bridge axes.

        The bridge X axis lies at `angle_rad` (rad, counter-clockwise seen from above, Z up) from the
        record's X axis: X' = cos(a) X + sin(a) Y, Y' = -sin(a) X + cos(a) Y; Z is unchanged. Jittable and
        differentiable in the angle.
        """
        a = jnp.asarray(angle_rad, dtype=jnp.float64)
        c, s = jnp.cos(a), jnp.sin(a)
        rot = jnp.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        return eqx.tree_at(lambda m: (m.acc, m.vel, m.disp), self, (rot @ self.acc, rot @ self.vel, rot @ self.disp))

    def with_arrival(self, t_eq) -> "GroundMotion":
        """The same record arriving at analysis time `t_eq` (s)."""
        return eqx.tree_at(lambda m: m.t_start, self, jnp.asarray(t_eq, dtype=jnp.float64))

    def smooth(self) -> "GroundMotion":
        """The same samples, with `ground_acceleration` interpolating them by Catmull-Rom cubics (C1 in time)
        instead of straight lines. For gradients with respect to the speed: the run's step times move with
        it, and a linear interpolant puts a kink in the response at every sample a step crosses."""
        return _with_interpolation(self, "cubic")

    def without_metadata(self) -> "GroundMotion":
        """The same arrays with default static metadata.

        Static fields are part of the pytree structure, so records with different labels compile
        separately under jit; strip them when one compiled function should serve many records.
        """
        return GroundMotion(self.acc, self.dt, self.t_start, self.n_valid)

    # ------------------------------------------------------------------ set-up transforms (NumPy)

    def _valid_numpy(self) -> np.ndarray:
        return np.asarray(self.acc)[:, : int(self.n_valid)]

    def _rebuild(self, acc: np.ndarray, dt: float, notes: Sequence[str] = ()) -> "GroundMotion":
        return GroundMotion(
            acc,
            dt,
            self.t_start,
            names=self.names,
            sources=self.sources,
            label=self.label,
            notes=tuple(self.notes) + tuple(notes),
        )

    def resample(self, dt: float) -> "GroundMotion":
        """Resample to `dt` (s) by linear interpolation of the samples (set-up, NumPy).

        The new record spans the same duration (last sample at or before the old end). No anti-alias
        filter is applied: when `dt` is coarser, content above 1/(2 dt) Hz aliases; low-pass first.
        """
        dt = check_positive(dt, "dt", source="GroundMotion.resample")
        acc = np.stack([_resample_linear(a, float(self.dt), dt) for a in self._valid_numpy()])
        return self._rebuild(acc, dt, notes=(f"resampled to dt={dt:g} s",))

    def baseline_correct(self, order: int = 1, method: str = "acceleration") -> "GroundMotion":
        """Remove a polynomial baseline (set-up, NumPy; least squares over the valid samples).

        - `method="acceleration"`: fit a polynomial of degree `order` in t to the acceleration and
          subtract it (order 0 removes the mean).
        - `method="velocity"`: fit v(t) ~ sum_{j=1}^{order+1} c_j t^j (no constant: v(0) = 0) to the
          velocity integrated from the acceleration, and subtract its derivative sum_j j c_j t^(j-1) from
          the acceleration, which removes the velocity drift.
        """
        order = int(order)
        if order < 0:
            raise VbiInputError(f"order = {order}; expected >= 0", source="baseline_correct", field="order")
        a = self._valid_numpy()
        dt = float(self.dt)
        t = np.arange(a.shape[1]) * dt
        tn = t / max(t[-1], dt)  # scaled time for a well-conditioned fit
        if method == "acceleration":
            V = np.vander(tn, order + 1, increasing=True)
            coef, *_ = np.linalg.lstsq(V, a.T, rcond=None)
            corr = (V @ coef).T
        elif method == "velocity":
            v = _integrate_numpy(a, dt, a.shape[1])[0]
            powers = np.arange(1, order + 2)
            V = tn[:, None] ** powers[None, :]
            coef, *_ = np.linalg.lstsq(V, v.T, rcond=None)
            dV = powers[None, :] * tn[:, None] ** (powers[None, :] - 1) / max(t[-1], dt)
            corr = (dV @ coef).T
        else:
            raise VbiInputError(
                f"{method!r}; expected 'acceleration' or 'velocity'", source="baseline_correct", field="method"
            )
        return self._rebuild(a - corr, dt, notes=(f"baseline corrected ({method}, order {order})",))


#: the file-name endings (before the extension) that make a CSV / column-text file a component of its station
#: folder: `_H1`, `_H2`, `_V`, or an ending the AT2 files of the suite use (UP, DWN, UD, E, N, EW, NS, an
#: azimuth such as 090)
CSV_COMPONENT_NAME = re.compile(r"[-_.](H1|H2|V|UP|DWN|UD|E|N|EW|NS|\d{3})$", re.IGNORECASE)


def folder_record_files(folder) -> tuple[list[Path], list[str]]:
    """The accelerogram files of one station folder as `GroundMotion.from_folder` takes them.

    Arguments:
        folder: the station folder.

    Returns:
        (the files it reads, in sorted file-name order: the PEER AT2 and K-NET files by content and the CSV
        files named as components (`CSV_COMPONENT_NAME`: `X_H1.csv`, `X_H2.csv`, `X_V.csv`), their units from
        their headers as `read_csv_record` reads them; the names of the other files (other CSV or text
        files, empty or unreadable ones), which it ignores). Hidden files are skipped."""
    folder = Path(folder)
    if not folder.is_dir():
        raise VbiInputError("expected a folder of record files", source=str(folder))
    files: list[Path] = []
    ignored: list[str] = []
    for f in sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")):
        try:
            text, _ = _read_text(f)
            fmt = detect_format(text)
        except VbiInputError:
            ignored.append(f.name)
            continue
        if fmt == "CSV" and not CSV_COMPONENT_NAME.search(f.stem):
            ignored.append(f.name)
            continue
        files.append(f)
    return files, ignored


def split_components(recs: Sequence[ComponentRecord]) -> tuple[list[ComponentRecord], list[ComponentRecord]]:
    """(horizontals, verticals) of a station's components, each in the given order; vertical as
    `GroundMotion.from_folder` decides it (header component or file name, see there)."""
    return [r for r in recs if not _is_vertical(r)], [r for r in recs if _is_vertical(r)]


def _resample_linear(a: np.ndarray, dt_old: float, dt_new: float) -> np.ndarray:
    t_end = (a.shape[0] - 1) * dt_old
    n_new = int(np.floor(t_end / dt_new * (1 + 1e-12))) + 1
    t_new = np.arange(n_new) * dt_new
    return np.interp(t_new, np.arange(a.shape[0]) * dt_old, a)


def _component_name(r: ComponentRecord | None, axis: str) -> str:
    if r is None:
        return "zero"
    comp = r.component.strip()
    if comp.upper() in ("", "NA", "N/A"):  # e.g. RSN230 180: only the file name tells
        comp = Path(r.source).stem or axis
    return f"{r.station} {comp}".strip()


_VERTICAL_LABELS = {"UP", "DWN", "DOWN", "V", "UD", "U-D", "VER", "VERT", "Z"}


def _is_vertical(r: ComponentRecord) -> bool:
    if r.component.strip().upper() in _VERTICAL_LABELS:
        return True
    name = Path(r.source).name.upper()
    stem, _, ext = name.rpartition(".")
    if r.format == "K-NET" and re.fullmatch(r"UD\d?", ext):
        return True
    return bool(re.search(r"(UP|DWN|UD|[-_]V|[^A-Z]V)$", stem or name))


# ---------------------------------------------------------------------------------------- evaluation


def _with_interpolation(motion, kind):
    new = object.__new__(GroundMotion)
    for f in dataclasses.fields(GroundMotion):
        object.__setattr__(new, f.name, getattr(motion, f.name))
    object.__setattr__(new, "interpolation", kind)
    return new


def _locate(motion: GroundMotion, t):
    """Sample index k, fraction in [0, 1) and the clamped local time for analysis time t."""
    n = motion.acc.shape[-1]
    u = (jnp.asarray(t, dtype=jnp.float64) - motion.t_start) / motion.dt
    last = (motion.n_valid - 1).astype(jnp.float64)
    uc = jnp.clip(u, 0.0, last)
    k = jnp.clip(jnp.floor(uc), 0, n - 2).astype(jnp.int64)
    frac = uc - k
    return u, uc, k, frac, last


@jax.jit
def ground_acceleration(motion: GroundMotion, t) -> Float[Array, "3"]:
    """Ground acceleration (X, Y, Z), m/s^2, at analysis time `t` (s).

    Linear interpolation of the samples at t - t_start (Catmull-Rom cubics for a `smooth()` motion); zero
    before the arrival t_start and after the last valid sample. Pure jnp: jittable, vmappable over motions and t,
    differentiable in t, t_start and
    a scale factor.
    """
    u, _, k, _, last = _locate(motion, t)
    frac = u - k  # unclamped inside the record, so d/dt and d/dt_start are the slope
    a0 = motion.acc[:, k]
    a1 = motion.acc[:, k + 1]
    if motion.interpolation == "cubic":
        # Catmull-Rom through the samples (end samples repeated): C1, exact at the samples
        n = motion.acc.shape[-1]
        am = motion.acc[:, jnp.maximum(k - 1, 0)]
        ap = motion.acc[:, jnp.minimum(k + 2, n - 1)]
        x = frac
        val = a0 + 0.5 * x * (a1 - am + x * (2.0 * am - 5.0 * a0 + 4.0 * a1 - ap + x * (3.0 * (a0 - a1) + ap - am)))
    else:
        val = a0 + frac * (a1 - a0)
    inside = (u >= 0.0) & (u <= last)
    return jnp.where(inside, val, 0.0)


@jax.jit
def ground_velocity(motion: GroundMotion, t) -> Float[Array, "3"]:
    """Ground velocity (X, Y, Z), m/s, at analysis time `t` (s).

    The exact integral from rest of the linearly interpolated acceleration (what `ground_acceleration`
    returns): zero before arrival, a quadratic between samples, constant (its final value) after the
    record ends. No baseline correction is applied unless the motion was built with `baseline_correct`.
    """
    u, uc, k, frac, _ = _locate(motion, t)
    dt = motion.dt
    tau = frac * dt
    a0, a1 = motion.acc[:, k], motion.acc[:, k + 1]
    v = motion.vel[:, k] + a0 * tau + (a1 - a0) * tau**2 / (2.0 * dt)
    return jnp.where(u >= 0.0, v, 0.0)


@jax.jit
def ground_displacement(motion: GroundMotion, t) -> Float[Array, "3"]:
    """Ground displacement (X, Y, Z), m, at analysis time `t` (s).

    The exact double integral from rest of the linearly interpolated acceleration: zero before arrival,
    a cubic between samples, and after the record ends growing linearly with the final velocity (the
    drift of an uncorrected record; use `GroundMotion.baseline_correct(method="velocity")` to remove it).
    """
    u, uc, k, frac, _ = _locate(motion, t)
    dt = motion.dt
    tau = frac * dt
    a0, a1 = motion.acc[:, k], motion.acc[:, k + 1]
    v0 = motion.vel[:, k]
    d = motion.disp[:, k] + v0 * tau + a0 * tau**2 / 2.0 + (a1 - a0) * tau**3 / (6.0 * dt)
    v_end = v0 + a0 * tau + (a1 - a0) * tau**2 / (2.0 * dt)
    d = d + v_end * (u - uc) * dt  # after the end: constant velocity
    return jnp.where(u >= 0.0, d, 0.0)
