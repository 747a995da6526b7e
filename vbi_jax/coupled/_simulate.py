"""The production path: one coupled run on a fixed step, its peaks accumulated inside the loop.

A fixed-step explicit Runge-Kutta diffrax solver (by default `vbi_jax.integrate.ScanRungeKutta.rk4()`, the
classical 4th-order tableau with its stages in a scan, so the vector field is compiled once) drives the
coupled field (`vbi_jax.coupled._loop`), the vehicle linearised about steady curving by default
(`vehicle_linearisation`). The observers accumulate the peaks (per wheel Q/P and offload, per vehicle
car-body accelerations, bridge midpoint and whole-deck displacements, constraint drift, loss of contact) and
EN 14363's evaluation beside the paper's (`vbi_jax.metrics.EN14363Evaluation`, docs/safety_evaluation.md).
Memory does not grow with the number of steps; time histories only at `save_every`. The step must resolve
the fastest coupled dynamics (the creep damping of the wheelsets, which grows as 1 / V, the flange spring,
the highest kept mode): the default `dt` is 5 ms at 60 km/h and above, proportionally smaller below.

Failures do not raise: `SimulationResult.status` carries `vbi_jax.Status` bits (non-finite state,
constraint drift above `drift_tolerance`, loss of wheel-rail contact with when and where, a contact loss or
derailment or offload limit exceeded inside a vehicle's peak window before the earthquake arrived).
"""

from __future__ import annotations

import enum
import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._errors import VbiInputError, check_positive
from .._status import run_status
from .._traces import cached_call, cached_eval_shape, cpu_options
from ..bridge import deck_point_modes
from ..ground import GroundMotion
from ..integrate import ScanRungeKutta
from ..metrics import EN14363Evaluation, EN14363Peaks, EN14363Setup, SafetyLimits, en14363_setup
from ..track import Track
from ..vehicle import LinearVehicle, VehicleParameters
from ._field import CoupledAux
from ._loop import CoupledField, Run, RunCarry, StepGrid, drive, start, start_state
from ._observers import EN14363Observer, PeakObserver, Peaks
from ._system import CoupledState, CoupledSystem, linearisation_inputs, linearisation_of, linearisation_shape_of
from ._system import vehicle_linearisation
from ._window import PeakWindow, as_peak_window, vehicle_windows


class SimulationResult(eqx.Module):
    """Result of one coupled run.

    Fields: `peaks` (`Peaks`: a vehicle's over its peak window, `PeakWindow`, by default its passage of the
    deck; the bridge's over the run); `status` (a bit set of `vbi_jax.Status`); `contact_loss_time` (s, the
    first time a normal force <= 0 inside its vehicle's window; inf if never), `contact_loss_vehicle`,
    `contact_loss_wheel` (-1 if never), `contact_loss_vehicle_time` (n,): each vehicle's first loss inside
    its window (s, inf if never); `final_state`; `history`
    (a dict of arrays at the save times, or None); `en14363`: EN 14363's evaluation per wheel
    (`vbi_jax.metrics.EN14363Peaks`: max of the 2 m sliding mean of the 20 Hz-low-passed Y/Q with its time and
    position, the offload factor's sliding mean, the distance above Nadal's limit and the flange-climb flag;
    None when the run was asked for none). `peaks.derailment` is the paper's instantaneous Q/P (see
    docs/safety_evaluation.md)."""

    peaks: Peaks
    status: Int[Array, ""]
    contact_loss_time: Float[Array, ""]
    contact_loss_vehicle: Int[Array, ""]
    contact_loss_wheel: Int[Array, ""]
    final_state: CoupledState | None
    history: dict | None
    en14363: EN14363Peaks | None = None
    contact_loss_vehicle_time: Float[Array, " n"] | None = None


class VehicleModel(enum.Enum):
    """The vehicle model of a run: `LINEARISED` (the production model: linearised about steady curving,
    `vehicle_linearisation`) or `EXACT` (the nonlinear trajectory-frame kinematics at every evaluation,
    several times slower). A run also takes a precomputed `LinearVehicle` in its place."""

    LINEARISED = "linear"
    EXACT = "exact"


def vehicle_model_of(system: CoupledSystem, model) -> LinearVehicle | None:
    """The vehicle model of a run as the field takes it: a `LinearVehicle` (given, or the jitted linearisation
    for `VehicleModel.LINEARISED`, computed once per shape and process), or None for `VehicleModel.EXACT`.

    Arguments:
        system: the coupled system.
        model: a `VehicleModel` (or its value, `"linear"` / `"exact"`) or a `LinearVehicle`.

    Returns:
        The `LinearVehicle`, or None for the exact kinematics. Raises `VbiInputError` for anything else."""
    if isinstance(model, LinearVehicle):
        return model
    try:
        model = VehicleModel(model)
    except ValueError:
        raise VbiInputError(
            f"expected a VehicleModel ({[m.value for m in VehicleModel]}) or a LinearVehicle, got {model!r}",
            field="vehicle_model",
        ) from None
    return jitted_linearisation(system) if model is VehicleModel.LINEARISED else None


def deck_watch(system: CoupledSystem):
    """Mode shapes at the midpoint (m, 4) and along the deck grid (ng, m, 4) on the deck axis."""
    modal = system.modal
    mid = deck_point_modes(modal, 0.5 * modal.length)
    grid = jax.vmap(lambda s: deck_point_modes(modal, s))(system.deck_grid)
    return mid, grid


def jitted_linearisation(system: CoupledSystem) -> LinearVehicle:
    """`vehicle_linearisation(system)` compiled once per process and shape of what it depends on
    (`linearisation_inputs`; with `vbi_jax._traces.cpu_options`), its trace kept across processes
    (`vbi_jax._traces.cached_call`), and shared by every run that needs it; inside a traced function it is
    traced inline."""
    if any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(system)):
        return vehicle_linearisation(system)
    return jitted_linearisation_of(*linearisation_inputs(system))


def jitted_linearisation_of(vehicle: VehicleParameters, track: Track, speed) -> LinearVehicle:
    """`linearisation_of(vehicle, track, speed)` by `jitted_linearisation`'s program (one program for a run's
    linearisation and for the steady-curving check of `vbi_jax.scenario.steady_curving`).

    Arguments:
        vehicle: the `VehicleParameters`.
        track: the smooth `Track` (`Track.smooth`).
        speed: the speed (m/s), a float64 scalar array as a `Train` holds it.

    Returns:
        The `LinearVehicle` (`linearisation_of`)."""
    return cached_call("vehicle_linearisation", linearisation_of, vehicle, track, speed, compiler_options=cpu_options())


def linearisation_placeholder(system: CoupledSystem) -> LinearVehicle:
    """A `LinearVehicle` with the structure, shapes and dtypes of `jitted_linearisation(system)`, its arrays
    zeros: what a program that takes the linearisation as an argument needs to be compiled, without compiling
    and running the linearisation (traced only, the trace kept across processes,
    `vbi_jax._traces.cached_eval_shape`)."""
    shape = cached_eval_shape("vehicle_linearisation_shape", linearisation_shape_of, *linearisation_inputs(system))
    return jax.tree_util.tree_map(_zeros_of, shape)


def _zeros_of(leaf):
    """Zeros of a `jax.ShapeDtypeStruct`'s shape and dtype (other leaves as they are; the kept structure has
    no weak types, and the linearisation's arrays are strongly typed)."""
    if not isinstance(leaf, jax.ShapeDtypeStruct):
        return leaf
    # committed to the device, as a program's outputs are: an uncommitted argument lowers to another module
    return jax.device_put(np.zeros(leaf.shape, leaf.dtype), jax.devices()[0])


def run_en14363_setup(
    system: CoupledSystem,
    dt: float,
    evaluation: EN14363Evaluation | None,
    size: int | None = None,
    speed: float | None = None,
) -> EN14363Setup | None:
    """The `EN14363Setup` of a coupled run with step `dt` (s) at the train's speed (or `speed`, m/s).

    Arguments:
        system: the coupled system (its vehicle's nominal static wheel load and contact parameters).
        dt: the run's step (s).
        evaluation: the `EN14363Evaluation` options, or None for none.
        size: the sliding means' ring-buffer size (samples; default: the window at this speed and step).
        speed: the train speed (m/s; default the system's).

    Returns:
        The set-up, or None for `evaluation` None. Raises `VbiInputError` for bad inputs (e.g. a cut-off at
        or above the Nyquist frequency 1 / (2 dt))."""
    if evaluation is None:
        return None
    if not isinstance(evaluation, EN14363Evaluation):
        raise VbiInputError(
            f"expected a vbi_jax.metrics.EN14363Evaluation or None, got {type(evaluation).__name__}",
            field="en14363_evaluation",
        )
    vehicle = system.train.vehicle
    v = float(system.train.speed) if speed is None else float(speed)
    return en14363_setup(
        evaluation.validate(), float(dt), v, float(vehicle.nominal_wheel_load), size=size, contact=vehicle.contact
    )


def history_row(t, state: CoupledState, aux: CoupledAux, mid) -> dict:
    """A history row at time `t` (s): the deck midpoint's vertical and radial displacement (m), the car-body
    accelerations (m/s^2), the wheel loads and lateral forces (N), the gaps (m) and the modal coordinates."""
    dm = mid.T @ state.qb
    return {
        "time_s": t,
        "midspan_vertical_m": dm[2],
        "midspan_radial_m": -dm[1],
        "car_acc_vertical": aux.car_acc_vertical,
        "car_acc_lateral": aux.car_acc_lateral,
        "wheel_load": aux.P,
        "lateral_force": aux.Q,
        "gap_m": aux.gap,
        "qb": state.qb,
    }


def production_observers(
    system: CoupledSystem,
    t_stop=jnp.inf,
    en14363: EN14363Setup | None = None,
    drift_tolerance=1e-5,
    window: PeakWindow = PeakWindow(),
    limits: SafetyLimits = SafetyLimits(),
) -> tuple:
    """The production path's observers.

    Arguments:
        system: the coupled system.
        t_stop: the end (s) of the whole run's window [0, t_stop]: the bridge's peaks', and every vehicle's
            end at the latest.
        en14363: EN 14363's set-up (`run_en14363_setup`), or None for no such evaluation.
        drift_tolerance: the largest constraint residual |g_N| (m) before the run is flagged.
        window: which part of the run a vehicle's peaks count (`PeakWindow`; default its passage of the deck).
        limits: the derailment and offload limits whose first exceedance per vehicle is recorded
            (`vbi_jax.metrics.SafetyLimits`; the paper's 0.8 and 0.6 by default).

    Returns:
        (`PeakObserver`,) or (`PeakObserver`, `EN14363Observer`)."""
    mid, grid = deck_watch(system)
    t_stop = jnp.asarray(t_stop, dtype=float)
    begin, end = vehicle_windows(system, window, t_stop)
    peaks = PeakObserver(
        mid,
        grid,
        t_stop,
        jnp.asarray(drift_tolerance, dtype=float),
        begin,
        end,
        jnp.asarray(limits.derailment_factor, dtype=float),
        jnp.asarray(limits.offload_factor, dtype=float),
    )
    return (peaks,) if en14363 is None else (peaks, EN14363Observer(en14363, begin, end))


def arrival_time(motion: GroundMotion | None):
    """The earthquake's arrival (s, the motion's `t_start`; inf for no motion)."""
    return jnp.asarray(jnp.inf) if motion is None else motion.t_start


def production_result(run: Run, observers: tuple, carry: RunCarry, history=None, arrival=None) -> SimulationResult:
    """The `SimulationResult` of a production run from its final carry (statuses from the observers).

    Arguments:
        run: the run (its field's ground motion gives the arrival unless `arrival` is given).
        observers: the run's observers (`production_observers`).
        carry: its final carry.
        history: the history rows, or None.
        arrival: the earthquake's arrival (s; default `arrival_time` of the run's field's motion). A contact
            loss or limit exceedance inside a vehicle's window before it sets `Status.BEFORE_EARTHQUAKE`.

    Returns:
        The `SimulationResult`."""
    w = observers[0].finalise(run, carry.observed[0])
    sd = observers[1].finalise(run, carry.observed[1]) if len(observers) > 1 else None
    arrival = arrival_time(getattr(run.field, "motion", None)) if arrival is None else arrival
    early = w.before(arrival)
    status = run_status(
        nonfinite=w.nonfinite, drift=w.drift, contact_loss=jnp.isfinite(w.loss.time), before_earthquake=early
    )
    return SimulationResult(
        peaks=w.peaks,
        status=status,
        contact_loss_time=w.loss.time,
        contact_loss_vehicle=w.loss.vehicle,
        contact_loss_wheel=w.loss.wheel,
        contact_loss_vehicle_time=w.loss.vehicle_time,
        final_state=carry.state,
        history=history,
        en14363=sd,
    )


@eqx.filter_jit
def production_run(
    field: CoupledField,
    grid: StepGrid,
    solver: dfx.AbstractSolver,
    *,
    y0: CoupledState | None = None,
    save_every: int | None = None,
    t_stop=jnp.inf,
    drift_tolerance=1e-5,
    en14363: EN14363Setup | None = None,
    window: PeakWindow = PeakWindow(),
) -> SimulationResult:
    """The production path, jitted (`simulate` checks and prepares its arguments).

    Arguments:
        field: the run's `CoupledField` (system, ground motion, vehicle model).
        grid: the `StepGrid` (a static step count).
        solver: the explicit fixed-step solver.
        y0: the initial state (None: steady curving, `start_state`).
        save_every: a history row every that many steps (the run then takes whole chunks of them, up to
            `save_every - 1` steps past the grid's end), or None for no history.
        t_stop, drift_tolerance, en14363, window: the observers' (`production_observers`).

    Returns:
        The `SimulationResult`."""
    run = Run(field, grid.t0, grid.dt, solver)
    observers = production_observers(field.system, t_stop, en14363, drift_tolerance, window)
    carry = start(run, observers, start_state(field.system, field.linear, y0))
    mid = observers[0].mid
    keep = save_every is not None
    per = int(save_every) if keep else int(grid.n_steps)
    n_chunks = max(-(-int(grid.n_steps) // per), 1)
    row = (lambda t, st, aux: history_row(t, st, aux, mid)) if keep else None
    carry, hist = drive(run, observers, carry, steps=n_chunks * per, save_every=per, history=row)
    return production_result(run, observers, carry, hist)


def default_time_step(system: CoupledSystem, base: float = 5e-3, base_speed: float = 60.0 / 3.6) -> float:
    """The production path's default step (s): `base` at train speeds of `base_speed` and above, less below.

    Below `base_speed` the step is in proportion to the speed (the wheelsets' creep damping, the stiffest
    dynamics, grows as 1 / V).

    Arguments:
        system: the `CoupledSystem` (its `train.speed`, m/s).
        base: the step at `base_speed` and above (s; default 5 ms).
        base_speed: the speed from which on the step is `base` (m/s; default 60 km/h).

    Returns:
        The step (s), a float: `base * min(1, speed / base_speed)`."""
    v = float(system.train.speed)
    return float(base * min(1.0, v / base_speed))


def run_window(system: CoupledSystem, t_end: float | None, t_start: float | None) -> tuple[float, float]:
    """(start, end) times (s) of a run: `t_start` (default `system.start_time()`, the settling run's start) and
    `t_end` (default the passage time, the last axle off the deck); raises `VbiInputError` unless end > start."""
    t_end = float(system.passage_time()) if t_end is None else t_end
    t0 = float(system.start_time()) if t_start is None else float(t_start)
    if not (math.isfinite(float(t_end)) and float(t_end) > t0):
        raise VbiInputError(f"expected t_end > the start time {t0:g} s, got {t_end!r}", field="t_end")
    return t0, float(t_end)


def simulate(
    system: CoupledSystem,
    motion: GroundMotion | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    save_every: int | None = None,
    solver: dfx.AbstractSolver | None = None,
    drift_tolerance: float = 1e-5,
    initial: CoupledState | None = None,
    vehicle_model: VehicleModel | LinearVehicle | str = VehicleModel.LINEARISED,
    t_start: float | None = None,
    en14363_evaluation: EN14363Evaluation | None = EN14363Evaluation(),
    peak_window: PeakWindow | str | None = None,
) -> SimulationResult:
    """The production path: the coupled run from the start of the settling run to `t_end`.

    t = 0 is the first axle at the deck entry. A vehicle's peaks count over its `peak_window` (by default
    from its first axle entering the deck to its last axle leaving it), the bridge's from t = 0 to the end.
    A contact loss or a derailment or offload limit exceeded inside a vehicle's window before the
    earthquake's arrival (`motion.t_start`; every one without a motion) sets `Status.BEFORE_EARTHQUAKE`.
    The step count
    `step_count(t_start, t_end, dt)` is static: runs with the same count share one compilation.

    Arguments:
        system: the `CoupledSystem`.
        motion: the `GroundMotion` (its `t_start` is the earthquake's arrival relative to the train's t = 0),
            or None for no earthquake.
        t_end: the end (s; default the passage time, last axle off the deck).
        dt: the step (s; default `default_time_step(system)`: 5 ms at 60 km/h and above).
        save_every: a history row every that many steps (None: no history, peaks only).
        solver: an explicit fixed-step diffrax solver (default `ScanRungeKutta.rk4()`, the classical
            4th-order tableau with its stages in a scan so the vector field is compiled once; e.g.
            `ScanRungeKutta()` (Bogacki-Shampine), `diffrax.Tsit5()`).
        drift_tolerance: the largest |g_N| (m) before the run is flagged.
        initial: the state at `t_start` (default: steady curving, the bridge at rest).
        vehicle_model: `VehicleModel.LINEARISED` (default), `VehicleModel.EXACT`, or a precomputed
            `LinearVehicle` (e.g. one computed inside your own traced function, to differentiate through it).
        t_start: the time of `initial` (default `system.start_time()`), e.g. a previous run's end.
        en14363_evaluation: EN 14363's evaluation computed in the loop beside the paper's instantaneous peaks
            (`vbi_jax.metrics.EN14363Evaluation`; default: 20 Hz 4th-order Butterworth low-pass of the wheel
            forces, 2 m sliding means of Y/Q and of the offload factor, Nadal's limit of the 70 degree
            flange and the contact's mu); None: none. The paper's peaks do not depend on it.
        peak_window: which part of the run a vehicle's peaks count (`PeakWindow`, or `"deck"` / `"run"`;
            default None: `PeakWindow()`, each vehicle's passage of the deck).

    Returns:
        The `SimulationResult`."""
    window = as_peak_window(peak_window)
    dt = default_time_step(system) if dt is None else check_positive(dt, "dt")
    t0, t_end = run_window(system, t_end, t_start)
    grid = StepGrid.spanning(t0, t_end, dt)
    if save_every is not None and int(save_every) < 1:
        raise VbiInputError(f"expected save_every >= 1, got {save_every!r}", field="save_every")
    solver = ScanRungeKutta.rk4() if solver is None else solver
    if not isinstance(solver, dfx.AbstractSolver):
        raise VbiInputError(f"expected a diffrax solver instance, got {solver!r}", field="solver")
    field = CoupledField(system, motion, vehicle_model_of(system, vehicle_model))
    # t_stop (no end to the peaks' window) passed as an array, as the campaign's: a run with another t_stop
    # is the same compiled program
    return production_run(
        field,
        grid,
        solver,
        y0=initial,
        save_every=None if save_every is None else int(save_every),
        t_stop=jnp.asarray(jnp.inf),
        drift_tolerance=jnp.asarray(drift_tolerance),
        en14363=run_en14363_setup(system, dt, en14363_evaluation),
        window=window,
    )
