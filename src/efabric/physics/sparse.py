"""Fast assembly of per-element Jacobian blocks into one (3n, 3n) CSR matrix.

The sparsity pattern is computed once from the element-vertex lists (unique vertex pairs, each a
3x3 block); each later assembly is a single bincount of the block values into the CSR data array.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class BlockPattern:
    """CSR pattern for elements that each couple k vertices (blocks (m, 3k, 3k), vertex-major)."""

    def __init__(self, elements: np.ndarray, n_vertices: int):
        elements = np.asarray(elements, dtype=np.int64)
        m, k = elements.shape
        rows_v = np.repeat(elements, k, axis=1).ravel()
        cols_v = np.tile(elements, (1, k)).ravel()
        unique, pair = np.unique(rows_v * n_vertices + cols_v, return_inverse=True)
        vi, vj = unique // n_vertices, unique % n_vertices
        degree = np.bincount(vi, minlength=n_vertices)
        start = np.concatenate([[0], np.cumsum(degree)])
        rank = np.arange(len(unique)) - start[vi]
        # CSR row 3i + r holds, for each neighbour j of i in order, the columns 3j, 3j+1, 3j+2.
        r = np.arange(3)[:, None]
        c = np.arange(3)[None, :]
        pos = (9 * start[vi] + 3 * rank)[:, None, None] + 3 * degree[vi][:, None, None] * r + c
        # scalar entry (a*3 + r, b*3 + c) of an element block belongs to vertex pair (a, b)
        within = (3 * np.arange(3)[:, None, None] + np.arange(3)).reshape(3, 1, 3)
        pair = pair.reshape(m, k, 1, k, 1)
        self.slots = pos.reshape(-1)[9 * pair + within].reshape(m, 3 * k, 3 * k)
        self._slot = self.slots.reshape(-1)
        self._indices = np.empty(9 * len(unique), dtype=np.int32)
        self._indices[pos] = 3 * vj[:, None, None] + c  # entry (r, c) of pair (i, j): column 3j + c
        counts = np.repeat(3 * degree, 3)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.shape = (3 * n_vertices, 3 * n_vertices)

    @property
    def nnz(self) -> int:
        return len(self._indices)

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """The CSR matrix with this pattern and data (nnz,), e.g. accumulated through `slots`."""
        return sp.csr_matrix((data, self._indices, self._indptr), shape=self.shape)

    def assemble(self, blocks: np.ndarray) -> sp.csr_matrix:
        """Sum blocks (m, 3k, 3k) into a CSR matrix with the precomputed pattern."""
        return self.matrix(np.bincount(self._slot, weights=blocks.ravel(), minlength=self.nnz))
