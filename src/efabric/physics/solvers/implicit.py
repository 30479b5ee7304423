"""Implicit steps by Newton iterations on the velocity change (Baraff & Witkin 1998): backward
Euler and variable-step BDF2 (Hairer & Wanner II, III.5); docs/physics.md gives the residual."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse.linalg as spla

from efabric.errors import SolverDivergence
from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.base import Control, Solver
from efabric.physics.solvers.linear import BlockSystem, DirectSolver, SingularSystem, filtered_system

MAX_BDF2_RATIO = 2.0  # variable-step BDF2 is zero-stable below 1 + sqrt(2); larger jumps restart


class ImplicitSolver(Solver):
    """Newton on the velocity change of an implicit step; the scheme (BackwardEuler, BDF2) sets
    the step's base point. A step Newton cannot solve is halved, at most max_halvings times.

    newton_tol: mass-weighted RMS of the velocity residual M^-1 S R at which Newton stops, m/s.
    linear_solver: "direct" (Cholesky where positive definite, SuperLU otherwise; the factorisation
    is reused across iterations and steps of one dt and constraint set, and refreshed when an
    iteration leaves more than `refresh` times the squared residual) or "cg" (block-Jacobi CG).
    strict=False accepts a step whose merit fell without reaching newton_tol (info["unconverged"]).
    merit: what the line search decreases, "residual" (any forces) or "energy" (conservative
    forces that report their energy; steadier on buckling membranes).
    `lagged` terms enter the residual but not the Newton matrix (weak, wide-stencil terms).
    """

    jacobian = "definite"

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
        merit: str = "residual",
    ):
        if linear_solver not in ("direct", "cg"):
            raise ValueError(f"unknown linear solver {linear_solver!r}")
        if merit not in ("residual", "energy"):
            raise ValueError(f"unknown merit {merit!r}")
        super().__init__(model, forces)
        self.merit = merit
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

    keeps_history = False  # whether state_out carries the step's start for a multistep scheme

    def step(self, state_in: State, state_out: State, control: Control | None,
             contacts: CollisionHandler | None, dt: float) -> None:
        """Advance by dt; info["newton"] holds the Newton iterations, info["substeps"] the (halved)
        sub-steps; contacts add their constraints before and correct the motion after the step."""
        cons = (control or Control()).constraints_for(self.model)
        if contacts is not None:
            contacts.begin_step(state_in.x, state_in.v, dt, cons)
        self.steps += 1
        x, v, iters, subs, prev = self._advance(state_in.x, state_in.v, state_in.t, dt, cons, 0,
                                                state_in.previous)
        if contacts is not None:
            x, v = contacts.end_step(state_in.x, x, v, dt)
        state_out.x, state_out.v, state_out.t = x, v, state_in.t + dt
        state_out.previous = prev if self.keeps_history else None
        state_out.info = dict(state_in.info, newton=iters, substeps=subs, step=self.steps,
                              factorizations=self.factorizations, unconverged=self.unconverged)

    def _base(self, x0, v0, h, cons, prev):
        """The step's base point (xb, vb, b) of the residual; prev: (x, v, h) of the last step."""
        return x0, v0, h

    def _advance(self, x0, v0, t0, h, cons, depth, prev):
        """One step, or two half steps (recursively) when Newton fails; also returns the start of
        the last sub-step and its length, the next step's BDF2 history."""
        base = self._base(x0, v0, h, cons, prev)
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


class BackwardEuler(ImplicitSolver):
    """Backward Euler: first order, L-stable, strongly dissipative at large steps."""


class BDF2(ImplicitSolver):
    """Variable-step BDF2: second order and L-stable, far less dissipative than backward Euler.

    Its history is the state's `previous`; a state without one (the first step, a merge, a step
    more than MAX_BDF2_RATIO times the last) starts with a backward Euler step."""

    keeps_history = True

    def _base(self, x0, v0, h, cons, prev):
        if prev is None or h > MAX_BDF2_RATIO * prev[2]:
            return x0, v0, h
        w = h / prev[2]
        c0, c1 = (1 + w) ** 2 / (1 + 2 * w), w * w / (1 + 2 * w)
        b = h * (1 + w) / (1 + 2 * w)
        xb = c0 * x0 - c1 * prev[0]
        # held directions (fixed, prescribed, contact normals) move by backward Euler,
        # x1 = x0 + h v1 with their known v1, as the constraints were set up for
        held = x0 + (h - b) * (v0 + cons.prescribed_dv) - xb
        return xb + held - cons.filter(held), c0 * v0 - c1 * prev[1], b


SCHEMES = {"euler": BackwardEuler, "bdf2": BDF2}


class _NewtonFailure(Exception):
    pass


def _merit(res: np.ndarray, mass: np.ndarray) -> float:
    """||S R||^2 in the inverse mass norm."""
    return float(np.sum(res * res / mass))
