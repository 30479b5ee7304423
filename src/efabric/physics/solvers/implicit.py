"""Backward Euler or BDF2 with Newton iterations on the velocity change (Baraff & Witkin 1998).

Unknown dv = v1 - v0 over a step h. Both schemes share one residual,
R(dv) = M (v1 - vb) - b f(xb + b v1, v1), with xb = x0, vb = v0, b = h for backward Euler and,
for BDF2 with step ratio w = h / h_prev (Hairer & Wanner II, III.5 variable-step form),
xb = c0 x0 - c1 x_prev, vb = c0 v0 - c1 v_prev, b = h (1 + w) / (1 + 2 w),
c0 = (1 + w)^2 / (1 + 2 w), c1 = w^2 / (1 + 2 w); in the directions a constraint holds, xb is
shifted so that those move by backward Euler (x1 = x0 + h v1, what constraints are set up for).
Each Newton step solves the filtered system (S A S + I - S) d = -S R with
A = M - b df/dv - b^2 df/dx, S the per-vertex constraint projections and (I - S) dv the
prescribed velocity changes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse.linalg as spla

from efabric.errors import SolverDivergence
from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.linear import BlockSystem, DirectSolver, SingularSystem, filtered_system


def default_constraints(model: ClothModel) -> VertexConstraints:
    """Free vertices except model.fixed, which keep their velocity."""
    c = VertexConstraints.free(model.n_vertices)
    c.fix(np.flatnonzero(model.fixed))
    return c


SCHEMES = ("euler", "bdf2")
MAX_BDF2_RATIO = 2.0  # variable-step BDF2 is zero-stable below 1 + sqrt(2); larger jumps restart


class ImplicitEuler:
    """Backward Euler (scheme="euler") or BDF2 (scheme="bdf2") stepper for a ClothModel.

    BDF2 is second order and L-stable, far less dissipative at large steps; its first step, a step
    that does not continue the previous one (another state, or h more than twice the last) and the
    halves of a failed step start from backward Euler or the halves' own history.

    newton_tol: stop when the mass-weighted RMS of the velocity residual M^-1 S R is below it
    (m/s). max_newton: Newton iterations before the step is halved (at most max_halvings times,
    then SolverDivergence). linear_solver: "direct" (supernodal Cholesky for a symmetric positive
    definite system, its symbolic analysis kept while the sparsity pattern stays; SuperLU for any
    other: `linear`) or "cg" (block-Jacobi preconditioned CG; needs a positive-definite system,
    i.e. projected/PSD force Jacobians).
    The direct factorisation is kept across iterations and steps of the same dt and constraints
    (a chord Newton method) and refreshed, with a new Jacobian, whenever an iteration leaves more
    than `refresh` times the squared residual or its line search fails (info["factorizations"]).
    strict=False accepts a step whose merit fell but did not reach newton_tol in max_newton
    iterations (an inexact Newton step, counted in info["unconverged"]) instead of halving it.
    merit: what the line search decreases: "residual" (||S R||^2 in the inverse-mass norm, any
    forces) or "energy" (the step's incremental potential 1/2 |v1 - vb|_M^2 + U, Armijo rule;
    only for conservative forces that report their energy: it converges far more steadily on
    buckling membranes, whose projected Jacobian is not the exact one).
    `lagged` terms enter the residual (the step stays implicit) but not the Newton matrix:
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
        scheme: str = "euler",
        merit: str = "residual",
    ):
        if linear_solver not in ("direct", "cg"):
            raise ValueError(f"unknown linear solver {linear_solver!r}")
        if scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r} (expected one of {', '.join(SCHEMES)})")
        if merit not in ("residual", "energy"):
            raise ValueError(f"unknown merit {merit!r}")
        self.scheme = scheme
        self.merit = merit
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
        self._cache = None  # (b, projections, solve) of the last direct factorisation
        self._direct = DirectSolver()
        self._history = None  # (x_end, v_end, x_start, v_start, h) of the last step, for BDF2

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
        x, v, iters, subs, prev = self._advance(state.x, state.v, state.t, dt, cons, 0,
                                                self._previous(state))
        if collision is not None:
            x, v = collision.end_step(state.x, x, v, dt)
        if self.scheme == "bdf2":
            self._history = (x.copy(), v.copy(), *prev)
        info = dict(state.info, newton=iters, substeps=subs, step=self.steps,
                    factorizations=self.factorizations, unconverged=self.unconverged)
        return State(x, v, state.t + dt, info)

    def _previous(self, state: State):
        """(x_prev, v_prev, h_prev) when `state` is where the last step ended, else None."""
        hist = self._history
        if hist is None or not (np.array_equal(hist[0], state.x) and np.array_equal(hist[1], state.v)):
            return None
        return hist[2:]

    def _advance(self, x0, v0, t0, h, cons, depth, prev):
        """One step, or two half steps (recursively) when Newton fails; also returns the start of
        the last sub-step and its length, the next step's BDF2 history."""
        if prev is not None and self.scheme == "bdf2" and h <= MAX_BDF2_RATIO * prev[2]:
            w = h / prev[2]
            c0, c1 = (1 + w) ** 2 / (1 + 2 * w), w * w / (1 + 2 * w)
            b = h * (1 + w) / (1 + 2 * w)
            xb = c0 * x0 - c1 * prev[0]
            # held directions (fixed, prescribed, contact normals) move by backward Euler,
            # x1 = x0 + h v1 with their known v1, as the constraints were set up for
            held = x0 + (h - b) * (v0 + cons.prescribed_dv) - xb
            base = (xb + held - cons.filter(held), c0 * v0 - c1 * prev[1], b)
        else:
            base = (x0, v0, h)
        try:
            x, v, iters = self._newton(x0, v0, t0 + h, base, cons)
            return x, v, iters, 1, (x0, v0, h)
        except _NewtonFailure as failure:
            if depth >= self.max_halvings:
                raise SolverDivergence(
                    f"step {self.steps} at t = {t0:.6g} s: {failure} after {depth} step halvings") from None
        # a prescribed velocity change is spread over the two halves
        half = VertexConstraints(cons.projection, 0.5 * cons.prescribed_dv)
        xa, va, ia, sa, pa = self._advance(x0, v0, t0, 0.5 * h, half, depth + 1, prev)
        xb, vb, ib, sb, pb = self._advance(xa, va, t0 + 0.5 * h, 0.5 * h, half, depth + 1, pa)
        return xb, vb, ia + ib, sa + sb, pb

    def _newton(self, x0, v0, t1, base, cons):
        """Solve R(dv) = 0 for the step ending at t1 with base (xb, vb, b) (module docstring)."""
        xb, vb, h = base
        shape = x0.shape
        proj = cons.projection
        dv = cons.prescribed_dv.ravel().copy()
        m = self.mass
        offset = m * (v0 - vb).ravel()

        def residual(dvec, jacobian):
            v1 = v0 + dvec.reshape(shape)
            r = sum_forces(self.forces, xb + h * v1, v1, t1, jacobian)
            if self.lagged:
                lag = sum_forces(self.lagged, xb + h * v1, v1, t1)
                r.forces += lag.forces
                r.energy += lag.energy
            inertia = m * dvec + offset
            res = inertia - h * r.forces.ravel()
            if not np.all(np.isfinite(res)):
                raise _NewtonFailure("non-finite forces")
            res = np.einsum("kij,kj->ki", proj, res.reshape(shape)).ravel()
            # the incremental potential 1/2 |v1 - vb|_M^2 + U(xb + b v1), whose gradient is R
            return res, r, _merit(res, m) if by_residual else 0.5 * _merit(inertia, m) + r.energy

        by_residual = self.merit == "residual"
        solve = self._reusable(h, cons)
        res, r, merit = residual(dv, solve is None)
        initial = merit
        scale = float(m.sum())
        fresh = False
        for it in range(self.max_newton + 1):
            if np.sqrt(_merit(res, m) / scale) <= self.newton_tol:
                v1 = v0 + dv.reshape(shape)
                return xb + h * v1, v1, it
            if it == self.max_newton:
                break
            if solve is None:
                if r.dfdx is None and r.dfdv is None:  # the matrix terms' Jacobians at dv only
                    v1 = v0 + dv.reshape(shape)
                    r = sum_forces(self.forces, xb + h * v1, v1, t1, True)
                solve = self._factor(filtered_system(self.mass, r.dfdv, r.dfdx, h, proj), h, cons)
                fresh = True
            d = solve(-res)
            if not np.all(np.isfinite(d)):
                raise _NewtonFailure(f"non-finite Newton update at iteration {it + 1}")
            # Armijo on the energy (d is a descent direction when the matrix is positive
            # definite; near the solution, where the energy's change drowns in round-off, the
            # residual decides); plain decrease of the residual norm otherwise
            slope = 1e-4 * float(res @ d) if not by_residual else 0.0
            noise = 0.0 if by_residual else 1e-12 * abs(merit)
            norm = _merit(res, m)
            alpha = 1.0
            while True:
                trial = dv + alpha * d
                res_t, r_t, merit_t = residual(trial, False)
                norm_t = _merit(res_t, m)
                better = merit_t < merit + alpha * slope or (merit_t <= merit + noise and norm_t < norm)
                if better or alpha < 1.0 / 16:
                    break
                alpha *= 0.5
            if not fresh and (not better or norm_t > self.refresh * norm):
                solve = None  # the reused factorisation no longer contracts well: refresh it
            if better:
                dv, res, r, merit = trial, res_t, r_t, merit_t
            elif fresh:
                raise _NewtonFailure(f"no decrease of the {self.merit} at iteration {it + 1}")
            fresh = False
        if not self.strict and merit < initial:
            self.unconverged += 1
            v1 = v0 + dv.reshape(shape)
            return xb + h * v1, v1, self.max_newton
        raise _NewtonFailure(f"Newton did not converge in {self.max_newton} iterations")

    def _reusable(self, h: float, cons: VertexConstraints):
        """The last direct factorisation if it was made for this step size and constraint set."""
        cached = self._cache
        if cached is None or self.linear_solver != "direct" or cached[0] != h:
            return None
        return cached[2] if np.array_equal(cached[1], cons.projection) else None

    def _factor(self, system: BlockSystem, h: float, cons: VertexConstraints):
        self.factorizations += 1
        if self.linear_solver == "direct":
            try:
                solve = self._direct.factor(system)
            except SingularSystem as exc:
                raise _NewtonFailure(f"singular system ({exc})") from None
            self._cache = (h, cons.projection.copy(), solve)
            return solve
        matrix = system.matrix()
        inv = np.linalg.inv(system.diagonal_blocks())  # block-Jacobi preconditioner
        n = len(inv)
        precondition = spla.LinearOperator(matrix.shape,
                                           lambda y: np.einsum("kij,kj->ki", inv, y.reshape(n, 3)).ravel())

        def solve(rhs):
            sol, info = spla.cg(matrix, rhs, rtol=self.cg_tol, maxiter=2000, M=precondition)
            if info != 0:
                raise _NewtonFailure("CG did not converge")
            return sol

        return solve


class _NewtonFailure(Exception):
    pass


def _merit(res: np.ndarray, mass: np.ndarray) -> float:
    """||S R||^2 in the inverse mass norm."""
    return float(np.sum(res * res / mass))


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
