"""Fast assembly of per-element Jacobian blocks into one (3n, 3n) CSR matrix.

The sparsity pattern is computed once from the element-vertex lists; each later assembly is a
single bincount of the block values into the CSR data array.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class BlockPattern:
    """CSR pattern for elements that each couple k vertices (blocks (m, 3k, 3k), vertex-major)."""

    def __init__(self, elements: np.ndarray, n_vertices: int):
        elements = np.asarray(elements, dtype=np.int64)
        m, k = elements.shape
        dofs = (3 * elements[:, :, None] + np.arange(3)).reshape(m, 3 * k)
        rows = np.repeat(dofs, 3 * k, axis=1).ravel()
        cols = np.tile(dofs, (1, 3 * k)).ravel()
        size = 3 * n_vertices
        key = rows * size + cols
        unique, self._slot = np.unique(key, return_inverse=True)
        self._indices = (unique % size).astype(np.int32)
        counts = np.bincount(unique // size, minlength=size)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.shape = (size, size)

    def assemble(self, blocks: np.ndarray) -> sp.csr_matrix:
        """Sum blocks (m, 3k, 3k) into a CSR matrix with the precomputed pattern."""
        data = np.bincount(self._slot, weights=blocks.ravel(), minlength=len(self._indices))
        return sp.csr_matrix((data, self._indices, self._indptr), shape=self.shape)
