"""Adaptive stiff ODE integration, the analogue of the paper's LSODES (E-Fabric section 3.1).

The first-order system y = (x, v): dx/dt = v, dv/dt = f(x, v, t)/m, integrated by
scipy.integrate.solve_ivp. BDF gets the analytic sparse Jacobian [[0, I], [K/m, D/m]]
(K = df/dx, D = df/dv). LSODA (Adams/BDF switching) forms its own dense finite-difference
Jacobian when it turns stiff (SciPy's LSODA takes no sparsity), so it suits small meshes only.
Fixed vertices have zero derivatives.

precision -> tolerances: rtol = precision, atol = precision * size, with size the rest
diameter of the cloth in metres (for positions) and in metres per second (for velocities).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from efabric.errors import SolverDivergence
from efabric.physics.forces.base import ForceTerm, sum_forces
from efabric.physics.model import ClothModel, State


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
