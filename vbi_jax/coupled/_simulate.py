"""Time integration of the coupled system through diffrax, with the peaks accumulated inside the loop.

Two paths on the same equations (`coupled_accelerations`, by default with the vehicle linearised about
steady curving, `vehicle_linearisation`):

- **production** (`simulate`, default): a fixed-step explicit Runge-Kutta diffrax solver (by default
  `vbi_jax.integrate.ScanRungeKutta.rk4()`, the classical 4th-order tableau with its stages in a scan, so the
  vector field is compiled once) stepped by a `lax.scan` whose carry accumulates the peaks (per wheel
  Q/P and offload, per vehicle car-body accelerations, bridge midpoint and whole-deck displacements,
  constraint drift, loss of contact) and the EN 14363-style evaluation beside the paper's (per wheel the
  20 Hz low-pass states of the wheel forces, a ring buffer of the last 2 m of Y/Q and offload samples, the
  distance above Nadal's limit: `vbi_jax.metrics.EN14363Evaluation`, docs/safety_evaluation.md). The field
  evaluated for the outputs at each step's end is the next step's first stage. Memory does not grow with
  the number of steps; time histories only at `save_every`. The structure makes it cheap: per vehicle a
  constant 38 x 38 inverse mass matrix (vmapped), one 8n x 8n Cholesky factorisation of the Schur
  complement for the normal forces, the bridge diagonal in modal coordinates. The step must resolve the
  fastest coupled dynamics (the creep damping of the wheelsets, which grows as 1 / V, the flange spring,
  the highest kept mode): the default `dt` is 5 ms at 60 km/h and above (peaks within about 1e-3 of those
  at 2 ms from 60 to 120 km/h), proportionally smaller below.
- **reference** (`simulate_reference`): an adaptive implicit diffrax solver (`Kvaerno5`) under a PID
  controller on a scaled state, as the paper's variable-order stiff solver; peaks from dense output at the
  save times. Far slower; used to check the production path.

Failures do not raise: `SimulationResult.status` carries flags (non-finite state, constraint drift above
`drift_tolerance`, solver failure, loss of wheel-rail contact with when and where).
"""

from __future__ import annotations

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._errors import VbiInputError, check_positive
from ..bridge import deck_point_modes
from ..ground import GroundMotion
from ..integrate import ScanRungeKutta
from ..metrics import (
    EN14363Evaluation,
    EN14363Peaks,
    EN14363Setup,
    evaluate_en14363_history,
    en14363_setup,
    window_inside,
)
from ..vehicle import LinearVehicle, steady_state, wheel_arc_lengths
from ._step import (
    Peaks,
    PeakObserver,
    Run,
    RunCarry,
    EN14363Observer,
    _init_peaks,
    vector_field,
    no_loss,
    record_loss,
    run_start,
    run_step,
    update_peaks,
)
from ._system import (
    CoupledAux,
    CoupledState,
    CoupledSystem,
    coupled_accelerations,
    initial_state_from,
    vehicle_linearisation,
)

#: status bits
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_DRIFT = 2
STATUS_SOLVER = 4
STATUS_CONTACT_LOSS = 8
_STATUS_TEXT = {
    STATUS_NONFINITE: "non-finite state",
    STATUS_DRIFT: "constraint drift above tolerance",
    STATUS_SOLVER: "solver failure (step-size collapse or too many steps)",
    STATUS_CONTACT_LOSS: "loss of wheel-rail contact (normal force <= 0)",
}


def status_text(status: int) -> str:
    """Human-readable reasons of a status bit set (`"ok"` for 0)."""
    status = int(status)
    if status == 0:
        return "ok"
    return "; ".join(txt for bit, txt in _STATUS_TEXT.items() if status & bit)


class SimulationResult(eqx.Module):
    """Result of one coupled run: `peaks`, `status` (bit set, see `status_text`), `contact_loss_time` (s,
    first time a normal force <= 0; inf if never), `contact_loss_vehicle`, `contact_loss_wheel` (-1 if
    never), `contact_loss_vehicle_time` (n,): each vehicle's first loss (s, inf if never), `final_state`, `history` (a
    dict of arrays at the save times, or None), and `standard`: the
    EN 14363-style evaluation per wheel (`vbi_jax.metrics.EN14363Peaks`: max of the 2 m sliding mean of the
    20 Hz-low-passed Y/Q with its time and position, the offload factor's sliding mean, the distance above
    Nadal's limit and the flange-climb flag; None when the run was asked for none). `peaks.derailment`
    stays the paper's instantaneous Q/P (see docs/safety_evaluation.md)."""

    peaks: Peaks
    status: Int[Array, ""]
    contact_loss_time: Float[Array, ""]
    contact_loss_vehicle: Int[Array, ""]
    contact_loss_wheel: Int[Array, ""]
    final_state: CoupledState
    history: dict | None
    en14363: EN14363Peaks | None = None
    contact_loss_vehicle_time: Float[Array, " n"] | None = None


def deck_watch(system: CoupledSystem):
    """Mode shapes at the midpoint (m, 4) and along the deck grid (ng, m, 4) on the deck axis."""
    modal = system.modal
    mid = deck_point_modes(modal, 0.5 * modal.length)
    grid = jax.vmap(lambda s: deck_point_modes(modal, s))(system.deck_grid)
    return mid, grid


_VEHICLE_MODELS = ("linear", "exact")


def _check_vehicle_model(name):
    if name not in _VEHICLE_MODELS:
        raise VbiInputError(f"expected vehicle_model in {_VEHICLE_MODELS}, got {name!r}", field="vehicle_model")
    return name


#: compile options of `jitted_linearisation` on the CPU: XLA's elemental emitters instead of its MLIR fusion
#: emitters compile the paper case's linearisation in 9.2 s against 18.4 s and run it in 18.9 ms against
#: 21.8 ms, equal to 3.4e-16 (side by side, one core each, no cache). XLA's optimisation level 0 would
#: compile it faster still but run it in 70 ms, which every run pays: not used
_LINEARISATION_CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}
_LINEARISATION_COMPILED: dict = {}


def jitted_linearisation(system: CoupledSystem) -> LinearVehicle:
    """`vehicle_linearisation(system)` compiled once per shape and process (with `_LINEARISATION_CPU_OPTIONS`
    on the CPU) and shared by every run that needs it; inside a traced function it is traced inline."""
    dyn, static = eqx.partition(system, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dyn)
    if any(isinstance(x, jax.core.Tracer) for x in leaves):
        return vehicle_linearisation(system)
    key = (treedef, tuple((x.shape, x.dtype) for x in leaves), static, jax.default_backend())
    compiled = _LINEARISATION_COMPILED.get(key)
    if compiled is None:
        options = _LINEARISATION_CPU_OPTIONS if jax.default_backend() == "cpu" else {}
        lowered = jax.jit(lambda d: vehicle_linearisation(eqx.combine(d, static))).lower(dyn)
        compiled = _LINEARISATION_COMPILED[key] = lowered.compile(compiler_options=options)
    return compiled(dyn)


def _linear(system, vehicle_model, linear=None):
    """The vehicle model of a run: `linear` if given (e.g. traced, for gradients), else the jitted
    linearisation (compiled once per shape and process, shared by every run), or None for "exact"."""
    if vehicle_model != "linear":
        return None
    return jitted_linearisation(system) if linear is None else linear


def start_state(system, linear, y0):
    """The initial state inside the run (so the steady state is solved once, and differentiably)."""
    if y0 is not None:
        return y0
    train = system.train
    q0 = steady_state(train.vehicle, system.track, train.speed)[0] if linear is None else linear.q_ref
    return initial_state_from(system, q0)


def _solver(name):
    if isinstance(name, dfx.AbstractSolver):
        return name
    table = {
        "rk3": ScanRungeKutta,
        "rk4": ScanRungeKutta.rk4,
        "rk2": ScanRungeKutta.heun,
        "bosh3": dfx.Bosh3,
        "tsit5": dfx.Tsit5,
        "heun": dfx.Heun,
        "ralston": dfx.Ralston,
        "dopri5": dfx.Dopri5,
    }
    if name not in table:
        raise VbiInputError(f"expected one of {sorted(table)} or a diffrax solver, got {name!r}", field="solver")
    return table[name]()


def run_en14363_setup(
    system: CoupledSystem,
    dt: float,
    evaluation: EN14363Evaluation | None,
    size: int | None = None,
    speed: float | None = None,
) -> EN14363Setup | None:
    """The `EN14363Setup` of a coupled run with step `dt` (s) at the train's speed (or `speed`, m/s): the
    offload against the vehicle's nominal static wheel load, Nadal's limit from `evaluation`'s flange angle
    and mu or the vehicle's contact parameters. None for `evaluation` None. Raises `VbiInputError` for bad
    inputs (e.g. a cut-off at or above the Nyquist frequency 1 / (2 dt))."""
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


def _history_row(t, state: CoupledState, aux: CoupledAux, mid):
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


def production_observers(system: CoupledSystem, t_stop=jnp.inf, en14363: EN14363Setup | None = None) -> tuple:
    """The production path's observers: the peaks and failure flags over [0, `t_stop`] (s), and the
    EN 14363-style evaluation when `standard` is given."""
    mid, grid = deck_watch(system)
    peaks = PeakObserver(mid, grid, jnp.asarray(t_stop, dtype=float))
    return (peaks,) if en14363 is None else (peaks, EN14363Observer(en14363, jnp.asarray(t_stop, dtype=float)))


def production_result(run: Run, observers: tuple, carry: RunCarry, drift_tolerance, history=None) -> SimulationResult:
    """The `SimulationResult` of a production run from its final carry (status bits from the observers)."""
    w = observers[0].finalise(run, carry.observed[0])
    sd = observers[1].finalise(run, carry.observed[1]) if len(observers) > 1 else None
    status = (
        jnp.where(w.nonfinite, STATUS_NONFINITE, 0)
        | jnp.where(w.peaks.max_gap > drift_tolerance, STATUS_DRIFT, 0)
        | jnp.where(jnp.isfinite(w.loss.time), STATUS_CONTACT_LOSS, 0)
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
    system,
    motion,
    y0,
    t0,
    dt,
    n_chunks,
    save_every,
    solver,
    drift_tolerance,
    keep_history,
    linear,
    t_stop=jnp.inf,
    en14363: EN14363Setup | None = None,
):
    """The production path, jitted (`simulate` checks and prepares its arguments): `n_chunks` chunks of
    `save_every` fixed steps of `solver` from `y0` (None: the steady state, `start_state`), the observers'
    peaks over [0, `t_stop`] and, with `keep_history`, a history row per chunk."""
    run = Run(system, motion, linear, t0, dt, solver)
    observers = production_observers(system, t_stop, en14363)
    carry = run_start(run, observers, start_state(system, linear, y0))
    mid = observers[0].mid

    def chunk(carry, _):
        # the step index rides in the carry (no per-step input array: memory independent of the step count)
        carry, (tb, st, aux) = jax.lax.scan(lambda c, _: run_step(run, observers, c), carry, None, length=save_every)
        row = (
            _history_row(
                tb[-1], jax.tree_util.tree_map(lambda x: x[-1], st), jax.tree_util.tree_map(lambda x: x[-1], aux), mid
            )
            if keep_history
            else None
        )
        return carry, row

    carry, hist = jax.lax.scan(chunk, carry, None, length=n_chunks)
    return production_result(run, observers, carry, drift_tolerance, hist)


def default_time_step(system: CoupledSystem, base: float = 5e-3, base_speed: float = 60.0 / 3.6) -> float:
    """The production path's default step (s): `base` at train speeds of `base_speed` (m/s) and above,
    in proportion to the speed below (the wheelsets' creep damping, the stiffest dynamics, grows as 1 / V)."""
    v = float(system.train.speed)
    return float(base * min(1.0, v / base_speed))


def simulate(
    system: CoupledSystem,
    motion: GroundMotion | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    save_every: int | None = None,
    solver="rk4",
    drift_tolerance: float = 1e-5,
    initial: CoupledState | None = None,
    vehicle_model: str = "linear",
    linear: LinearVehicle | None = None,
    t_start: float | None = None,
    en14363_evaluation: EN14363Evaluation | None = EN14363Evaluation(),
) -> SimulationResult:
    """Production path: the coupled run from the start of the settling run `system.start_time()` (< 0) to
    `t_end` (s; default the passage time, last axle off the deck), fixed step `dt` (s; default
    `default_time_step(system)`: 5 ms at 60 km/h and above). t = 0 is the first axle at the deck entry;
    peaks count from there.

    `motion`: `GroundMotion` (its `t_start` is the earthquake arrival relative to the train's t = 0) or None;
    `save_every`: keep a history row every that many steps (None: no history, peaks only);
    `solver`: an explicit fixed-step solver: `"rk4"` (default: the classical 4th-order tableau as
    `vbi_jax.integrate.ScanRungeKutta`, its stages in a scan so the vector field is compiled once), `"rk3"`
    (Bogacki-Shampine), `"rk2"`, or diffrax's own (`"bosh3"`, `"tsit5"`, `"heun"`, ...), or a solver
    instance;
    `drift_tolerance` (m): largest |g_N| before the run is flagged;
    `vehicle_model`: `"linear"` (default: linearised about steady curving, `vehicle_linearisation`) or
    `"exact"` (the nonlinear trajectory-frame kinematics at every evaluation, several times slower);
    `linear`: a precomputed `vehicle_linearisation(system)` (default: computed here by a jitted function
    shared by all runs; pass one computed inside your own traced function to differentiate through it);
    `t_start`: the time of `initial` (default `system.start_time()`, the start of the settling run), e.g. a
    previous run's end to continue it;
    `en14363_evaluation`: the EN 14363-style evaluation computed in the loop beside the paper's
    instantaneous peaks (`vbi_jax.metrics.EN14363Evaluation`; default: 20 Hz 4th-order Butterworth low-pass
    of the wheel forces, 2 m sliding mean of Y/Q and of the offload factor, Nadal's limit of the flange
    angle (70 degrees) and the contact's mu, flange climb above it over more than 2 m), into
    `result.en14363`; None: none (`result.en14363` is None). The paper's peaks do not depend on it.
    The step count `ceil(t_end / dt)` is static: runs with the same count share one compilation."""
    dt = default_time_step(system) if dt is None else check_positive(dt, "dt")
    if t_end is None:
        t_end = float(system.passage_time())
    t0 = float(system.start_time()) if t_start is None else float(t_start)
    if not (math.isfinite(float(t_end)) and float(t_end) > t0):
        raise VbiInputError(f"expected t_end > the start time {t0:g} s, got {t_end!r}", field="t_end")
    t_end = float(t_end)
    n_steps = max(int(math.ceil((t_end - t0) / dt - 1e-9)), 1)
    keep = save_every is not None
    se = int(save_every) if keep else n_steps
    if se < 1:
        raise VbiInputError(f"expected save_every >= 1, got {save_every!r}", field="save_every")
    n_chunks = max(-(-n_steps // se), 1)  # whole chunks: may run up to save_every - 1 steps past t_end
    std = run_en14363_setup(system, dt, en14363_evaluation)
    # t_stop (no end to the peaks' window) passed as an array, as the campaign's: a run with another t_stop
    # is the same compiled program
    return production_run(
        system,
        motion,
        initial,
        jnp.asarray(t0),
        jnp.asarray(dt),
        n_chunks,
        se,
        _solver(solver),
        jnp.asarray(drift_tolerance),
        keep,
        _linear(system, _check_vehicle_model(vehicle_model), linear),
        jnp.asarray(jnp.inf),
        en14363=std,
    )


def _state_scales(system: CoupledSystem, length: float = 1e-3, velocity: float = 1e-2):
    """Scales of the state (its typical magnitudes): vehicle DOFs `length` (m or rad), rates `velocity`, modal
    coordinates such that each mode's largest deck displacement is `length`. The adaptive reference path
    controls the error of state / scale, so its tolerances are relative to these (not to metres: the
    paper's absolute 1e-4 in metres would be a fifth of the deck's response)."""
    dm = jnp.max(jnp.abs(system.modal.deck_modes[..., :3]), axis=(1, 2))
    sb = length / jnp.maximum(dm, 1e-30)
    n = system.n_vehicles
    return CoupledState(jnp.full((n, 38), length), jnp.full((n, 38), velocity), sb, sb * (velocity / length))


def _scaled_field(t, z, args):
    system, motion, linear, S = args
    y = jax.tree_util.tree_map(lambda a, b: a * b, z, S)
    f = vector_field(t, y, (system, motion, linear))
    return jax.tree_util.tree_map(lambda a, b: a / b, f, S)


#: the reference path's adaptive solvers: implicit (the dense Jacobian of the whole field, factorised) or
#: explicit (no Jacobian: compiles the exact vehicle model in seconds rather than many minutes)
_REFERENCE_SOLVERS = {"kvaerno5": dfx.Kvaerno5, "tsit5": dfx.Tsit5, "dopri5": dfx.Dopri5, "dopri8": dfx.Dopri8}


def _reference_solver(solver):
    if isinstance(solver, dfx.AbstractAdaptiveSolver):
        return solver
    if solver not in _REFERENCE_SOLVERS:
        raise VbiInputError(
            f"expected one of {sorted(_REFERENCE_SOLVERS)} or an adaptive diffrax solver, got {solver!r}",
            field="solver",
        )
    return _REFERENCE_SOLVERS[solver]()


@eqx.filter_jit
def _reference(
    system,
    motion,
    y0,
    t0,
    t1,
    ts,
    rtol,
    atol,
    dt0,
    max_steps,
    drift_tolerance,
    linear,
    en14363=None,
    solver=dfx.Kvaerno5(),
):
    y0 = start_state(system, linear, y0)
    S = _state_scales(system)
    z0 = jax.tree_util.tree_map(lambda a, b: a / b, y0, S)
    sol = dfx.diffeqsolve(
        dfx.ODETerm(_scaled_field),
        solver,
        t0,
        t1,
        dt0,
        z0,
        args=(system, motion, linear, S),
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=dfx.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        throw=False,
    )
    states = jax.tree_util.tree_map(lambda a, b: a * b, sol.ys, S)
    mid, grid = deck_watch(system)
    aux = jax.vmap(lambda t, st: coupled_accelerations(system, t, st, motion, linear)[2])(ts, states)

    def body(carry, x):
        pk, loss = carry
        t, st, ax = x
        return (update_peaks(pk, ax, st, system, mid, grid, t), record_loss(loss, ax, t)), None

    loss0 = no_loss(system.n_vehicles)
    (pk, loss), _ = jax.lax.scan(body, (_init_peaks(system.n_vehicles), loss0), (ts, states, aux))
    ok = sol.result == dfx.RESULTS.successful
    finite = jnp.all(jnp.isfinite(aux.P))
    status = (
        jnp.where(ok, 0, STATUS_SOLVER)
        | jnp.where(finite, 0, STATUS_NONFINITE)
        | jnp.where(pk.max_gap > drift_tolerance, STATUS_DRIFT, 0)
        | jnp.where(jnp.isfinite(loss.time), STATUS_CONTACT_LOSS, 0)
    )
    hist = jax.vmap(lambda t, st, ax: _history_row(t, st, ax, mid))(ts, states, aux)
    final = jax.tree_util.tree_map(lambda a: a[-1], states)
    std = None
    if en14363 is not None:  # on the saved samples, the state steady at the first one
        pos = jax.vmap(lambda t, st: wheel_arc_lengths(system.train, t, st.qv))(ts, states)
        std = evaluate_en14363_history(en14363, ts, aux.Q, aux.P, pos, window_inside(en14363, ts))
    return SimulationResult(
        peaks=pk,
        status=status,
        contact_loss_time=loss.time,
        contact_loss_vehicle=loss.vehicle,
        contact_loss_wheel=loss.wheel,
        final_state=final,
        history=hist,
        en14363=std,
        contact_loss_vehicle_time=loss.vehicle_time,
    ), sol.stats["num_steps"]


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
    vehicle_model: str = "linear",
    t_start: float | None = None,
    en14363_evaluation: EN14363Evaluation | None = EN14363Evaluation(),
    solver="kvaerno5",
) -> SimulationResult:
    """Reference path: the same run with an adaptive solver under a PID controller, on the state scaled by
    `_state_scales` (so `rtol`, `atol` are relative to 1 mm, 1 cm/s and each mode's 1 mm of deck
    displacement). Peaks are taken at the save times (`save_dt`, s); the whole history is returned. The
    number of accepted+rejected steps is in `result.history["n_steps"]`.
    `solver`: `"kvaerno5"` (default: diffrax's implicit `Kvaerno5`; it factorises the dense Jacobian of
    the whole system, so use small systems or be patient, and the exact vehicle model's Jacobian takes
    many minutes to compile), `"tsit5"`, `"dopri5"` or `"dopri8"` (explicit: no Jacobian, the choice for
    `vehicle_model="exact"`; at tight tolerances they take the steps the wheelsets' creep damping needs), or
    an adaptive diffrax solver instance. Run the exact-vehicle Tsit5 reference in a process pinned to one
    core (`taskset -c 0`, or `vbi_jax._jaxconfig.pin_to_one_cpu(0)` before the first computation): on two
    cores XLA:CPU (jaxlib 0.10.2) at times never completed it, every thread idle (4 of 5 tries; with
    `scan_kind="lax"` 3 of 3); pinned it always did.
    `vehicle_model` as in `simulate` (the same equations as the production path by default; `"exact"`
    starts from the exact model's steady curving, equal to the linearised model's to round-off); `t_start`
    and `initial` as in `simulate`; `en14363_evaluation` as in `simulate`, on the save times (every
    `save_dt`), the state steady at the first one."""
    solver = _reference_solver(solver)
    save_dt = check_positive(save_dt, "save_dt")
    if t_end is None:
        t_end = float(system.passage_time())
    t0 = float(system.start_time()) if t_start is None else float(t_start)
    n = int(round((t_end - t0) / save_dt))
    ts = jnp.asarray(t0 + save_dt * np.arange(1, n + 1))
    y0 = initial
    res, n_steps = _reference(
        system,
        motion,
        y0,
        jnp.asarray(t0),
        jnp.asarray(t0 + n * save_dt),
        ts,
        float(rtol),
        float(atol),
        float(dt0),
        int(max_steps),
        jnp.asarray(drift_tolerance),
        _linear(system, _check_vehicle_model(vehicle_model)),
        run_en14363_setup(system, save_dt, en14363_evaluation),
        solver,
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
    """Per signal of `signals` (keys of both results' `history`): the largest |run - ref| over `ref`'s save
    times, over `ref`'s largest |value| (dimensionless). `ref`'s times must be the first rows of `run`'s
    (e.g. a production run with `save_every=1` against a reference with `save_dt` its step); raises
    `VbiInputError` otherwise."""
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
