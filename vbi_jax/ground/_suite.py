"""Several three-component records on one common dt, zero-padded to one length, for `jax.vmap` over records."""

from __future__ import annotations

from typing import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._errors import VbiInputError, check_positive
from ._record import GroundMotion


class RecordSuite(eqx.Module):
    """Several three-component records on one common dt, zero-padded to one length for batching.

    - `acc`: (r, 3, n) accelerations, m/s^2; `dt`: the common sampling interval, s.
    - `n_valid`: samples that belong to each record; `t_start`: arrival time of each record, s.
    - `names`: one label per record (static).

    `suite[i]` is record i as a `GroundMotion` (zero-padded, with its `n_valid`); `suite.motions()` is one
    `GroundMotion` whose leaves carry a
    leading record axis, for `jax.vmap(ground_acceleration, in_axes=(0, None))(suite.motions(), t)`.
    """

    acc: Float[Array, "r 3 n"]
    dt: Float[Array, ""]
    n_valid: Int[Array, " r"]
    t_start: Float[Array, " r"]
    names: tuple[str, ...] = eqx.field(static=True)

    def __init__(self, acc, dt, n_valid, t_start=None, *, names: Sequence[str] | None = None):
        acc = jnp.asarray(acc, dtype=jnp.float64)
        if acc.ndim != 3 or acc.shape[1] != 3:
            raise VbiInputError(
                f"acc has shape {tuple(acc.shape)}; expected (r, 3, n)", source="RecordSuite", field="acc"
            )
        r = acc.shape[0]
        self.acc = acc
        self.dt = jnp.asarray(dt, dtype=jnp.float64)
        self.n_valid = jnp.asarray(n_valid, dtype=jnp.int64)
        self.t_start = jnp.zeros(r) if t_start is None else jnp.asarray(t_start, dtype=jnp.float64)
        self.names = tuple(names) if names is not None else tuple(f"record {i}" for i in range(r))

    @classmethod
    def from_motions(cls, motions: Sequence[GroundMotion], *, dt: float | None = None) -> "RecordSuite":
        """Stack motions: resampled (linearly) to `dt` (default: the finest dt among them), zero-padded."""
        motions = list(motions)
        if not motions:
            raise VbiInputError("no motions given; expected at least one", source="RecordSuite.from_motions")
        dts = [float(m.dt) for m in motions]
        dt = min(dts) if dt is None else check_positive(dt, "dt", source="RecordSuite.from_motions")
        rs = [m if abs(float(m.dt) - dt) <= 1e-9 * dt else m.resample(dt) for m in motions]
        arrs = [np.asarray(m.acc)[:, : int(m.n_valid)] for m in rs]
        n = max(a.shape[1] for a in arrs)
        acc = np.zeros((len(arrs), 3, n))
        for i, a in enumerate(arrs):
            acc[i, :, : a.shape[1]] = a
        names = tuple(m.label or f"record {i}" for i, m in enumerate(motions))
        return cls(
            acc,
            dt,
            [a.shape[1] for a in arrs],
            [float(m.t_start) for m in motions],
            names=names,
        )

    @classmethod
    def from_folders(cls, folders: Sequence, *, dt: float | None = None, **kw) -> "RecordSuite":
        """One record per station folder (see `GroundMotion.from_folder`), stacked."""
        return cls.from_motions([GroundMotion.from_folder(f, **kw) for f in folders], dt=dt)

    def __len__(self) -> int:
        return int(self.acc.shape[0])

    def __getitem__(self, i: int) -> GroundMotion:
        i = int(i)
        if not -len(self) <= i < len(self):
            raise IndexError(f"record {i} out of range for a suite of {len(self)}")
        # kept padded (n_valid marks the end), so every record has one shape and one compiled function
        return GroundMotion(self.acc[i], self.dt, self.t_start[i], self.n_valid[i], label=self.names[i])

    def motions(self) -> GroundMotion:
        """All records as one `GroundMotion` with a leading record axis on every leaf (for vmap)."""
        return jax.vmap(lambda a, nv, ts: GroundMotion(a, self.dt, ts, nv, label="suite"))(
            self.acc, self.n_valid, self.t_start
        )
