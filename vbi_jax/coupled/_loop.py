"""The fixed-step loop: one run's grid, its vector field as a strategy, one step, one driver.

Every fixed-step computation (`simulate`, `simulate_shared`, the campaign's exact and shared-schedule
chunks and their pre-earthquake prefixes, `vbi_jax.sensitivity.smooth_response`) is

    run = Run(field, t0, dt, solver)                # field: CoupledField or SharedScheduleField
    carry = start(run, observers, y0)               # RunCarry at t0, the observers started
    carry, rows = drive(run, observers, carry, steps=n)      # or until=k_end (traced)
    outputs = [o.finalise(run, v) for o, v in zip(observers, carry.observed)]

The field evaluated at every step's end gives the observers their sample and is the next step's first
Runge-Kutta stage (`ScanRungeKutta` takes it from the carry), so observing costs no field evaluation.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int, PyTree

from ..ground import GroundMotion
from ..integrate import ScanRungeKutta
from ..vehicle import LinearVehicle, steady_state
from ._field import CoupledAux, coupled_accelerations
from ._system import CoupledState, CoupledSystem, initial_state_from


def step_count(t0: float, t_end: float, dt: float) -> int:
    """Steps of `dt` (s) from `t0` to `t_end` (s): the fewest that reach `t_end` (at least one; a millionth of
    a nanostep of rounding does not add a step)."""
    return max(int(math.ceil((float(t_end) - float(t0)) / float(dt) - 1e-9)), 1)


class StepGrid(eqx.Module):
    """A fixed-step time grid: t_k = `t0` + k `dt` (s), k = 0 .. `n_steps`.

    `n_steps` is a Python int (static: a scan of that length) or an integer array (traced: a `while_loop`,
    one program for runs of any length)."""

    t0: Float[Array, ""]
    dt: Float[Array, ""]
    n_steps: int | Int[Array, ""]

    @classmethod
    def spanning(cls, t0: float, t_end: float, dt: float) -> StepGrid:
        """The grid of step `dt` (s) from `t0` that reaches `t_end` (s) (`step_count`)."""
        return cls(jnp.asarray(float(t0)), jnp.asarray(float(dt)), step_count(t0, t_end, dt))

    def time(self, k):
        """Time (s) after `k` steps."""
        return self.t0 + k * self.dt


# ------------------------------------------------------------------------------------------ the field


class AbstractField(eqx.Module):
    """A run's vector field: `field(t, state)` -> (the state's derivative as a `CoupledState`, `CoupledAux`).

    A field has the attributes `system` (`CoupledSystem`) and `linear` (`LinearVehicle`, or None for the
    exact vehicle kinematics); `batched`: whether the states carry a leading axis of members (a
    shared-schedule batch)."""

    batched: ClassVar[bool] = False

    @abc.abstractmethod
    def __call__(self, t, state: CoupledState) -> tuple[CoupledState, CoupledAux]:
        """The derivative and the wheel forces at time `t` (s)."""


class CoupledField(AbstractField):
    """The coupled system's own field (`coupled_accelerations`) under one ground motion.

    Fields: `system`; `motion` (`GroundMotion`, or None: no earthquake); `linear` (`LinearVehicle`: the
    linearised vehicle; None: the exact vehicle kinematics)."""

    system: CoupledSystem
    motion: GroundMotion | None
    linear: LinearVehicle | None

    def __call__(self, t, state):
        qvdd, qbdd, aux = coupled_accelerations(self.system, t, state, self.motion, self.linear)
        return CoupledState(state.qv_dot, qvdd, state.qb_dot, qbdd), aux


def vector_field(t, y: CoupledState, field: AbstractField) -> CoupledState:
    """diffrax's vector field of a run: `field`'s derivative at time `t` (s) (`args` is the field)."""
    return field(t, y)[0]


# ------------------------------------------------------------------------------------------ the run


class Run(eqx.Module):
    """What a fixed-step run holds fixed: its `field` (an `AbstractField`), the start time `t0` (s, step 0),
    the step `dt` (s) and the explicit `solver` (a `ScanRungeKutta` reuses the field at each step's end as
    the next step's first stage)."""

    field: AbstractField
    t0: Float[Array, ""]
    dt: Float[Array, ""]
    solver: dfx.AbstractSolver

    @property
    def system(self) -> CoupledSystem:
        return self.field.system

    @property
    def linear(self) -> LinearVehicle | None:
        return self.field.linear

    def time(self, k):
        """Time (s) after `k` steps."""
        return self.t0 + k * self.dt


class RunCarry(eqx.Module):
    """The loop's carry: `k` steps taken, the `state` at t0 + k dt, the solver's state (for `ScanRungeKutta`
    the field at that time, the next step's first stage) and one value per observer (`observed`; per member
    of a batch, leading axis, for the observers that are not `batch_level`).

    `fresh`: None for a started carry; for a lazy one (`start(..., lazy=True)`) whether it is still to be
    started (the field not yet evaluated at `state`, the observers not started; solver state and observed
    values zeros until then)."""

    k: Int[Array, ""]
    state: CoupledState
    solver_state: PyTree
    observed: tuple
    fresh: Bool[Array, ""] | None = None


def start_state(system: CoupledSystem, linear: LinearVehicle | None, y0: CoupledState | None = None) -> CoupledState:
    """A run's initial state: `y0` if given, else every vehicle in steady curving (the `linear` vehicle's
    `q_ref`, or the exact model's `steady_state` for None) and the bridge at rest (`initial_state_from`).
    Traced inside the run, so the steady state is solved once and differentiably."""
    if y0 is not None:
        return y0
    train = system.train
    q0 = steady_state(train.vehicle, system.track, train.speed)[0] if linear is None else linear.q_ref
    return initial_state_from(system, q0)


def _observe(run: Run, observers: tuple, method: str, values, *args):
    """Each observer's `init(run, t, state, aux)` (`values` None) or `update(run, value, k, t, state, aux)`,
    per member of a batched run (vmapped over the value, state and aux) unless the observer is
    `batch_level`."""
    out = []
    for i, o in enumerate(observers):
        fn = getattr(o, method)
        prev = () if values is None else (values[i],)
        if run.field.batched and not o.batch_level:
            axes = (None, None, 0, 0) if values is None else (None, 0, None, None, 0, 0)
            fn = jax.vmap(fn, in_axes=axes)
        out.append(fn(run, *prev, *args))
    return tuple(out)


def start(run: Run, observers: tuple, y0: CoupledState, k0=0, *, lazy: bool = False) -> RunCarry:
    """The carry at step `k0` (default 0, time t0 + k0 dt) from the state `y0`, the observers started there.

    Arguments:
        run: the `Run`.
        observers: a tuple of `AbstractObserver`.
        y0: the state at step `k0` (a leading member axis for a batched field).
        k0: the step index of `y0`.
        lazy: (a `ScanRungeKutta` run driven `until` a step) leave the start to the loop: its first iteration
            evaluates the field at `y0` (a step of length zero) and starts the observers, so that the program
            holds the field once, where a start of its own would be a second copy to compile.

    Returns:
        The `RunCarry` (`fresh` where `lazy`)."""
    t = run.time(k0)
    if lazy:
        if not isinstance(run.solver, ScanRungeKutta):
            raise ValueError(f"start: a lazy start needs a ScanRungeKutta solver, got {type(run.solver).__name__}")
        f0, observed = jax.eval_shape(lambda: _started(run, observers, t, y0))
        f0, observed = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), (f0, observed))
        return RunCarry(jnp.asarray(k0), y0, f0, observed, jnp.asarray(True))
    f0, observed = _started(run, observers, t, y0)
    if not isinstance(run.solver, ScanRungeKutta):
        f0 = run.solver.init(dfx.ODETerm(vector_field), t, t + run.dt, y0, run.field)
    return RunCarry(jnp.asarray(k0), y0, f0, observed)


def _started(run: Run, observers: tuple, t, y0):
    """(the field's derivative at (`t`, `y0`), the observers started there)."""
    f0, aux0 = run.field(t, y0)
    return f0, _observe(run, observers, "init", None, t, y0, aux0)


def step(run: Run, observers: tuple, carry: RunCarry):
    """One step: (the carry after it, (its end time, state, aux)). A `fresh` carry is started instead (a step
    of length zero: the field at its state, the observers started; `k` unchanged)."""
    ta = run.time(carry.k)
    tb = ta + run.dt
    fresh = carry.fresh
    if isinstance(run.solver, ScanRungeKutta):  # the field once in the program: the end is the last stage
        tb = tb if fresh is None else jnp.where(fresh, ta, tb)
        y1, ss1, aux = run.solver.step_evaluated(run.field, ta, tb, carry.state, carry.solver_state)
    else:
        term = dfx.ODETerm(vector_field)
        y1, _, _, ss1, _ = run.solver.step(term, ta, tb, carry.state, run.field, carry.solver_state, False)
        _, aux = run.field(tb, y1)
    k1 = carry.k + 1

    def update():
        return _observe(run, observers, "update", carry.observed, k1, tb, y1, aux)

    if fresh is None:
        return RunCarry(k1, y1, ss1, update()), (tb, y1, aux)

    def begin():
        new = _observe(run, observers, "init", None, ta, y1, aux)
        return jax.tree_util.tree_map(lambda n, o: jnp.asarray(n, o.dtype), new, carry.observed)

    observed = jax.lax.cond(fresh, begin, update)
    return RunCarry(jnp.where(fresh, carry.k, k1), y1, ss1, observed, jnp.zeros_like(fresh)), (tb, y1, aux)


def _split(n_steps: int) -> tuple[int, int]:
    """(outer, inner) with outer * inner = `n_steps`, inner the largest divisor up to sqrt(n_steps)."""
    inner = max(int(math.isqrt(n_steps)), 1)
    while n_steps % inner:
        inner -= 1
    return n_steps // inner, inner


def drive(
    run: Run,
    observers: tuple,
    carry: RunCarry,
    *,
    steps: int | None = None,
    until=None,
    save_every: int | None = None,
    history: Callable | None = None,
    checkpoint: bool = False,
):
    """Step a run: `steps` more steps (a static count: a scan, differentiable) or until `until` steps are
    taken (a traced count: a `while_loop`, one program for runs of any length; nothing is done when
    `carry.k >= until`).

    Arguments:
        run, observers, carry: the run, its observers and its carry (`start`).
        steps: the number of steps (static), or None with `until`.
        until: the step index to stop at (an integer, traced), or None with `steps`.
        save_every: with `steps`, the steps are taken in chunks of this many (default: one chunk), and
            `history(t, state, aux)` (if given) makes a row at each chunk's end.
        history: a function of (time, state, aux) giving a pytree row, or None.
        checkpoint: with `steps` (and no history), checkpoint each step and chunks of about sqrt(steps)
            steps (`jax.checkpoint`), so that reverse mode stores O(sqrt(steps)) states.

    Returns:
        (the carry after the steps, the history rows stacked along a leading axis, or None)."""
    if (steps is None) == (until is None):
        raise ValueError("drive: give exactly one of steps (static) and until (traced)")
    if until is not None:
        return jax.lax.while_loop(lambda c: _more(c, until), lambda c: step(run, observers, c)[0], carry), None
    if carry.fresh is not None:
        raise ValueError("drive: a lazy carry (start(..., lazy=True)) is driven until a step, not for steps")
    if checkpoint:
        n_outer, n_inner = _split(int(steps))

        @jax.checkpoint
        def one(c, _):
            return step(run, observers, c)[0], None

        @jax.checkpoint
        def chunk_ck(c, _):
            return jax.lax.scan(one, c, None, length=n_inner)[0], None

        return jax.lax.scan(chunk_ck, carry, None, length=n_outer)[0], None
    per = int(steps) if save_every is None else int(save_every)

    def chunk(c, _):
        # the step index rides in the carry (no per-step input array: memory independent of the step count)
        c, (tb, st, aux) = jax.lax.scan(lambda c, _: step(run, observers, c), c, None, length=per)
        last = jax.tree_util.tree_map(lambda x: x[-1], (tb, st, aux))
        return c, (history(*last) if history is not None else None)

    return jax.lax.scan(chunk, carry, None, length=max(-(-int(steps) // per), 1))


def _more(carry: RunCarry, until):
    """Whether a while-loop drive takes another iteration: steps left, or a lazy carry to start."""
    more = carry.k < until
    return more if carry.fresh is None else more | carry.fresh


def drive_keeping(run: Run, observers: tuple, carry: RunCarry, *, until, keep):
    """`drive(run, observers, carry, until=until)` that also returns the carry after `keep` steps (traced),
    in one loop (one field in the program where two drives would hold two).

    Returns:
        (the carry after `keep` steps (`carry` itself where `keep` <= `carry.k`, once started where it is
        lazy; the end's where `keep` >= `until`), the carry after `until` steps)."""
    keep = jnp.minimum(keep, until)

    def body(c):
        new, kept = c
        new = step(run, observers, new)[0]
        kept = jax.tree_util.tree_map(lambda n, o: jnp.where(new.k == keep, n, o), new, kept)
        return new, kept

    end, kept = jax.lax.while_loop(lambda c: _more(c[0], until), body, (carry, carry))
    return kept, end


def quiet_steps(t0: float, dt: float, arrival: float, n_steps: int) -> int:
    """The number of steps k (0..n_steps) of a run starting at `t0` (s) with step `dt` (s) over which a ground
    motion arriving at `arrival` (s) is still exactly zero: every RK stage of the first k steps and the
    field at their end (the next step's first stage) lie before the arrival, to a millionth of a step. The
    run's first k steps are then the earthquake-free run's."""
    x = (float(arrival) - float(t0)) / float(dt)
    if not math.isfinite(x):
        return int(n_steps) if x > 0 else 0
    return int(min(max(math.ceil(x - 1e-6) - 1, 0), int(n_steps)))
