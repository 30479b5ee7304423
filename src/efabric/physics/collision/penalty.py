"""The contact penalty shared by the two-way body terms: a point of a cloth element (weights w on
its k vertices) kept at height h over a plane with normal n, f = k_p (h - g) w_i n while g < h,
its pairs found at the start of each step and held over it (FrozenPlanePenalty)."""

from __future__ import annotations

import copy

import numpy as np

from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.sparse import BlockPattern


def plane_penalty(x: np.ndarray, elements: np.ndarray, chosen: np.ndarray, w: np.ndarray, n: np.ndarray,
                  base: np.ndarray, thickness: float, stiffness: float, pattern: BlockPattern,
                  jacobian: bool) -> ForceResult:
    """Forces (n_vertices, 3) N of the pairs (element `chosen[p]`, weights w[p], normal n[p], the
    plane's offset base[p] = q . n), energy 1/2 k_p (h - g)^2 with g = w . x n - base, and with
    `jacobian` dfdx = -k_p w_i w_j n n^T in `pattern` (the elements' block pattern)."""
    idx = elements[chosen]
    g = np.einsum("ik,ikj,ij->i", w, x[idx], n) - base
    active = g < thickness
    mag = stiffness * (thickness - g) * active
    push = (w[:, :, None] * (mag[:, None] * n)[:, None, :]).reshape(-1, 3)
    forces = np.column_stack([np.bincount(idx.ravel(), weights=push[:, d], minlength=len(x))
                              for d in range(3)])
    energy = float(0.5 * stiffness * np.sum(active * (thickness - g) ** 2))
    if not jacobian or not active.any():
        return ForceResult(forces, None, None, energy)
    on = np.flatnonzero(active)
    wa, na = w[on], n[on]
    size = 3 * elements.shape[1]
    blocks = -stiffness * np.einsum("pa,pb,pr,pc->parbc", wa, wa, na, na).reshape(len(on), size, size)
    data = np.bincount(pattern.slots[chosen[on]].ravel(), weights=blocks.ravel(), minlength=pattern.nnz)
    return ForceResult(forces, pattern.matrix(data), None, energy)


class FrozenPlanePenalty:
    """ForceTerm and CollisionHandler over cloth `elements` (triangles or edges): `_find(x)` gives
    the pairs (element, weights, normal, plane offset) at the start of each step, held over it so
    the force is smooth in x for Newton; k_p defaults to the SelfCollider's, 1000 mean vertex
    weights per thickness."""

    def __init__(self, elements: np.ndarray, mass: np.ndarray, thickness: float, stiffness: float | None):
        self.thickness = float(thickness)
        self.given_stiffness = stiffness
        self._set_cloth(elements, mass)

    def _set_cloth(self, elements: np.ndarray, mass: np.ndarray) -> None:
        self.elements = np.ascontiguousarray(elements, dtype=np.int64)
        self.n = len(mass)
        mean = float(np.mean(mass))
        given = self.given_stiffness
        self.stiffness = 1000.0 * mean * 9.81 / self.thickness if given is None else float(given)
        self._pattern = BlockPattern(self.elements, self.n)  # a pair couples its element's vertices
        self._pairs = None
        self.stats = {"pairs": 0}

    @staticmethod
    def cloth_elements(triangles: np.ndarray) -> np.ndarray:
        """The elements of a cloth with these triangles that the term acts on."""
        return triangles

    def for_cloth(self, triangles: np.ndarray, mass: np.ndarray) -> FrozenPlanePenalty:
        """The same term for another cloth (a model rebuilt after a merge), sharing everything
        built from the still body (normals, ridges, hashes: a tenth of a second per rebuild on
        the default avatar)."""
        new = copy.copy(self)
        new._set_cloth(self.cloth_elements(triangles), mass)
        return new

    def _find(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        self._pairs = self._find(x)
        self.stats["pairs"] = len(self._pairs[0])

    def end_step(self, x_start, x_end, v_end, dt):
        return x_end, v_end

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        """Penalty forces (n, 3) N with energy 1/2 k_p (h - g)^2 and dfdx = -k_p w_i w_j n n^T."""
        if self._pairs is None:
            self._pairs = self._find(x)
        chosen, w, n, base = self._pairs
        return plane_penalty(x, self.elements, chosen, w, n, base, self.thickness, self.stiffness,
                             self._pattern, jacobian)
