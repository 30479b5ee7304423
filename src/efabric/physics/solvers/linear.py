"""Newton matrices of the implicit solver in 3x3 vertex blocks, and their direct factorisation.

The filtered system S (M - b df/dv - b^2 df/dx) S + I - S (Baraff & Witkin 1998) is assembled
straight into block rows (BSR) from the force Jacobians and the per-vertex projections S. When it
is symmetric it is factorised by CHOLMOD's supernodal Cholesky (SuiteSparse, through cvxopt), whose
symbolic analysis (fill-reducing ordering, elimination tree, supernodes) is kept while the block
pattern stays the same; a non-symmetric system (wind) or one that is not positive definite (exact,
unprojected Jacobians under compression) goes to SuperLU.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cvxopt
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from cvxopt import cholmod
from numba import njit

SYMMETRY_TOL = 1e-9  # asymmetry (relative to the diagonal) still called symmetric


class SingularSystem(Exception):
    """The factorisation found a zero pivot."""


@dataclass
class BlockSystem:
    """A (3n, 3n) matrix as sorted block rows: block k = rows 3I.., columns 3 indices[k].., of
    the rows I with indptr[I] <= k < indptr[I + 1]; every diagonal block is stored."""

    indptr: np.ndarray
    indices: np.ndarray
    blocks: np.ndarray  # (nb, 3, 3)
    symmetric: bool

    @property
    def shape(self) -> tuple[int, int]:
        n = 3 * (len(self.indptr) - 1)
        return n, n

    def matrix(self) -> sp.bsr_matrix:
        return sp.bsr_matrix((self.blocks, self.indices, self.indptr), shape=self.shape)

    def diagonal_blocks(self) -> np.ndarray:
        """(n, 3, 3) diagonal blocks."""
        return self.blocks[_diagonal_slots(self.indptr, self.indices)]


def filtered_system(mass: np.ndarray, dfdv: sp.spmatrix | None, dfdx: sp.spmatrix | None, b: float,
                    projection: np.ndarray) -> BlockSystem:
    """S (M - b dfdv - b^2 dfdx) S + I - S for lumped masses (3n,), Jacobians (3n, 3n) or None and
    per-vertex projections S (n, 3, 3)."""
    n = len(projection)
    jac = [_csr(m, 3 * n) for m in (dfdv, dfdx)]
    indptr, indices, blocks = _assemble(mass, *jac[0], -b, *jac[1], -b * b)
    symmetric = _filter(indptr, indices, blocks, np.ascontiguousarray(projection, dtype=float), SYMMETRY_TOL)
    return BlockSystem(indptr, indices, blocks, bool(symmetric))


def _csr(m: sp.spmatrix | None, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if m is None:
        return np.zeros(size + 1, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0)
    m = m.tocsr()
    return m.indptr, m.indices, m.data.astype(float, copy=False)


class DirectSolver:
    """Factorises BlockSystems: Cholesky (symbolic analysis kept per block pattern) when symmetric
    positive definite, SuperLU otherwise. sticky: once a system was not positive definite, SuperLU
    only (a dynamic solver's forces keep their kind of Jacobian; a static solver's tangent changes
    definiteness along its path). Only the latest factorisation may be used."""

    def __init__(self, sticky: bool = True) -> None:
        self.sticky = sticky
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._matrix = None  # cvxopt spmatrix with that pattern (lower triangle)
        self._symbolic = None
        self.definite = True
        self.cholesky = 0  # factorisations by each method
        self.lu = 0

    def factor(self, system: BlockSystem) -> Callable[[np.ndarray], np.ndarray]:
        """A solve(rhs) -> x for the system; SingularSystem if no factorisation exists."""
        if system.symmetric and self.definite:
            solve = self._cholesky(system)
            if solve is not None:
                return solve
            self.definite = not self.sticky
        return self._lu(system)

    def _cholesky(self, system: BlockSystem):
        values, rows, cols = _lower(system.indptr, system.indices, system.blocks)
        same = self._pattern is not None and np.array_equal(self._pattern[0], system.indptr) \
            and np.array_equal(self._pattern[1], system.indices)
        n = system.shape[0]
        if same:
            self._matrix.V = cvxopt.matrix(values)
        else:
            self._matrix = cvxopt.spmatrix(cvxopt.matrix(values), cvxopt.matrix(rows), cvxopt.matrix(cols),
                                           (n, n))
            self._symbolic = cholmod.symbolic(self._matrix, uplo="L")
            self._pattern = (system.indptr.copy(), system.indices.copy())
        try:
            cholmod.numeric(self._matrix, self._symbolic)
        except ArithmeticError:
            self._pattern = None  # the analysis object is left half factorised
            return None
        self.cholesky += 1
        factor = self._symbolic

        def solve(rhs: np.ndarray) -> np.ndarray:
            x = cvxopt.matrix(np.asarray(rhs, dtype=float))
            cholmod.solve(factor, x)
            return np.asarray(x).ravel()

        return solve

    def _lu(self, system: BlockSystem):
        try:
            # symmetric mode with diagonal pivots keeps the minimum-degree ordering's sparsity
            # (5-20x less fill and time than partial pivoting on these systems)
            lu = spla.splu(system.matrix().tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise SingularSystem(str(exc)) from None
        self.lu += 1
        return lu.solve


@njit(cache=True)
def _assemble(mass, pv, iv, dv, sv, px, ix, dx, sx):
    """Block rows of diag(mass) + sv * V + sx * X for CSR matrices V, X (3n, 3n): the union of their
    3x3 block patterns and the diagonal, sorted, with the scalar entries summed in."""
    n = len(mass) // 3
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(len(iv) + len(ix) + n, dtype=np.int64)
    mark = np.full(n, -1, dtype=np.int64)
    nb = 0
    for i in range(n):
        mark[i] = i
        indices[nb] = i
        nb += 1
        nb = _mark_row(pv, iv, i, mark, indices, nb)
        nb = _mark_row(px, ix, i, mark, indices, nb)
        indices[indptr[i]:nb].sort()  # in place: np.sort of the slice would allocate a copy
        indptr[i + 1] = nb
    blocks = np.zeros((nb, 3, 3))
    slot = mark  # reused: slot[j] = block of (i, j) while row i is summed
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            slot[indices[k]] = k
        for a in range(3):
            blocks[slot[i], a, a] += mass[3 * i + a]
        _add_row(pv, iv, dv, sv, i, slot, blocks)
        _add_row(px, ix, dx, sx, i, slot, blocks)
    return indptr, indices[:nb].copy(), blocks


@njit(cache=True)
def _mark_row(ptr, idx, i, mark, indices, nb):
    """Append to indices the block columns of block row i not yet marked for it."""
    for r in range(3 * i, 3 * i + 3):
        for k in range(ptr[r], ptr[r + 1]):
            j = idx[k] // 3
            if mark[j] != i:
                mark[j] = i
                indices[nb] = j
                nb += 1
    return nb


@njit(cache=True)
def _add_row(ptr, idx, data, scale, i, slot, blocks):
    for a in range(3):
        r = 3 * i + a
        for k in range(ptr[r], ptr[r + 1]):
            c = idx[k]
            blocks[slot[c // 3], a, c % 3] += scale * data[k]


@njit(cache=True)
def _filter(indptr, indices, blocks, proj, tol):
    """In place: block (I, J) <- S_I A_IJ S_J, diagonal + I - S_I; True when the result is
    symmetric: each block within tol of its mirror's transpose, relative to the geometric mean of
    the two diagonal blocks' sizes (sums of cancelling element terms leave round-off far above
    tol times the block's own size)."""
    n = len(indptr) - 1
    tmp = np.empty((3, 3))
    diagonal = np.empty(n, dtype=np.int64)
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if j == i:
                diagonal[i] = k
            for a in range(3):
                for c in range(3):
                    tmp[a, c] = (blocks[k, a, 0] * proj[j, 0, c] + blocks[k, a, 1] * proj[j, 1, c]
                                 + blocks[k, a, 2] * proj[j, 2, c])
            for a in range(3):
                for c in range(3):
                    blocks[k, a, c] = (proj[i, a, 0] * tmp[0, c] + proj[i, a, 1] * tmp[1, c]
                                       + proj[i, a, 2] * tmp[2, c])
                    if j == i:
                        blocks[k, a, c] += (1.0 if a == c else 0.0) - proj[i, a, c]
    # entry by entry: a row view or temporary block costs numba a heap operation each
    scale = np.zeros(n)
    for i in range(n):
        for a in range(3):
            for c in range(3):
                scale[i] = max(scale[i], abs(blocks[diagonal[i], a, c]))
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if j < i:
                continue
            lo, hi = indptr[j], indptr[j + 1]
            pos = lo + np.searchsorted(indices[lo:hi], i)
            mirrored = pos < hi and indices[pos] == i
            gap = 0.0
            for a in range(3):
                for c in range(3):
                    mirror = blocks[pos, c, a] if mirrored else 0.0
                    gap = max(gap, abs(blocks[k, a, c] - mirror))
            if gap > tol * np.sqrt(scale[i] * scale[j]):
                return False
    return True


@njit(cache=True)
def _lower(indptr, indices, blocks):
    """Triplets (values, rows, columns) of the lower triangle of a symmetric block matrix, in
    column-major order with sorted rows (column 3I + a holds row a of the blocks J >= I of row I)."""
    n = len(indptr) - 1
    count = 0
    for i in range(n):
        upper = indptr[i + 1] - (indptr[i] + np.searchsorted(indices[indptr[i]:indptr[i + 1]], i))
        count += 9 * upper - 3
    values = np.empty(count)
    rows = np.empty(count, dtype=np.int64)
    cols = np.empty(count, dtype=np.int64)
    p = 0
    for i in range(n):
        first = indptr[i] + np.searchsorted(indices[indptr[i]:indptr[i + 1]], i)
        for a in range(3):
            for k in range(first, indptr[i + 1]):
                j = indices[k]
                for c in range(a if j == i else 0, 3):
                    values[p] = blocks[k, a, c]
                    rows[p] = 3 * j + c
                    cols[p] = 3 * i + a
                    p += 1
    return values, rows, cols


@njit(cache=True)
def _diagonal_slots(indptr, indices):
    n = len(indptr) - 1
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = indptr[i] + np.searchsorted(indices[indptr[i]:indptr[i + 1]], i)
    return out
