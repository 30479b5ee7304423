"""The one solver interface (after NVIDIA Newton): step(state_in, state_out, control, contacts, dt)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceTerm
from efabric.physics.model import ClothModel, State


@dataclass
class Control:
    """What drives a step from outside the state: vertex constraints (None: the model's fixed
    vertices held where they are)."""

    constraints: VertexConstraints | None = None

    def constraints_for(self, model: ClothModel) -> VertexConstraints:
        """A private copy of the constraints to use for one step."""
        if self.constraints is None:
            c = VertexConstraints.free(model.n_vertices)
            c.fix(np.flatnonzero(model.fixed))
            return c
        return VertexConstraints(self.constraints.projection.copy(), self.constraints.prescribed_dv.copy())


class Solver(ABC):
    """Advances a State of `model` under `forces`.

    `jacobian` says which force Jacobians the solver needs: "definite" (projected, positive
    semi-definite stiffness, for robust implicit steps) or "exact" (static Newton, ODE Jacobians);
    physics.forces.cloth.cloth_forces builds the force set that way."""

    jacobian = "exact"

    def __init__(self, model: ClothModel, forces: Sequence[ForceTerm]):
        self.model = model
        self.forces = list(forces)

    @abstractmethod
    def step(self, state_in: State, state_out: State, control: Control | None,
             contacts: CollisionHandler | None, dt: float) -> None:
        """Advance state_in by dt into state_out (its arrays, time, info and history are replaced)."""

    def advance(self, state: State, dt: float, control: Control | None = None,
                contacts: CollisionHandler | None = None) -> State:
        """step() into a new State, which is returned."""
        out = State(state.x, state.v, state.t)
        self.step(state, out, control, contacts, dt)
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.model.n_vertices} vertices, {len(self.forces)} force terms)"
