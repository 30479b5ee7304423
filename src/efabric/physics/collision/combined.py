"""Several collision handlers (body, self-collision) behind the one interface a solver calls."""

from __future__ import annotations

import numpy as np

from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints


class CollisionSet:
    """Runs handlers in order: all begin_steps, then each end_step on the previous one's result."""

    def __init__(self, handlers: list[CollisionHandler]):
        self.handlers = list(handlers)

    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        for h in self.handlers:
            h.begin_step(x, v, dt, constraints)

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        for h in self.handlers:
            x_end, v_end = h.end_step(x_start, x_end, v_end, dt)
        return x_end, v_end
