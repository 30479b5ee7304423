"""Per-vertex velocity constraints (Baraff & Witkin 1998 filtering) shared by solvers and collisions.

A vertex's velocity change is filtered by a 3x3 projection S_i and offset by a prescribed
velocity change z_i: free S = I, fixed or prescribed S = 0, sliding on a contact with normal n
S = I - n n^T (the paper's inelastic response: the normal component is removed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class VertexConstraints:
    """projection (n, 3, 3) and prescribed velocity change dv (n, 3) over one step."""

    projection: np.ndarray
    prescribed_dv: np.ndarray

    @classmethod
    def free(cls, n: int) -> VertexConstraints:
        return cls(np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3)))

    def fix(self, vertices: np.ndarray, dv: np.ndarray | None = None) -> None:
        """Remove all freedom of `vertices`; their velocity changes by `dv` (default 0)."""
        self.projection[vertices] = 0.0
        self.prescribed_dv[vertices] = 0.0 if dv is None else dv

    def slide(self, vertices: np.ndarray, normals: np.ndarray) -> None:
        """Remove the velocity change along unit `normals` (one per vertex) of `vertices`."""
        n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
        p = self.projection[vertices]
        self.projection[vertices] = p - np.einsum("kij,kj,kl->kil", p, n, n)

    def filter(self, dv: np.ndarray) -> np.ndarray:
        """S dv for every vertex."""
        return np.einsum("kij,kj->ki", self.projection, dv)
