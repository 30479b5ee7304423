"""Solvers advance a State of a ClothModel: step(state_in, state_out, control, contacts, dt)."""

from efabric.physics.solvers.base import Control, Solver
from efabric.physics.solvers.implicit import BDF2, SCHEMES, BackwardEuler, ImplicitSolver
from efabric.physics.solvers.ode import ODESolver, integrate_ode
from efabric.physics.solvers.static import StaticResult, StaticSolver, solve_static

__all__ = ["BDF2", "SCHEMES", "BackwardEuler", "Control", "ImplicitSolver", "ODESolver", "Solver",
           "StaticResult", "StaticSolver", "integrate_ode", "solve_static"]
