"""The verification cases of `reference/verification.md` on beams and the reference bridge.

Every case builds its structure with the public API (`vbi_jax.bridge`: `BridgeSpec`, `assemble_bridge`,
`modal_reduction`; `vbi_jax.integrate` through `vbi_jax.verify._moving`) and returns one `CaseResult` or a
list of them. Set-up is NumPy; the time integrations are jitted once per shape (all moving-force solves of
the suite share one compile).
"""

from __future__ import annotations

import functools
import math

import diffrax as dfx
import equinox as eqx
import numpy as np
import scipy.optimize

from .._errors import VbiInputError, check_positive
from ..bridge import (
    AbutmentBearings,
    BridgeSpec,
    DeckSection,
    Material,
    ModalBridge,
    assemble_bridge,
    modal_reduction,
)
from ._registry import CaseResult, check, register_case
from ._moving import SPRUNG_MASS_CASE_GRAVITY, moving_force_batch, sprung_mass_response, stack_modal


# ----------------------------------------------------------------------------------------------- Fryba
FRYBA_TABLE = {0.10: 1.097, 0.116: 1.085, 0.20: 1.065, 0.30: 1.411, 0.50: 1.705, 0.60: 1.731, 0.70: 1.720, 0.80: 1.676}
"""verification.md table: peak midspan deflection during the passage / P L^3 / (48 EI), by alpha."""


def fryba_midspan(alpha: float, tau, n_modes: int = 31) -> np.ndarray:
    """Fryba's series (undamped simply supported beam, constant force P moving at c = alpha c_cr), midspan
    deflection over the static P L^3 / (48 EI), at tau = c t / L in [0, 1]:
    `96/pi^4 sum_j sin(j pi/2) / (j^2 (j^2 - alpha^2)) [sin(j pi tau) - (alpha/j) sin(j^2 pi tau / alpha)]`.
    NumPy, independent of the FE/modal solver."""
    a = float(alpha)
    tau = np.asarray(tau, dtype=float)
    j = np.arange(1, int(n_modes) + 1, dtype=float).reshape((-1,) + (1,) * tau.ndim)
    sj = np.round(np.sin(j * np.pi / 2))
    terms = sj / (j**2 * (j**2 - a**2)) * (np.sin(j * np.pi * tau) - (a / j) * np.sin(j**2 * np.pi * tau / a))
    return 96.0 / np.pi**4 * terms.sum(0)


def fryba_daf(alpha: float, n_modes: int = 31, n_points: int = 100_001) -> float:
    """Peak of `fryba_midspan` over the passage 0 <= tau <= 1 (grid of `n_points`, then a bounded Brent
    refinement around the best grid point). alpha = c / c_cr, c_cr = omega_1 L / pi."""
    a = check_positive(alpha, "alpha", source="fryba_daf")
    n = int(n_modes)
    if n < 1:
        raise VbiInputError(f"expected n_modes >= 1, got {n_modes!r}", source="fryba_daf", field="n_modes")
    j = np.arange(1, n + 1)
    if np.min(np.abs(j - a)) < 1e-6:
        raise VbiInputError(
            f"alpha = {a} is a resonance j = {int(round(a))} of the series (not handled)",
            source="fryba_daf",
            field="alpha",
        )
    tau = np.linspace(0.0, 1.0, int(n_points))
    d = fryba_midspan(a, tau, n)
    k = int(np.argmax(d))
    h = tau[1] - tau[0]
    lo, hi = max(0.0, tau[k] - h), min(1.0, tau[k] + h)
    res = scipy.optimize.minimize_scalar(
        lambda x: -fryba_midspan(a, x, n), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
    )
    return float(max(d[k], -res.fun))


# ----------------------------------------------------------------------------------------------- structures
def beam_spec(
    length: float,
    youngs_modulus: float,
    inertia: float,
    mass_per_length: float,
    *,
    max_element: float | None = None,
    bearings: AbutmentBearings | None = None,
    damping_ratio: float = 0.0,
    **changes,
) -> BridgeSpec:
    """A straight single-span `BridgeSpec` with flexural rigidity E I (`youngs_modulus` Pa, `inertia` m^4
    in the vertical plane) and mass `mass_per_length` (kg/m), undamped by default, both abutments restrained
    vertically, radially, in torsion and along the deck (a single span needs its rigid-body motion along
    the axis fixed). The horizontal-plane inertia is 10 I, so that no lateral mode has the frequency of a
    vertical one (a degenerate pair would come out of the eigensolver mixed). `changes` go to `BridgeSpec`."""
    L = check_positive(length, "length", source="beam_spec")
    I = check_positive(inertia, "inertia", source="beam_spec")
    mu = check_positive(mass_per_length, "mass_per_length", source="beam_spec")
    h = L / 50 if max_element is None else check_positive(max_element, "max_element", source="beam_spec")
    kw = dict(
        spans=(L,),
        piers=(),
        radius=math.inf,
        deck=DeckSection(area=1.0, torsion_constant=I, inertia_vertical=I, inertia_horizontal=10 * I),
        deck_material=Material(youngs_modulus=youngs_modulus, density=mu),
        superimposed_mass=0.0,
        damping_ratio=damping_ratio,
        max_deck_element=h,
        stiffness="uncracked",
        bearings=AbutmentBearings(tangential=True) if bearings is None else bearings,
    )
    kw.update(changes)
    return BridgeSpec(**kw)


_MODE_AXES = ("omega", "zeta", "deck_modes", "participation", "effective_mass", "direction_fractions")
_DIRECTIONS = {"longitudinal": 0, "radial": 1, "vertical": 2, "torsional": 3}


def select_modes(modal: ModalBridge, direction: str = "vertical", n: int | None = None) -> ModalBridge:
    """The modes of `modal` whose deck motion is dominated by `direction` ("longitudinal", "radial",
    "vertical" or "torsional"), the first `n` of them (all by default). Exact for uncoupled straight decks,
    where a vertical force excites the vertical modes only."""
    if direction not in _DIRECTIONS:
        raise VbiInputError(
            f"expected one of {sorted(_DIRECTIONS)}, got {direction!r}", source="select_modes", field="direction"
        )
    d = np.argmax(np.asarray(modal.direction_fractions), axis=1)
    idx = np.flatnonzero(d == _DIRECTIONS[direction])
    if n is not None:
        if idx.size < n:
            raise VbiInputError(
                f"only {idx.size} {direction} modes in the model, {n} asked", source="select_modes", field="n"
            )
        idx = idx[:n]
    return eqx.tree_at(
        lambda m: tuple(getattr(m, k) for k in _MODE_AXES), modal, tuple(getattr(modal, k)[idx] for k in _MODE_AXES)
    )


def _all_modes(spec_or_model, n_max: int | None = None) -> ModalBridge:
    model = assemble_bridge(spec_or_model) if isinstance(spec_or_model, BridgeSpec) else spec_or_model
    return modal_reduction(model, model.n_dofs if n_max is None else min(n_max, model.n_dofs))


# the Biggs / Yang and Yau beam and vehicle (verification.md section 2)
BIGGS = dict(length=25.0, youngs_modulus=2.87e9, inertia=2.90, mass_per_length=2303.0)
VEHICLE = dict(mass=5750.0, stiffness=1595e3, damping=0.0, speed=100 / 3.6)
N_MODES = 10
N_STEPS = 2048  # steps per passage for every alpha (fixed: one compile for the whole suite)
BATCH = 8  # solves per vmapped call (one per alpha of the table)


@functools.lru_cache(maxsize=4)
def biggs_modal(n_modes: int = N_MODES) -> ModalBridge:
    """The Biggs beam (L = 25 m, E I = 2.87 GPa x 2.90 m^4, mu = 2303 kg/m, 50 elements, undamped), its
    first `n_modes` vertical modes."""
    return select_modes(_all_modes(beam_spec(**BIGGS)), "vertical", n_modes)


def _omega1(p=BIGGS):
    return (math.pi / p["length"]) ** 2 * math.sqrt(p["youngs_modulus"] * p["inertia"] / p["mass_per_length"])


def critical_speed(p=BIGGS) -> float:
    """c_cr = omega_1 L / pi (m/s) of the closed-form simple span."""
    return _omega1(p) * p["length"] / math.pi


def _static(P, p=BIGGS):
    return P * p["length"] ** 3 / (48 * p["youngs_modulus"] * p["inertia"])


def _daf_batch(alphas, n_steps, modals=None):
    """Peak midspan deflection / static for `alphas` (in batches of `BATCH`, the last one padded), `n_steps`
    per passage, on the Biggs beam (or the stacked `modals`)."""
    alphas = np.asarray(alphas, dtype=float)
    out = []
    for i in range(0, alphas.size, BATCH):
        a = alphas[i : i + BATCH]
        k = a.size
        b = BATCH if alphas.size >= BATCH or modals is not None else k
        pad = np.concatenate([a, np.full(b - k, a[-1])])
        md = stack_modal(biggs_modal(), b) if modals is None else modals
        r = moving_force_batch(
            md, 1.0, pad * critical_speed(), np.broadcast_to(np.asarray(n_steps), (b,)), capacity=N_STEPS + 1
        )
        out.append(np.asarray(r.peak_midspan)[:k] / _static(1.0))
    return np.concatenate(out)


@functools.lru_cache(maxsize=8)
def _table_dafs(n_steps: int = N_STEPS) -> np.ndarray:
    return _daf_batch(list(FRYBA_TABLE), n_steps)


# ----------------------------------------------------------------------------------------------- cases
def moving_force_case(
    alphas=None, *, reference: str = "table", tolerance: float = 0.01, n_steps: int = N_STEPS
) -> list[CaseResult]:
    """Peak midspan deflection during the passage over the static one, constant force on the undamped Biggs
    beam (10 vertical modes, `n_steps` GeneralizedAlpha steps per passage), against the verification.md
    table (`reference="table"`, the table's alphas) or Fryba's series with 31 modes (`"series"`, any
    alpha > 0 off the resonances)."""
    if reference not in ("table", "series"):
        raise VbiInputError(
            f"expected 'table' or 'series', got {reference!r}", source="moving_force_case", field="reference"
        )
    if alphas is None:
        alphas = list(FRYBA_TABLE)
    alphas = [check_positive(a, "alpha", source="moving_force_case") for a in np.atleast_1d(alphas)]
    if reference == "table":
        missing = [a for a in alphas if a not in FRYBA_TABLE]
        if missing:
            raise VbiInputError(
                f"no table value for alpha = {missing} (use reference='series')",
                source="moving_force_case",
                field="alpha",
            )
        refs = [FRYBA_TABLE[a] for a in alphas]
        note = "verification.md table (Fryba, 31 modes)"
    else:
        refs = [fryba_daf(a) for a in alphas]
        note = "Fryba's series, 31 modes (NumPy)"
    if n_steps > N_STEPS:
        raise VbiInputError(
            f"expected n_steps <= {N_STEPS}, got {n_steps}", source="moving_force_case", field="n_steps"
        )
    if list(alphas) == list(FRYBA_TABLE):
        got = _table_dafs(int(n_steps)).copy()
    else:
        got = _daf_batch(alphas, int(n_steps))
    return [check(f"moving-force alpha={a:.3f}", g, r, tolerance, note=note) for a, g, r in zip(alphas, got, refs)]


def fryba_series_case() -> list[CaseResult]:
    """The NumPy series (the reference of `moving-force --alpha`) reproduces the table to 1e-3."""
    return [
        check(
            f"fryba-series alpha={a:.3f}",
            fryba_daf(a),
            r,
            1e-3,
            relative=False,
            note="own 31-mode series vs verification.md table",
        )
        for a, r in FRYBA_TABLE.items()
    ]


def sprung_mass_case(tolerance: float = 0.02, force_tolerance: float = 0.01, n_steps: int = 2000) -> list[CaseResult]:
    """Biggs / Yang and Yau: sprung mass Mv = 5750 kg, kv = 1595 kN/m at 100 km/h on the undamped Biggs beam
    with 10 modes; peak midspan deflection (2.408 mm) and peak |acceleration| of the mass (0.148 m/s^2)
    within `tolerance`, the moving force M g peak (2.397 mm) within `force_tolerance`."""
    modal = biggs_modal()
    v = VEHICLE
    r = sprung_mass_response(modal, v["mass"], v["stiffness"], v["damping"], v["speed"], n_steps=n_steps)
    P = v["mass"] * SPRUNG_MASS_CASE_GRAVITY
    rf = moving_force_batch(
        stack_modal(modal, BATCH), P, np.full(BATCH, v["speed"]), np.full(BATCH, N_STEPS), capacity=N_STEPS + 1
    )
    note = "verification.md section 2 (10 modes)"
    return [
        check(
            "sprung-mass peak midspan deflection", 1e3 * float(r.peak_midspan), 2.408, tolerance, unit="mm", note=note
        ),
        check(
            "sprung-mass peak acceleration of the mass",
            float(r.peak_acceleration),
            0.148,
            tolerance,
            unit="m/s^2",
            note=note,
        ),
        check(
            "sprung-mass moving-force peak midspan deflection",
            1e3 * float(np.asarray(rf.peak_midspan)[0]),
            2.397,
            force_tolerance,
            unit="mm",
            note=note,
        ),
        check(
            "sprung-mass static midspan deflection (P L^3/48EI)",
            1e3 * _static(P),
            2.206,
            5e-4,
            unit="mm",
            note="closed form vs verification.md (checks the data)",
        ),
    ]


def integrator_case(tolerance: float = 1e-3) -> list[CaseResult]:
    """Two integrators on the same sprung-mass term: GeneralizedAlpha (fixed steps, production) against
    diffrax's Tsit5 (adaptive, rtol 1e-8): peak deflection and peak acceleration agree within `tolerance`."""
    modal = biggs_modal()
    v = VEHICLE
    ga = sprung_mass_response(modal, v["mass"], v["stiffness"], v["damping"], v["speed"], n_steps=2000)
    ts = sprung_mass_response(
        modal, v["mass"], v["stiffness"], v["damping"], v["speed"], n_steps=2000, solver=dfx.Tsit5()
    )
    note = "Tsit5 (adaptive) is the reference"
    return [
        check(
            "integrators: sprung-mass peak deflection",
            1e3 * float(ga.peak_midspan),
            1e3 * float(ts.peak_midspan),
            tolerance,
            unit="mm",
            note=note,
        ),
        check(
            "integrators: sprung-mass peak acceleration",
            float(ga.peak_acceleration),
            float(ts.peak_acceleration),
            tolerance,
            unit="m/s^2",
            note=note,
        ),
    ]


def frequency_cases(tolerance: float = 5e-3) -> list[CaseResult]:
    """Bridge modes against closed forms (FE model of `assemble_bridge`, `tolerance` relative):
    simple span (n^2 pi/(2 L^2) sqrt(EI/mu), n = 1..3); two equal spans (an intermediate vertical bearing
    through `BridgeModel.with_restraints`): the simple span of L, then clamped-pinned (3.9266/L)^2;
    cantilever clamped at s = 0 (`extra_restraints`) with roots 1.875104, 4.694091, 7.854757; fixed-fixed
    torsion of a solid steel shaft n/(2L) sqrt(GJ/I_m)."""
    p = BIGGS
    L = p["length"]
    c = math.sqrt(p["youngs_modulus"] * p["inertia"] / p["mass_per_length"]) / (2 * math.pi)
    out = []
    f = np.asarray(select_modes(_all_modes(beam_spec(**p, max_element=1.0), 60), "vertical", 3).frequencies)
    for n in (1, 2, 3):
        out.append(
            check(
                f"simple span f{n}",
                f[n - 1],
                (n * math.pi / L) ** 2 * c,
                tolerance,
                unit="Hz",
                note="n^2 pi/(2L^2) sqrt(EI/mu)",
            )
        )
    two = assemble_bridge(beam_spec(**{**p, "length": 2 * L}, max_element=1.0))
    mid = int(two.deck_nodes[np.argmin(np.abs(two.deck_s - L))])
    f = np.asarray(select_modes(_all_modes(two.with_restraints([(mid, 2)]), 60), "vertical", 2).frequencies)
    out.append(check("two-span f1", f[0], (math.pi / L) ** 2 * c, tolerance, unit="Hz", note="simple span of L"))
    out.append(
        check(
            "two-span f2",
            f[1],
            (3.926602 / L) ** 2 * c,
            tolerance,
            unit="Hz",
            note="clamped-pinned span, beta L = 3.9266",
        )
    )
    free = AbutmentBearings(radial=False, vertical=False, torsion=False)
    cant = assemble_bridge(
        beam_spec(**p, bearings=free, max_element=1.0), extra_restraints=[(0.0, j) for j in range(6)]
    )
    f = np.asarray(select_modes(_all_modes(cant, 60), "vertical", 3).frequencies)
    for n, beta in enumerate((1.875104, 4.694091, 7.854757)):
        out.append(
            check(f"cantilever f{n + 1}", f[n], (beta / L) ** 2 * c, tolerance, unit="Hz", note=f"beta L = {beta}")
        )
    # solid circular steel shaft, r = 0.5 m, both ends fixed in torsion
    r, rho, E, nu = 0.5, 7850.0, 210e9, 0.3
    J = math.pi * r**4 / 2
    shaft = BridgeSpec(
        spans=(L,),
        piers=(),
        radius=math.inf,
        superimposed_mass=0.0,
        damping_ratio=0.0,
        deck=DeckSection(area=math.pi * r**2, torsion_constant=J, inertia_vertical=J / 2, inertia_horizontal=J / 2),
        deck_material=Material(youngs_modulus=E, poisson_ratio=nu, density=rho),
        torsional_mass=rho * J,
        max_deck_element=L / 50,
        stiffness="uncracked",
        bearings=AbutmentBearings(tangential=True),
    )
    f = np.asarray(select_modes(_all_modes(shaft, 60), "torsional", 3).frequencies)
    G = E / (2 * (1 + nu))
    for n in (1, 2, 3):
        out.append(
            check(
                f"torsion shaft f{n}",
                f[n - 1],
                n / (2 * L) * math.sqrt(G * J / (rho * J)),
                tolerance,
                unit="Hz",
                note="n/(2L) sqrt(GJ/I_m), fixed-fixed",
            )
        )
    return out


def large_radius_case(tolerance: float = 1e-6) -> CaseResult:
    """The reference bridge (5 spans, 4 piers) with R = 1e7 m against the same bridge straight: largest
    relative difference of the first 10 natural frequencies (reference 0, absolute `tolerance`)."""
    spec = BridgeSpec()
    w_s = assemble_bridge(spec.replace(radius=math.inf)).eigen(10)[0]
    w_c = assemble_bridge(spec.replace(radius=1e7)).eigen(10)[0]
    return check(
        "reference bridge R=1e7 m vs straight: max |f/f_straight - 1|, 10 modes",
        float(np.max(np.abs(w_c / w_s - 1))),
        0.0,
        tolerance,
        relative=False,
        note="curvature effects O((L/R)^2) ~ 1e-9",
    )


def time_step_convergence_case(tolerance: float = 1e-3) -> list[CaseResult]:
    """Convergence of the moving-force peak (all table alphas, 10 modes) in the time step: halving the step
    from T/1024 to T/2048 changes the DAF by less than `tolerance` (absolute, largest over alphas), and the
    largest error against Fryba's series falls by 25 % or more at each halving from T/64 to T/512.

    (The fall is about 1/2 per halving, not the 1/4 of a second-order method in its asymptotic range: at
    alpha = 0.1 the passage lasts 5 periods of mode 1, 45 of mode 3, and the trapezoidal rule's period
    error in mode 3 still shifts its phase noticeably; the amplitude it carries is 1e-4 of the static.)"""
    counts = (64, 128, 256, 512, 1024, N_STEPS)
    dafs = {n: np.asarray(_table_dafs(n)) for n in counts}
    series = np.array([fryba_daf(a) for a in FRYBA_TABLE])
    out = [
        check(
            f"dt convergence: max |DAF(T/{N_STEPS}) - DAF(T/{N_STEPS // 2})|",
            np.max(np.abs(dafs[N_STEPS] - dafs[N_STEPS // 2])),
            0.0,
            tolerance,
            relative=False,
            note="change on halving the step",
        )
    ]
    errs = {n: float(np.max(np.abs(dafs[n] / series - 1))) for n in counts}
    for n in counts[1:4]:
        out.append(
            check(
                f"dt convergence: error(T/{n}) / error(T/{n // 2})",
                errs[n] / errs[n // 2],
                0.0,
                0.75,
                relative=False,
                note=f"error vs series {errs[n // 2]:.2e} -> {errs[n]:.2e}; must fall (ratio <= 0.75)",
            )
        )
    return out


def mode_convergence_case(tolerance: float = 2e-3, alpha: float = 0.8) -> list[CaseResult]:
    """Convergence of the moving-force peak in the number of modes at `alpha`: the same 10-mode bridge with
    its modes above k switched off (zero mode shapes), k = 1..10, in one batch. Per k, the DAF agrees with
    Fryba's series truncated at k modes (1e-3); the error against the 31-mode series falls from k = 1 to 3
    to 5 (the even modes do not move the midspan); the DAF changes by less than `tolerance` (relative) from
    5 to 10 modes."""
    base = biggs_modal()
    ks = (1, 2, 3, 4, 5, 6, 8, 10)
    m = base.n_modes
    masks = np.array([[1.0 if i < k else 0.0 for i in range(m)] for k in ks])
    stacked = stack_modal(base, len(ks))
    stacked = eqx.tree_at(lambda b: b.deck_modes, stacked, stacked.deck_modes * masks[:, :, None, None])
    d = dict(zip(ks, _daf_batch([alpha] * len(ks), N_STEPS, modals=stacked)))
    ref = fryba_daf(alpha)
    e = {k: abs(d[k] / ref - 1) for k in ks}
    out = [
        check(
            f"mode convergence alpha={alpha}: DAF({k} modes) vs series with {k} modes",
            d[k],
            fryba_daf(alpha, n_modes=k),
            1e-3,
            note="Fryba's series truncated alike",
        )
        for k in (1, 3, 5, 10)
    ]
    for k0, k1 in ((1, 3), (3, 5)):
        out.append(
            check(
                f"mode convergence alpha={alpha}: error({k1} modes) / error({k0} modes)",
                e[k1] / e[k0],
                0.0,
                0.75,
                relative=False,
                note=f"error vs 31-mode series {e[k0]:.2e} -> {e[k1]:.2e}; must fall (ratio <= 0.75)",
            )
        )
    out.append(
        check(
            f"mode convergence alpha={alpha}: DAF(10 modes) vs DAF(5 modes)",
            d[10],
            d[5],
            tolerance,
            note="change from 5 to 10 modes",
        )
    )
    return out


for _name, _fn in (
    ("moving-force", moving_force_case),
    ("fryba-series", fryba_series_case),
    ("sprung-mass", sprung_mass_case),
    ("integrators", integrator_case),
    ("frequencies", frequency_cases),
    ("large-radius", large_radius_case),
    ("dt-convergence", time_step_convergence_case),
    ("mode-convergence", mode_convergence_case),
):
    register_case(_name, _fn, replace=True)
