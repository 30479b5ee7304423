"""Seams (paper section 3.3): springs pull seam pairs together; close pairs merge into one particle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from efabric.physics.forces.base import ForceResult
from efabric.physics.model import ClothModel


class SeamSprings:
    """Seam springs between pairs: f_a = -k d for gaps |d| <= reach, a constant pull k*reach beyond.

    d = x_a - x_b; k in N/m per pair, reach in m (the pull saturates so that far-apart pieces
    are drawn together gently), c in N*s/m per pair for the dashpot c (v_a - v_b).
    """

    def __init__(self, n_vertices: int, pairs: np.ndarray, stiffness: float, damping: float = 0.0,
                 reach: float = np.inf):
        self.pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self.k = float(stiffness)
        self.c = float(damping)
        self.reach = float(reach)
        self.n = n_vertices
        self._laplacian = _pair_laplacian(n_vertices, self.pairs)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        f = np.zeros((self.n, 3))
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        d = x[a] - x[b]
        gap = np.linalg.norm(d, axis=1)
        far = gap > self.reach
        scale = np.where(far, self.reach / np.maximum(gap, 1e-300), 1.0)
        pull = self.k * scale[:, None] * d + self.c * (v[a] - v[b])
        np.add.at(f, a, -pull)
        np.add.at(f, b, pull)
        stretched = self.k * self.reach * (gap - 0.5 * self.reach)
        energy = float(np.sum(np.where(far, stretched, 0.5 * self.k * gap**2)))
        if not jacobian:
            return ForceResult(f, energy=energy)
        dfdv = -self.c * self._laplacian if self.c else None
        if not far.any():
            return ForceResult(f, -self.k * self._laplacian, dfdv, energy)
        # per pair block B = k * scale * (I - far * u u^T); df_a/dx_a = -B, df_a/dx_b = +B
        u = d / np.maximum(gap, 1e-300)[:, None]
        blocks = self.k * scale[:, None, None] * (
            np.eye(3)[None] - far[:, None, None] * np.einsum("ki,kj->kij", u, u))
        ia = 3 * a[:, None] + np.arange(3)
        ib = 3 * b[:, None] + np.arange(3)
        rows, cols, vals = [], [], []
        for r_idx, c_idx, sign in ((ia, ia, -1.0), (ib, ib, -1.0), (ia, ib, 1.0), (ib, ia, 1.0)):
            rows.append(np.repeat(r_idx, 3, axis=1).ravel())
            cols.append(np.tile(c_idx, (1, 3)).ravel())
            vals.append(sign * blocks.reshape(len(a), 9).ravel())
        dfdx = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * self.n, 3 * self.n))
        return ForceResult(f, dfdx, dfdv, energy)


def _pair_laplacian(n: int, pairs: np.ndarray) -> sp.csr_matrix:
    """The (3n, 3n) graph Laplacian of the pairs, vertex-major."""
    a, b = pairs[:, 0], pairs[:, 1]
    rows, cols, vals = [], [], []
    for k in range(3):
        ia, ib = 3 * a + k, 3 * b + k
        rows += [ia, ib, ia, ib]
        cols += [ia, ib, ib, ia]
        vals += [np.ones(len(a)), np.ones(len(a)), -np.ones(len(a)), -np.ones(len(a))]
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n)
    )


def seam_gaps(x: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Distance between the two particles of each seam pair, m."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)


@dataclass(frozen=True)
class MergeResult:
    """A model after merging: `survivor[i]` is the new index of original vertex i."""

    model: ClothModel
    x: np.ndarray
    v: np.ndarray
    survivor: np.ndarray
    remaining_pairs: np.ndarray


def merge_pairs(
    model: ClothModel, x: np.ndarray, v: np.ndarray, pairs: np.ndarray, mask: np.ndarray
) -> MergeResult:
    """Merge the seam pairs selected by `mask` (ClothModel.merge_vertices: mass-weighted midpoints,
    topology rebuilt so the seam bends like cloth); pairs not merged are returned renumbered."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    n = model.n_vertices
    joined = pairs[mask]
    graph = sp.coo_matrix((np.ones(len(joined)), (joined[:, 0], joined[:, 1])), shape=(n, n))
    _, survivor = connected_components(graph, directed=False)
    new_model, new_x, new_v = model.merge_vertices(survivor, x, v)
    rest = survivor[pairs[~mask]]
    rest = rest[rest[:, 0] != rest[:, 1]]
    return MergeResult(new_model, new_x, new_v, survivor, rest)
