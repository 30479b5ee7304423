"""Several collision handlers (body, self-collision) behind the one interface a solver calls."""

from __future__ import annotations

import numpy as np

from efabric.physics.collision.base import CollisionHandler
from efabric.physics.constraints import VertexConstraints


class CollisionSet:
    """Runs handlers in order: all begin_steps, then each end_step on the previous one's result.

    `recheck`: a handler whose end_step runs once more at the end, over the whole step's motion,
    e.g. self-collision after the body's push-out, which can move a layer through another.
    `guard`: a handler whose end_step filters the final motion last (the crossing guard)."""

    def __init__(self, handlers: list[CollisionHandler], recheck: CollisionHandler | None = None,
                 guard: CollisionHandler | None = None):
        self.handlers = list(handlers)
        self.recheck = recheck
        self.guard = guard

    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        for h in self.handlers:
            h.begin_step(x, v, dt, constraints)

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        for h in self.handlers:
            x_end, v_end = h.end_step(x_start, x_end, v_end, dt)
        if self.recheck is not None:
            x_end, v_end = self.recheck.end_step(x_start, x_end, v_end, dt)
        if self.guard is not None:
            x_end, v_end = self.guard.end_step(x_start, x_end, v_end, dt)
        return x_end, v_end
