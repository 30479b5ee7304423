"""Adaptive stiff ODE integration (scipy solve_ivp BDF/LSODA), the analogue of the paper's LSODES
(E-Fabric section 3.1); the first-order system and tolerances are in docs/physics.md."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from efabric.errors import SolverDivergence
from efabric.physics.collision.base import CollisionHandler
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.base import Control, Solver


def integrate_ode(
    model: ClothModel,
    forces: Sequence[ForceTerm],
    state: State,
    t_end: float,
    *,
    method: str = "BDF",
    precision: float = 1e-6,
    max_step: float = np.inf,
    frame_dt: float | None = None,
    on_frame: Callable[[State], None] | None = None,
) -> State:
    """Integrate from state.t to t_end; info holds the counts nfev, njev and nlu.

    on_frame(state) is called every frame_dt from state.t (dense output). Raises
    SolverDivergence naming the time reached when the integrator fails or values turn non-finite.
    """
    if method not in ("BDF", "LSODA"):
        raise ValueError(f"method must be BDF or LSODA, got {method!r}")
    if not precision > 0:
        raise ValueError("precision must be positive")
    terms = list(forces)
    n = model.n_vertices
    n3 = 3 * n
    free = np.repeat(~model.fixed, 3).astype(float)
    inv_mass = free / np.repeat(model.mass, 3)
    size = float(np.ptp(model.uv, axis=0).max(initial=0.0)) or 1.0

    def unpack(t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not np.all(np.isfinite(y)):
            raise SolverDivergence(f"ODE integration ({method}): non-finite state at t = {t:.6g} s")
        return y[:n3].reshape(n, 3), y[n3:].reshape(n, 3)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x, v = unpack(t, y)
        f = sum_forces(terms, x, v, t).forces.ravel()
        if not np.all(np.isfinite(f)):
            raise SolverDivergence(f"ODE integration ({method}): non-finite forces at t = {t:.6g} s")
        return np.concatenate([free * v.ravel(), inv_mass * f])

    def jacobian(t: float, y: np.ndarray) -> sp.csc_matrix:
        x, v = unpack(t, y)
        r = sum_forces(terms, x, v, t, jacobian=True)
        scale = sp.diags(inv_mass)
        k = sp.csr_matrix((n3, n3)) if r.dfdx is None else scale @ r.dfdx
        d = sp.csr_matrix((n3, n3)) if r.dfdv is None else scale @ r.dfdv
        return sp.bmat([[None, sp.diags(free)], [k, d]], format="csc")

    options: dict = {"rtol": precision, "atol": precision * size, "max_step": max_step}
    if method == "BDF":
        options["jac"] = jacobian
    t_eval = None
    if on_frame is not None:
        dt = (t_end - state.t) if frame_dt is None else frame_dt
        t_eval = np.append(np.arange(state.t, t_end, dt), t_end)
    y0 = np.concatenate([state.x.ravel(), state.v.ravel()])
    sol = solve_ivp(rhs, (state.t, t_end), y0, method=method, t_eval=t_eval, **options)
    if sol.status != 0:
        reached = sol.t[-1] if len(sol.t) else state.t
        raise SolverDivergence(f"ODE integration ({method}) failed at t = {reached:.6g} s: {sol.message}")
    if on_frame is not None:
        for k, t in enumerate(sol.t):
            x, v = unpack(t, sol.y[:, k])
            on_frame(State(x.copy(), v.copy(), float(t)))
    y_end = sol.y[:, -1]
    x, v = unpack(t_end, y_end)
    info = dict(state.info, nfev=int(sol.nfev), njev=int(sol.njev), nlu=int(sol.nlu), method=method,
                precision=precision)
    return State(x.copy(), v.copy(), float(t_end), info)


class ODESolver(Solver):
    """Adaptive stiff integration over each step by integrate_ode (method "BDF" or "LSODA"):
    the paper's LSODES analogue. Holds the model's fixed vertices; takes no contact handlers."""

    def __init__(self, model: ClothModel, forces: Sequence[ForceTerm], *, method: str = "BDF",
                 precision: float = 1e-6, max_step: float = np.inf):
        if method not in ("BDF", "LSODA"):
            raise ValueError(f"method must be BDF or LSODA, got {method!r}")
        super().__init__(model, forces)
        self.method, self.precision, self.max_step = method, precision, max_step

    def step(self, state_in: State, state_out: State, control: Control | None,
             contacts: CollisionHandler | None, dt: float) -> None:
        if contacts is not None or (control is not None and control.constraints is not None):
            raise ValueError("the ODE solvers hold only the model's fixed vertices and take no contacts; "
                             "use BackwardEuler or BDF2")
        end = integrate_ode(self.model, self.forces, state_in, state_in.t + dt, method=self.method,
                            precision=self.precision, max_step=self.max_step)
        state_out.x, state_out.v, state_out.t, state_out.info = end.x, end.v, end.t, end.info
        state_out.previous = None
