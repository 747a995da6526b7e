"""The reference path: the coupled run with an adaptive diffrax solver, the check of the production path.

The same field as the production path (`vbi_jax.coupled._loop.CoupledField`) under a PID step-size
controller on a scaled state, as the paper's variable-order stiff solver; the peaks and statuses come from
the production path's `PeakObserver` over the dense output at the save times. Far slower.
"""

from __future__ import annotations

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import VbiInputError, check_positive
from .._status import run_status
from ..ground import GroundMotion
from ..metrics import EN14363Evaluation, evaluate_en14363_history, window_inside
from ..vehicle import N_DOF, LinearVehicle, wheel_arc_lengths
from ._loop import CoupledField, Run, start_state, vector_field
from ._observers import window_end
from ._simulate import (
    SimulationResult,
    VehicleModel,
    arrival_time,
    history_row,
    production_observers,
    run_en14363_setup,
    run_window,
    vehicle_model_of,
)
from ._system import CoupledState, CoupledSystem
from ._window import PeakWindow, as_peak_window


def state_scales(system: CoupledSystem, length: float = 1e-3, velocity: float = 1e-2) -> CoupledState:
    """Scales of the state (its typical magnitudes): vehicle DOFs `length` (m or rad), rates `velocity`, modal
    coordinates such that each mode's largest deck displacement is `length`. The adaptive reference path
    controls the error of state / scale, so its tolerances are relative to these (not to metres: the
    paper's absolute 1e-4 in metres would be a fifth of the deck's response)."""
    dm = jnp.max(jnp.abs(system.modal.deck_modes[..., :3]), axis=(1, 2))
    sb = length / jnp.maximum(dm, 1e-30)
    n = system.n_vehicles
    return CoupledState(jnp.full((n, N_DOF), length), jnp.full((n, N_DOF), velocity), sb, sb * (velocity / length))


def _scaled_field(t, z, args):
    field, S = args
    y = jax.tree_util.tree_map(lambda a, b: a * b, z, S)
    f = vector_field(t, y, field)
    return jax.tree_util.tree_map(lambda a, b: a / b, f, S)


@eqx.filter_jit
def _reference_solve(field: CoupledField, y0, t0, t1, ts, rtol, atol, dt0, max_steps, solver):
    """The adaptive solve alone: (the states at the save times `ts`, diffrax's result code, its step count)."""
    system = field.system
    y0 = start_state(system, field.linear, y0)
    S = state_scales(system)
    z0 = jax.tree_util.tree_map(lambda a, b: a / b, y0, S)
    sol = dfx.diffeqsolve(
        dfx.ODETerm(_scaled_field),
        solver,
        t0,
        t1,
        dt0,
        z0,
        args=(field, S),
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=dfx.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        throw=False,
    )
    states = jax.tree_util.tree_map(lambda a, b: a * b, sol.ys, S)
    return states, sol.result, sol.stats["num_steps"]


def _reference_run(field: CoupledField, y0, t0, t1, ts, save_dt, rtol, atol, dt0, max_steps, drift_tolerance,
                   en14363, solver, window):  # fmt: skip
    """The reference run: the adaptive solve (`_reference_solve`), then the observers over its save times in a
    program of their own (`_reference_observe`), so that the solve compiles the same whatever is observed."""
    states, result, n_steps = _reference_solve(field, y0, t0, t1, ts, rtol, atol, dt0, max_steps, solver)
    res = _reference_observe(field, t0, ts, states, result, save_dt, drift_tolerance, en14363, solver, window)
    return res, n_steps


@eqx.filter_jit
def _reference_observe(field: CoupledField, t0, ts, states, result, save_dt, drift_tolerance, en14363, solver,
                       window):  # fmt: skip
    system = field.system
    aux = jax.vmap(lambda t, st: field(t, st)[1])(ts, states)
    # the saved samples through the production path's observer, the first starting it
    run = Run(field, t0, save_dt, solver)
    (peaks,) = production_observers(system, jnp.inf, None, drift_tolerance, window)
    first = jax.tree_util.tree_map(lambda a: a[0], (ts, states, aux))
    rest = jax.tree_util.tree_map(lambda a: a[1:], (ts, states, aux))

    def body(value, x):
        t, st, ax = x
        return peaks.update(run, value, 0, t, st, ax), None

    value, _ = jax.lax.scan(body, peaks.init(run, *first), rest)
    w = peaks.finalise(run, value)
    early = w.before(arrival_time(field.motion))
    status = run_status(
        nonfinite=w.nonfinite,
        drift=w.drift,
        solver=result != dfx.RESULTS.successful,
        contact_loss=jnp.isfinite(w.loss.time),
        before_earthquake=early,
    )
    hist = jax.vmap(lambda t, st, ax: history_row(t, st, ax, peaks.mid))(ts, states, aux)
    final = jax.tree_util.tree_map(lambda a: a[-1], states)
    sd = None
    if en14363 is not None:  # on the saved samples, the state steady at the first one
        pos = jax.vmap(lambda t, st: wheel_arc_lengths(system.train, t, st.qv))(ts, states)
        # each vehicle's sliding windows inside its window (n_t, n, 1), as the production path's
        end = window_end(peaks.vehicle_end, save_dt)[:, None]
        active = window_inside(en14363, ts[:, None, None], peaks.vehicle_begin[:, None], end)
        sd = evaluate_en14363_history(en14363, ts, aux.Q, aux.P, pos, active)
    return SimulationResult(
        peaks=w.peaks,
        status=status,
        contact_loss_time=w.loss.time,
        contact_loss_vehicle=w.loss.vehicle,
        contact_loss_wheel=w.loss.wheel,
        final_state=final,
        history=hist,
        en14363=sd,
        contact_loss_vehicle_time=w.loss.vehicle_time,
    )


def simulate_reference(
    system: CoupledSystem,
    motion: GroundMotion | None = None,
    *,
    t_end: float | None = None,
    save_dt: float = 1e-3,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    dt0: float = 1e-4,
    max_steps: int = 2_000_000,
    drift_tolerance: float = 1e-5,
    initial: CoupledState | None = None,
    vehicle_model: VehicleModel | str = VehicleModel.LINEARISED,
    t_start: float | None = None,
    en14363_evaluation: EN14363Evaluation | None = EN14363Evaluation(),
    solver: dfx.AbstractAdaptiveSolver | None = None,
    peak_window: PeakWindow | str | None = None,
) -> SimulationResult:
    """The reference path: the production run's equations with an adaptive solver under a PID controller.

    The state is scaled by `state_scales`, so `rtol` and `atol` are relative to 1 mm, 1 cm/s and each mode's
    1 mm of deck displacement. Peaks are taken at the save times; the whole history is returned, with the
    number of accepted and rejected steps in `result.history["n_steps"]`.

    Arguments:
        system, motion, t_end, drift_tolerance, initial, t_start, en14363_evaluation, peak_window: as
            `simulate` (EN 14363's evaluation on the save times, the state steady at the first one).
        save_dt: the interval of the save times (s).
        rtol, atol: the controller's tolerances on the scaled state.
        dt0: the first step (s).
        max_steps: the most steps before the run is flagged `Status.SOLVER`.
        vehicle_model: `VehicleModel.LINEARISED` (default) or `VehicleModel.EXACT` (its steady curving equal
            to the linearised model's to round-off).
        solver: an adaptive diffrax solver (default `diffrax.Kvaerno5()`, implicit: it factorises the dense
            Jacobian of the whole system, so use small systems or be patient; the exact vehicle model's
            Jacobian takes many minutes to compile: use an explicit one such as `diffrax.Tsit5()` there,
            which takes the steps the wheelsets' creep damping needs at tight tolerances). Run an
            exact-vehicle Tsit5 reference in a process pinned to one core (`taskset -c 0`, or
            `vbi_jax._jaxconfig.pin_to_one_cpu(0)` before the first computation): on two cores XLA:CPU can
            leave it waiting with every thread idle.

    Returns:
        The `SimulationResult`."""
    solver = dfx.Kvaerno5() if solver is None else solver
    if not isinstance(solver, dfx.AbstractAdaptiveSolver):
        raise VbiInputError(f"expected an adaptive diffrax solver instance, got {solver!r}", field="solver")
    save_dt = check_positive(save_dt, "save_dt")
    if isinstance(vehicle_model, LinearVehicle):
        raise VbiInputError("expected a VehicleModel, got a LinearVehicle", field="vehicle_model")
    t0, t_end = run_window(system, t_end, t_start)
    n = int(round((t_end - t0) / save_dt))
    if n < 1:
        raise VbiInputError(f"expected t_end at least save_dt = {save_dt:g} s after the start", field="t_end")
    ts = jnp.asarray(t0 + save_dt * np.arange(1, n + 1))
    field = CoupledField(system, motion, vehicle_model_of(system, vehicle_model))
    res, n_steps = _reference_run(
        field,
        initial,
        jnp.asarray(t0),
        jnp.asarray(t0 + n * save_dt),
        ts,
        jnp.asarray(save_dt),
        float(rtol),
        float(atol),
        float(dt0),
        int(max_steps),
        jnp.asarray(drift_tolerance),
        run_en14363_setup(system, save_dt, en14363_evaluation),
        solver,
        as_peak_window(peak_window),
    )
    hist = dict(res.history)
    hist["n_steps"] = n_steps
    return eqx.tree_at(lambda r: r.history, res, hist)


#: the signals `history_differences` compares by default
HISTORY_SIGNALS = (
    "wheel_load",
    "lateral_force",
    "car_acc_vertical",
    "car_acc_lateral",
    "midspan_vertical_m",
    "midspan_radial_m",
    "qb",
)


def history_differences(run: SimulationResult, ref: SimulationResult, signals=HISTORY_SIGNALS) -> dict:
    """The relative differences of two runs' histories, signal by signal.

    Arguments:
        run: the `SimulationResult` compared (e.g. a production run with `save_every=1`).
        ref: the reference `SimulationResult` (e.g. `simulate_reference` with `save_dt` the run's step); its
            save times must be the first rows of `run`'s.
        signals: keys of both results' `history` (default `HISTORY_SIGNALS`: wheel loads, lateral forces,
            car-body accelerations, midspan displacements, the bridge's modal coordinates `qb`).

    Returns:
        A dict signal -> the largest |run - ref| over `ref`'s save times, over `ref`'s largest |value|
        (dimensionless float). Raises `VbiInputError` if `ref`'s times are not the first rows of `run`'s."""
    t_ref = np.asarray(ref.history["time_s"])
    t_run = np.asarray(run.history["time_s"])[: t_ref.size]
    if t_run.size != t_ref.size or np.max(np.abs(t_run - t_ref)) > 1e-9:
        raise VbiInputError(
            f"expected the reference's {t_ref.size} save times to be the first rows of the run's "
            f"history ({t_run.size} rows compared)",
            field="history",
        )
    n = t_ref.size
    return {
        name: float(
            np.max(np.abs(np.asarray(run.history[name])[:n] - np.asarray(ref.history[name])))
            / np.max(np.abs(np.asarray(ref.history[name])))
        )
        for name in signals
    }
