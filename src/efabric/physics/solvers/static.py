"""Static equilibrium sum f(x) = 0: Newton with sparse direct solves, line search, load ramp.

Constrained directions (VertexConstraints projections S_i, or a fixed mask) keep their x0
values: the Newton system is (S K S + (I - S) + mu S) dx = S f with K = -df/dx. Full Newton
steps are taken while the merit (total energy, or ||S f|| for non-conservative loads) improves
within a few steps (a watchdog, which copes with stiff membranes under large rotations);
otherwise the solver returns to the best point and takes a monotone step with backtracking and,
where needed, a Levenberg shift mu > 0 (indefinite or singular tangent: buckling, compression,
a flat sheet's out-of-plane direction).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from efabric.errors import SolverDivergence
from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.forces.loads import ScaledForce
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.base import Control, Solver
from efabric.physics.solvers.linear import DirectSolver, SingularSystem, filtered_system


@dataclass
class StaticResult:
    """Equilibrium positions (n, 3) m, Newton iterations, final residual (N, max-norm), history.

    history: one (load step, iteration, residual N) tuple per Newton iteration.
    """

    x: np.ndarray
    iterations: int
    residual: float
    converged: bool
    history: list[tuple[int, int, float]] = field(default_factory=list)


def constraint_blocks(model: ClothModel, constraints) -> np.ndarray:
    """Per-vertex projections S_i (n, 3, 3) from VertexConstraints, a fixed mask, or None (model.fixed)."""
    if isinstance(constraints, VertexConstraints):
        return np.asarray(constraints.projection, dtype=float)
    mask = model.fixed if constraints is None else np.asarray(constraints, dtype=bool)
    return np.where(mask[:, None, None], 0.0, np.eye(3))


class _Tangent:
    """The Newton matrix S K S + (I - S) + mu S (K = -df/dx) at one point, factorised per shift mu
    by Cholesky where it is positive definite, else by LU (linear.DirectSolver)."""

    def __init__(self, dfdx, projection: np.ndarray, solver: DirectSolver):
        self.dfdx, self.projection, self.solver = dfdx, projection, solver
        self.n3 = 3 * len(projection)
        diag = np.zeros(self.n3) if dfdx is None else np.abs(dfdx.diagonal())
        self.shift_scale = 1e-8 * max(float(diag.max(initial=0.0)), 1e-300)

    def solve(self, rhs: np.ndarray, mu: float) -> np.ndarray | None:
        """dx of the shifted system; None when singular or non-finite."""
        system = filtered_system(np.full(self.n3, mu), None, self.dfdx, 1.0, self.projection)
        try:
            dx = self.solver.factor(system)(rhs)
        except SingularSystem:
            return None
        return dx if np.all(np.isfinite(dx)) else None


def solve_static(
    model: ClothModel,
    forces: Sequence[ForceTerm],
    x0: np.ndarray,
    *,
    loads: Sequence[ForceTerm] = (),
    constraints: VertexConstraints | np.ndarray | None = None,
    load_steps: int = 1,
    tol: float = 1e-8,
    atol: float = 0.0,
    max_iter: int = 50,
    merit: str = "energy",
) -> StaticResult:
    """Equilibrium of internal `forces` plus external `loads` ramped over `load_steps` steps.

    Converged when max|S f| <= max(atol, tol * reference), the reference being the larger of the
    full external load and the residual at x0 on the free directions (N). Raises
    SolverDivergence naming the load step and iteration on non-finite values or a failed search.
    """
    if merit not in ("energy", "residual"):
        raise ValueError(f"merit must be 'energy' or 'residual', got {merit!r}")
    if load_steps < 1 or max_iter < 0:
        raise ValueError("load_steps must be at least 1 and max_iter not negative")
    x = np.array(x0, dtype=float)
    if x.shape != (model.n_vertices, 3):
        raise ValueError(f"x0 must have shape ({model.n_vertices}, 3), got {x.shape}")
    blocks = constraint_blocks(model, constraints)
    n = model.n_vertices
    s = sp.bsr_matrix((blocks, np.arange(n), np.arange(n + 1)), shape=(3 * n, 3 * n)).tocsr()
    solver = DirectSolver(sticky=False)
    ramp = [ScaledForce(term, 0.0) for term in loads]
    terms = list(forces) + ramp
    v = np.zeros_like(x)

    def residual(pos: np.ndarray, jacobian: bool = False):
        r = sum_forces(terms, pos, v, 0.0, jacobian)
        return s @ r.forces.ravel(), r.dfdx, r.energy

    for term in ramp:
        term.factor = 1.0
    full_load = np.abs(residual(x)[0]).max(initial=0.0)
    for term in ramp:
        term.factor = 0.0
    ref = max(full_load, np.abs(residual(x)[0]).max(initial=0.0))
    target = max(atol, tol * ref)
    extent = float(np.ptp(x, axis=0).max(initial=0.0)) or 1.0
    history: list[tuple[int, int, float]] = []
    iterations = 0
    res_norm = 0.0
    converged = False
    for step in range(1, load_steps + 1):
        for term in ramp:
            term.factor = step / load_steps
        converged = False
        best = None
        budget = _WATCHDOG
        for it in range(max_iter + 1):
            r, dfdx, energy = residual(x, jacobian=True)
            res_norm = float(np.abs(r).max(initial=0.0))
            if not (np.isfinite(res_norm) and np.isfinite(energy)):
                raise SolverDivergence(f"non-finite forces at load step {step}, iteration {it}")
            history.append((step, it, res_norm))
            if res_norm <= target:
                converged = True
                break
            if it == max_iter:
                break
            value = energy if merit == "energy" else float(np.linalg.norm(r))
            if best is None or value < best[0]:
                best, budget = (value, x, r, dfdx, energy), _WATCHDOG
            elif budget == 0:  # full steps stopped paying off: back to the best point
                _, x, r, dfdx, energy = best
                budget = -1
            k = _Tangent(dfdx, blocks, solver)
            if budget > 0:
                dx = _descent_direction(k, r)
                if dx is not None and np.abs(dx).max() <= 1e-14 * extent:
                    converged = True  # the remaining residual is round-off
                    break
                trial = None if dx is None else x + dx.reshape(x.shape)
                if trial is not None and np.all(np.isfinite(residual(trial)[0])):
                    x, budget = trial, budget - 1
                    iterations += 1
                    continue
            x = _newton_update(x, r, k, energy, residual, merit, step, it)
            budget = _WATCHDOG
            best = None
            iterations += 1
    return StaticResult(x, iterations, res_norm, converged, history)


_WATCHDOG = 6  # full Newton steps allowed without improving the merit (non-monotone search)


def _descent_direction(k: _Tangent, r: np.ndarray, mu: float = 0.0) -> np.ndarray | None:
    """The (shifted) Newton direction, shifting until it descends (dx . f > 0); None if none."""
    for _attempt in range(16):
        dx = k.solve(r, mu)
        if dx is not None and float(dx @ r) > 0.0:
            return dx
        mu = k.shift_scale if mu == 0.0 else 10.0 * mu
    return None


def _newton_update(x, r, k: _Tangent, energy, residual, merit, step, it) -> np.ndarray:
    """One monotone damped Newton step: Levenberg shift and backtracking on the merit.

    merit "energy": Armijo decrease of the total energy (f = -grad E on the free directions);
    merit "residual": decrease of ||S f||_2 (for non-conservative loads such as wind).
    """
    r2 = float(np.linalg.norm(r))
    mu = 0.0
    for _attempt in range(8):
        dx = _descent_direction(k, r, mu)
        if dx is None:
            break
        slope = float(dx @ r)
        alpha = 1.0
        for _ in range(30):
            trial = x + alpha * dx.reshape(x.shape)
            rt, _, et = residual(trial)
            if np.all(np.isfinite(rt)) and np.isfinite(et):
                if merit == "energy" and et <= energy - 1e-4 * alpha * slope:
                    return trial
                if merit == "residual" and np.linalg.norm(rt) < (1.0 - 1e-4 * alpha) * r2:
                    return trial
            alpha *= 0.5
        mu = 10.0 * max(mu, k.shift_scale)
    raise SolverDivergence(f"no descent step at load step {step}, iteration {it} (|f| = {r2:.3g} N)")


class StaticSolver(Solver):
    """Static equilibrium as a step: state_out is the equilibrium nearest state_in (solve_static),
    at rest, dt later. info holds iterations, residual (N) and converged."""

    def __init__(self, model: ClothModel, forces: Sequence[ForceTerm], *, loads: Sequence[ForceTerm] = (),
                 **options):
        super().__init__(model, forces)
        self.loads, self.options = list(loads), options

    def step(self, state_in: State, state_out: State, control: Control | None,
             contacts: CollisionHandler | None, dt: float) -> None:
        if contacts is not None:
            raise ValueError("the static solver takes no contact handlers")
        cons = None if control is None else control.constraints
        res = solve_static(self.model, self.forces, state_in.x, loads=self.loads, constraints=cons,
                           **self.options)
        state_out.x, state_out.v, state_out.t = res.x, np.zeros_like(res.x), state_in.t + dt
        state_out.previous = None
        state_out.info = dict(state_in.info, iterations=res.iterations, residual=res.residual,
                              converged=res.converged)
