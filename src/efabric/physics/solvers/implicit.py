"""Backward Euler with Newton iterations on the velocity change (Baraff & Witkin 1998).

Unknown dv over a step h: R(dv) = M dv - h f(x0 + h (v0 + dv), v0 + dv) = 0. Each Newton step
solves the filtered system (S A S + I - S) d = -S R with A = M - h df/dv - h^2 df/dx, S the
per-vertex constraint projections and (I - S) dv the prescribed velocity changes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from efabric.errors import SolverDivergence
from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.model import ClothModel, State


def default_constraints(model: ClothModel) -> VertexConstraints:
    """Free vertices except model.fixed, which keep their velocity."""
    c = VertexConstraints.free(model.n_vertices)
    c.fix(np.flatnonzero(model.fixed))
    return c


def projection_matrix(constraints: VertexConstraints) -> sp.csr_matrix:
    """Block-diagonal S (3n, 3n) of the per-vertex projections."""
    n = len(constraints.projection)
    return sp.bsr_matrix((constraints.projection, np.arange(n), np.arange(n + 1)),
                         shape=(3 * n, 3 * n)).tocsr()


class ImplicitEuler:
    """Backward Euler stepper for a ClothModel and its force terms.

    newton_tol: stop when the mass-weighted RMS of the velocity residual M^-1 S R is below it
    (m/s). max_newton: Newton iterations before the step is halved (at most max_halvings times,
    then SolverDivergence). linear_solver: "direct" (SuperLU) or "cg" (block-Jacobi
    preconditioned CG; needs a positive-definite system, i.e. projected/PSD force Jacobians).
    The direct factorisation is kept across iterations and steps of the same dt and constraints
    (a chord Newton method) and refreshed, with a new Jacobian, whenever an iteration leaves more
    than `refresh` times the squared residual or its line search fails (info["factorizations"]).
    strict=False accepts a step whose residual fell but did not reach newton_tol in max_newton
    iterations (an inexact Newton step, counted in info["unconverged"]) instead of halving it.
    `lagged` terms enter the residual (the step stays backward Euler) but not the Newton matrix:
    for weak, wide-stencil terms such as the bending of a light fabric, whose Jacobian would
    triple the factorisation's fill.
    """

    def __init__(
        self,
        model: ClothModel,
        forces: Sequence[ForceTerm],
        *,
        newton_tol: float = 1e-3,
        max_newton: int = 8,
        max_halvings: int = 4,
        linear_solver: str = "direct",
        cg_tol: float = 1e-6,
        strict: bool = True,
        lagged: Sequence[ForceTerm] = (),
        refresh: float = 0.25,
    ):
        if linear_solver not in ("direct", "cg"):
            raise ValueError(f"unknown linear solver {linear_solver!r}")
        self.model = model
        self.forces = list(forces)
        self.lagged = list(lagged)
        self.refresh = refresh
        self.newton_tol = newton_tol
        self.max_newton = max_newton
        self.max_halvings = max_halvings
        self.linear_solver = linear_solver
        self.cg_tol = cg_tol
        self.strict = strict
        self.unconverged = 0
        self.mass = np.repeat(model.mass, 3)
        self.steps = 0
        self.factorizations = 0
        self._cache = None  # (dt, projections, solve) of the last direct factorisation

    def step(
        self,
        state: State,
        dt: float,
        constraints: VertexConstraints | None = None,
        collision: CollisionHandler | None = None,
    ) -> State:
        """Advance `state` by dt; info["newton"] holds the Newton iterations, info["substeps"] the
        number of (halved) sub-steps."""
        cons = default_constraints(self.model) if constraints is None else VertexConstraints(
            constraints.projection.copy(), constraints.prescribed_dv.copy())
        if collision is not None:
            collision.begin_step(state.x, state.v, dt, cons)
        self.steps += 1
        x, v, iters, subs = self._advance(state.x, state.v, state.t, dt, cons, 0)
        if collision is not None:
            x, v = collision.end_step(state.x, x, v, dt)
        info = dict(state.info, newton=iters, substeps=subs, step=self.steps,
                    factorizations=self.factorizations, unconverged=self.unconverged)
        return State(x, v, state.t + dt, info)

    def _advance(self, x0, v0, t0, h, cons, depth):
        """One backward Euler step, or two half steps (recursively) when Newton fails."""
        try:
            x, v, iters = self._newton(x0, v0, t0, h, cons)
            return x, v, iters, 1
        except _NewtonFailure as failure:
            if depth >= self.max_halvings:
                raise SolverDivergence(
                    f"step {self.steps} at t = {t0:.6g} s: {failure} after {depth} step halvings") from None
        # a prescribed velocity change is spread over the two halves
        half = VertexConstraints(cons.projection, 0.5 * cons.prescribed_dv)
        xa, va, ia, sa = self._advance(x0, v0, t0, 0.5 * h, half, depth + 1)
        xb, vb, ib, sb = self._advance(xa, va, t0 + 0.5 * h, 0.5 * h, half, depth + 1)
        return xb, vb, ia + ib, sa + sb

    def _newton(self, x0, v0, t0, h, cons):
        shape = x0.shape
        s = projection_matrix(cons)
        dv = cons.prescribed_dv.ravel().copy()
        m = self.mass

        def residual(dvec, jacobian):
            v1 = v0 + dvec.reshape(shape)
            r = sum_forces(self.forces, x0 + h * v1, v1, t0 + h, jacobian)
            if self.lagged:
                r.forces += sum_forces(self.lagged, x0 + h * v1, v1, t0 + h).forces
            res = m * dvec - h * r.forces.ravel()
            if not np.all(np.isfinite(res)):
                raise _NewtonFailure("non-finite forces")
            return s @ res, r

        solve = self._reusable(h, cons)
        res, r = residual(dv, solve is None)
        merit = initial = _merit(res, m)
        scale = float(m.sum())
        fresh = False
        for it in range(self.max_newton + 1):
            if np.sqrt(merit / scale) <= self.newton_tol:
                v1 = v0 + dv.reshape(shape)
                return x0 + h * v1, v1, it
            if it == self.max_newton:
                break
            if solve is None:
                if r.dfdx is None and r.dfdv is None:
                    res, r = residual(dv, True)
                solve = self._factor(self._system(r, h, s), h, cons)
                fresh = True
            d = solve(-res)
            if not np.all(np.isfinite(d)):
                raise _NewtonFailure(f"non-finite Newton update at iteration {it + 1}")
            alpha = 1.0
            while True:
                trial = dv + alpha * d
                res_t, r_t = residual(trial, False)
                merit_t = _merit(res_t, m)
                if merit_t < merit or alpha < 1.0 / 16:
                    break
                alpha *= 0.5
            if merit_t > self.refresh * merit and not fresh:
                solve = None  # the reused factorisation no longer contracts well: refresh it
            if merit_t < merit:
                dv, res, r, merit = trial, res_t, r_t, merit_t
            elif fresh:
                raise _NewtonFailure(f"no decrease of the residual at iteration {it + 1}")
            fresh = False
        if not self.strict and merit < initial:
            self.unconverged += 1
            v1 = v0 + dv.reshape(shape)
            return x0 + h * v1, v1, self.max_newton
        raise _NewtonFailure(f"Newton did not converge in {self.max_newton} iterations")

    def _system(self, r, h: float, s: sp.csr_matrix) -> sp.csr_matrix:
        """S (M - h df/dv - h^2 df/dx) S + I - S."""
        a = sp.diags(self.mass, format="csr")
        if r.dfdv is not None:
            a = a - h * r.dfdv
        if r.dfdx is not None:
            a = a - (h * h) * r.dfdx
        return (s @ a @ s + sp.identity(s.shape[0], format="csr") - s).tocsr()

    def _reusable(self, h: float, cons: VertexConstraints):
        """The last direct factorisation if it was made for this step size and constraint set."""
        cached = self._cache
        if cached is None or self.linear_solver != "direct" or cached[0] != h:
            return None
        return cached[2] if np.array_equal(cached[1], cons.projection) else None

    def _factor(self, system: sp.csr_matrix, h: float, cons: VertexConstraints):
        self.factorizations += 1
        if self.linear_solver == "direct":
            try:
                # the system is symmetric positive definite: symmetric mode with diagonal pivots
                # keeps the minimum-degree ordering's sparsity (5-20x less fill and time here)
                lu = spla.splu(system.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options={"SymmetricMode": True})
            except RuntimeError as exc:
                raise _NewtonFailure(f"singular system ({exc})") from None
            self._cache = (h, cons.projection.copy(), lu.solve)
            return lu.solve
        inv = _block_jacobi(system)

        def solve(rhs):
            sol, info = spla.cg(system, rhs, rtol=self.cg_tol, maxiter=2000, M=inv)
            if info != 0:
                raise _NewtonFailure("CG did not converge")
            return sol

        return solve


class _NewtonFailure(Exception):
    pass


def _merit(res: np.ndarray, mass: np.ndarray) -> float:
    """||S R||^2 in the inverse mass norm."""
    return float(np.sum(res * res / mass))


def _block_jacobi(a: sp.csr_matrix) -> spla.LinearOperator:
    """Inverse of the 3x3 diagonal blocks as a preconditioner."""
    n = a.shape[0] // 3
    blocks = np.zeros((n, 3, 3))
    for r in range(3):
        for c in range(3):
            blocks[:, r, c] = a[r::3, c::3].diagonal()
    inv = np.linalg.inv(blocks)
    return spla.LinearOperator(a.shape, lambda y: np.einsum("kij,kj->ki", inv, y.reshape(n, 3)).ravel())


def simulate(
    solver: ImplicitEuler,
    state: State,
    t_end: float,
    dt: float,
    *,
    constraints: VertexConstraints | Callable[[State], VertexConstraints] | None = None,
    collision: CollisionHandler | None = None,
    frame_dt: float | None = None,
    on_frame: Callable[[State], None] | None = None,
) -> State:
    """Step from state.t to t_end with steps of at most dt; call on_frame every frame_dt (and at 0).

    `constraints` is fixed, or a function of the state at the start of each step (moving clamps).
    """
    frame_dt = dt if frame_dt is None else frame_dt
    next_frame = state.t
    newton = 0
    while True:
        if on_frame is not None and state.t >= next_frame - 1e-9 * frame_dt:
            on_frame(state)
            next_frame += frame_dt
        if state.t >= t_end - 1e-12 * dt:
            break
        h = min(dt, t_end - state.t, max(next_frame - state.t, 1e-12 * dt) if on_frame else dt)
        cons = constraints(state) if callable(constraints) else constraints
        state = solver.step(state, h, cons, collision)
        newton += state.info["newton"]
    state.info["newton_total"] = newton
    return state
