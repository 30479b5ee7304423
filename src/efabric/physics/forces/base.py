"""The force-term interface shared by all solvers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp


@dataclass
class ForceResult:
    """Forces (n, 3) in N and, when requested, Jacobians d f / d x and d f / d v.

    Jacobians are (3n, 3n) sparse matrices in vertex-major order (x0, y0, z0, x1, ...);
    None means zero.
    """

    forces: np.ndarray
    dfdx: sp.spmatrix | None = None
    dfdv: sp.spmatrix | None = None
    energy: float = 0.0


class ForceTerm(Protocol):
    """A force built once from a ClothModel (precomputing rest quantities), then evaluated."""

    def evaluate(
        self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False
    ) -> ForceResult: ...


def sum_forces(
    terms: list[ForceTerm], x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False
) -> ForceResult:
    """Add up several force terms (forces, Jacobians and energies)."""
    n = len(x)
    total = ForceResult(np.zeros((n, 3)), None, None, 0.0)
    for term in terms:
        r = term.evaluate(x, v, t, jacobian)
        total.forces += r.forces
        total.energy += r.energy
        if r.dfdx is not None:
            total.dfdx = r.dfdx if total.dfdx is None else total.dfdx + r.dfdx
        if r.dfdv is not None:
            total.dfdv = r.dfdv if total.dfdv is None else total.dfdv + r.dfdv
    return total
