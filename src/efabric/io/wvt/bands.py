"""Band payloads (wavelet bands, grid levels, the HEAD's trend ends): integers range-coded in the
smallest of the layouts tried (efabric.io.range_coding, docs/compression.md)."""

from __future__ import annotations

import numpy as np

from efabric.io.mesh_prediction import Predictors, residuals
from efabric.io.range_coding import decode_band, encode_band
from efabric.io.trj import Cursor

_SPARSE = 0.5  # fraction of all-zero vertices from which a band also tries all-zero-vertex decisions


def code_band(q: np.ndarray, pred: Predictors, layouts: tuple[int, ...] = (0, 1)) -> bytes:
    """Band (length, n_coded, 3) ints -> a flags byte + the range-coded values, the smallest of the
    layouts (flag values) tried. Flag bit 0: parallelogram residuals over the mesh instead of the values;
    bit 1: then differences from the previous sample (worth trying on the approximation band); bit 2
    (tried when at least half the vertices are all zero): all-zero-vertex decisions; bit 3 (version 4,
    with bit 2): a decision per group of vertices before them."""
    coded = []
    for flags in layouts:
        r = residuals(q.transpose(1, 0, 2), pred).transpose(1, 0, 2) if flags & 1 else q
        r = np.diff(r, axis=0, prepend=0) if flags & 2 else r
        sparse = r.size > 0 and np.mean(~r.any(axis=2)) >= _SPARSE
        for vertex, groups in ((False, False), (True, False), (True, True)) if sparse else ((False, False),):
            coded.append(bytes([flags | 4 * vertex | 8 * groups]) + encode_band(r, pred, vertex, groups))
    return min(coded, key=len)


def decode_coded_band(cur: Cursor, length: int, pred: Predictors, step: float | None,
                      out: np.ndarray | None = None) -> np.ndarray:
    """Inverse of code_band: integers (length, n_coded, 3), or with a step the dequantised
    coefficients (length, 3 n_coded) float32, written into out when given."""
    (flags,) = cur.unpack("B", "band flags")
    if flags > 15 or flags & 12 == 8:
        raise cur.fail(f"unknown band flags {flags}")
    got = decode_band(bytes(cur.take(len(cur.data) - cur.pos, "coefficients")), length, pred,
                      bool(flags & 1), bool(flags & 2), bool(flags & 4), step, out, bool(flags & 8))
    if got is None:
        raise cur.fail("coefficients are damaged")
    return got
