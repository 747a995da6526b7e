"""Second-order structural systems as diffrax terms, and a generalised-alpha diffrax solver.

`StructuralTerm` describes `M u'' + C u' + K u = f(t, u, v)` with state `y = (u, v)`. Its vector field is the
first-order form `(v, M^-1 (f - C v - K u))`, so the same term runs with diffrax's own solvers (`Kvaerno5`,
`Tsit5`, ...: the reference path) and with `GeneralizedAlpha` (the production path), a fixed-step
structural-dynamics scheme of the Newmark family written as a diffrax solver.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import jax.tree_util as jtu
from jaxtyping import Array, Float

from diffrax._local_interpolation import LocalLinearInterpolation
from diffrax._solution import RESULTS


def _matvec(mat, x, diagonal: bool):
    return mat * x if diagonal else mat @ x


class StructuralTerm(dfx.AbstractTerm):
    r"""`M u'' + C u' + K u = f(t, u, v, args)`, state `y = (u, v)`.

    **Fields**

    - `mass`, `damping`, `stiffness`: `(n,)` diagonals when `diagonal=True` (modal coordinates), else `(n, n)`
      matrices. Units are the system's own (kg, N s/m, N/m for physical DOFs; 1, 1/s, 1/s^2 for mass-normalised
      modal coordinates).
    - `force`: callable `f(t, u, v, args) -> (n,)`, the external and nonlinear forces (N). A pytree (e.g. an
      `eqx.Module`) so that data it closes over are traced, not baked in.
    - `diagonal`: static.
    """

    mass: Float[Array, "..."]
    damping: Float[Array, "..."]
    stiffness: Float[Array, "..."]
    force: Callable
    diagonal: bool = eqx.field(static=True, default=False)

    def acceleration(self, t, u, v, args):
        rhs = (
            self.force(t, u, v, args)
            - _matvec(self.damping, v, self.diagonal)
            - _matvec(self.stiffness, u, self.diagonal)
        )
        if self.diagonal:
            return rhs / self.mass
        return jnp.linalg.solve(self.mass, rhs)

    def vf(self, t, y, args):
        u, v = y
        return (v, self.acceleration(t, u, v, args))

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return jtu.tree_map(lambda x: control * x, vf)


def _unwrap(terms) -> StructuralTerm:
    # diffrax wraps terms (direction handling); integration here is forward in time.
    while not isinstance(terms, StructuralTerm):
        terms = terms.term
    return terms


class GeneralizedAlpha(dfx.AbstractSolver):
    r"""Generalised-alpha method (Chung and Hulbert 1993) for `StructuralTerm`s, as a diffrax solver.

    Second order accurate, unconditionally stable for linear systems, with numerical dissipation of the
    high frequencies set by the spectral radius at infinity `rho_inf` in [0, 1]: `rho_inf = 1` is Newmark's
    average-acceleration (trapezoidal) rule, without dissipation. Use it with `diffrax.ConstantStepSize`.

    Forces that depend on the state are evaluated at a predicted state (one fixed-point pass per
    `n_corrections`); forces that depend on time only are treated exactly.

    The solver state carries the acceleration at the start of the step and the factorisation of the
    effective matrix for the step size of the first step (refactorised only when a step of another size comes,
    such as a shortened last step).
    """

    rho_inf: float = eqx.field(static=True, default=1.0)
    n_corrections: int = eqx.field(static=True, default=1)

    term_structure: ClassVar = StructuralTerm
    interpolation_cls: ClassVar = LocalLinearInterpolation

    def order(self, terms):
        return 2

    def _coefficients(self):
        r = self.rho_inf
        am = (2.0 * r - 1.0) / (r + 1.0)
        af = r / (r + 1.0)
        gamma = 0.5 - am + af
        beta = 0.25 * (1.0 - am + af) ** 2
        return am, af, gamma, beta

    def _effective(self, term: StructuralTerm, dt):
        am, af, gamma, beta = self._coefficients()
        meff = (1 - am) * term.mass + (1 - af) * gamma * dt * term.damping + (1 - af) * beta * dt**2 * term.stiffness
        if term.diagonal:
            return meff
        return jsl.lu_factor(meff)

    def _solve(self, term, fact, rhs):
        if term.diagonal:
            return rhs / fact
        return jsl.lu_solve(fact, rhs)

    def init(self, terms, t0, t1, y0, args):
        terms = _unwrap(terms)
        u0, v0 = y0
        a0 = terms.acceleration(t0, u0, v0, args)
        dt = jnp.asarray(t1 - t0, dtype=u0.dtype)
        return (a0, dt, self._effective(terms, dt))

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del made_jump
        terms = _unwrap(terms)
        am, af, gamma, beta = self._coefficients()
        u0, v0 = y0
        a0, dt_fact, fact = solver_state
        dt = jnp.asarray(t1 - t0, dtype=u0.dtype)
        if terms.diagonal:
            fact_now = self._effective(terms, dt)
        else:
            same = jnp.abs(dt - dt_fact) <= 1e-12 * jnp.abs(dt_fact)
            fact_now = jax.lax.cond(same, lambda: fact, lambda: self._effective(terms, dt))
        ta = t0 + (1 - af) * dt
        # Newmark predictors (the part of u1, v1 known before a1)
        u_pred = u0 + dt * v0 + dt**2 * (0.5 - beta) * a0
        v_pred = v0 + dt * (1 - gamma) * a0
        mv = lambda m, x: _matvec(m, x, terms.diagonal)  # noqa: E731

        def solve_a1(a1_guess):
            u1g = u_pred + beta * dt**2 * a1_guess
            v1g = v_pred + gamma * dt * a1_guess
            f = terms.force(ta, (1 - af) * u1g + af * u0, (1 - af) * v1g + af * v0, args)
            rhs = (
                f
                - am * mv(terms.mass, a0)
                - mv(terms.damping, (1 - af) * v_pred + af * v0)
                - mv(terms.stiffness, (1 - af) * u_pred + af * u0)
            )
            return self._solve(terms, fact_now, rhs)

        a1 = solve_a1(a0)
        for _ in range(self.n_corrections):
            a1 = solve_a1(a1)
        u1 = u_pred + beta * dt**2 * a1
        v1 = v_pred + gamma * dt * a1
        y1 = (u1, v1)
        dense_info = dict(y0=y0, y1=y1)
        return y1, None, dense_info, (a1, dt_fact, fact), RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)


class ScanRungeKutta(dfx.AbstractSolver):
    r"""A fixed-step explicit Runge-Kutta method whose stages run in a `lax.scan`, as a diffrax solver.

    diffrax's own explicit solvers unroll their stages, so a large vector field appears once per stage in
    the compiled program; here it appears once, whatever the number of stages, which divides the compile
    time of an expensive coupled vector field by the stage count at no cost in run time. Use it with
    `diffrax.ConstantStepSize`. `tableau` is (a, b, c): the strictly lower-triangular (s, s) matrix, the
    weights (s,) and the nodes (s,); the default is Bogacki-Shampine's third-order method (Bosh3's main
    stages), `ScanRungeKutta.rk4()` the classical fourth-order one.

    Its solver state is None, or the vector field at the step's start when the caller already has it (a
    loop that evaluates the field at each step's end for its own outputs passes it on: first-same-as-last
    without the solver needing to know about the outputs), which saves one evaluation per step.
    """

    a: tuple = eqx.field(static=True, default=((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.75, 0.0)))
    b: tuple = eqx.field(static=True, default=(2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0))
    c: tuple = eqx.field(static=True, default=(0.0, 0.5, 0.75))
    order_: int = eqx.field(static=True, default=3)

    term_structure: ClassVar = dfx.AbstractTerm
    interpolation_cls: ClassVar = LocalLinearInterpolation

    @classmethod
    def rk4(cls) -> "ScanRungeKutta":
        return cls(
            a=((0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)),
            b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
            c=(0.0, 0.5, 0.5, 1.0),
            order_=4,
        )

    @classmethod
    def heun(cls) -> "ScanRungeKutta":
        return cls(a=((0.0, 0.0), (1.0, 0.0)), b=(0.5, 0.5), c=(0.0, 1.0), order_=2)

    def order(self, terms):
        return self.order_

    def init(self, terms, t0, t1, y0, args):
        return None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        # `solver_state`, when not None, is the vector field at (t0, y0), already known to the caller (it
        # evaluated it for its own outputs): the first stage is then not recomputed
        del made_jump
        h = t1 - t0
        s = len(self.b)
        A = jnp.asarray(self.a)
        cc = jnp.asarray(self.c)
        ks0 = jtu.tree_map(lambda x: jnp.zeros((s,) + jnp.shape(x), jnp.result_type(x)), y0)
        first = 0
        if solver_state is not None:
            ks0 = jtu.tree_map(lambda k, f: k.at[0].set(f), ks0, solver_state)
            first = 1

        def stage(ks, i):
            yi = jtu.tree_map(lambda y, k: y + h * jnp.tensordot(A[i], k, axes=1), y0, ks)
            ki = terms.vf(t0 + cc[i] * h, yi, args)
            ks = jtu.tree_map(lambda k, kn: k.at[i].set(kn), ks, ki)
            return ks, None

        ks, _ = jax.lax.scan(stage, ks0, jnp.arange(first, s))
        bb = jnp.asarray(self.b)
        y1 = jtu.tree_map(lambda y, k: y + h * jnp.tensordot(bb, k, axes=1), y0, ks)
        return y1, None, dict(y0=y0, y1=y1), None, RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step_evaluated(self, field: Callable, t0, t1, y0, f0):
        """One step from `y0` at `t0` to `t1` (s) and the field at its end, with `field(t, y)` -> (dy/dt, aux)
        appearing once in the program: the end's evaluation is the stages' scan's last (its row of the
        tableau the weights), where a step followed by its own evaluation would hold the field twice.

        Arguments:
            field: the vector field with its by-products (`aux`, a pytree).
            t0, t1: the step's start and end (s); `t1` = `t0` gives `y0` and the field there.
            y0: the state at `t0`.
            f0: the field's derivative at (`t0`, `y0`), the first stage (known to the caller).

        Returns:
            (the state at `t1`, the field's derivative there, its `aux` there)."""
        h = t1 - t0
        s = len(self.b)
        # rows 1..s-1: the stages; row s: the weights (the end state); column s weighs nothing
        A = jnp.asarray([list(r) + [0.0] for r in self.a] + [list(self.b) + [0.0]])
        cc = jnp.asarray(tuple(self.c) + (1.0,))
        ks0 = jtu.tree_map(lambda f: jnp.zeros((s + 1,) + jnp.shape(f), jnp.result_type(f)).at[0].set(f), f0)
        aux0 = jtu.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(lambda: field(t0, y0)[1]))

        def stage(carry, i):
            ks, _, _ = carry
            yi = jtu.tree_map(lambda y, k: y + h * jnp.tensordot(A[i], k, axes=1), y0, ks)
            ki, aux = field(t0 + cc[i] * h, yi)
            return (jtu.tree_map(lambda k, kn: k.at[i].set(kn), ks, ki), yi, aux), None

        (ks, y1, aux), _ = jax.lax.scan(stage, (ks0, y0, aux0), jnp.arange(1, s + 1))
        return y1, jtu.tree_map(lambda k: k[s], ks), aux
