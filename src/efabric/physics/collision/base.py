"""The interface between solvers and the collision layer."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from efabric.physics.constraints import VertexConstraints


class CollisionHandler(Protocol):
    """What a solver calls around each step; detection and response live behind it."""

    def begin_step(
        self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints
    ) -> None:
        """Find proximity contacts at the start of a step and add their constraints in place."""

    def end_step(
        self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Check the motion x_start -> x_end continuously; return corrected positions, velocities."""
