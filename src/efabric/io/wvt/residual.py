"""The L-infinity residual layer (RESD chunk): every (frame, vertex) still farther than the tolerance
moved onto a grid of 2 limit / sqrt(3) around its input (m), range-coded (docs/compression.md)."""

from __future__ import annotations

import math
import struct

import numpy as np

from efabric.io.mesh_prediction import Predictors
from efabric.io.range_coding import decode_corrections, encode_corrections
from efabric.io.trj import Cursor
from efabric.io.wvt.header import WvtHeader
from efabric.io.wvt.legacy import unpack_residual


def code_residual(approx: np.ndarray, x: np.ndarray, limit: float, pred: Predictors) -> bytes:
    """RESD payload: every (frame, vertex) of approx farther than limit from x, moved onto a grid of
    2 limit / sqrt(3) around x (so within limit); count, grid, a flags byte (bit 0: group decisions,
    whichever is smaller), then the range-coded corrections."""
    miss = np.einsum("...i,...i->...", approx - x, approx - x, dtype=np.float64)
    flat = np.flatnonzero(miss.reshape(-1) > limit * limit)
    grid = 2.0 * limit / math.sqrt(3.0)
    err = (x.reshape(-1, 3)[flat].astype(np.float64) - approx.reshape(-1, 3)[flat])
    values = np.rint(err / grid).astype(np.int64)
    coded = [bytes([groups]) + encode_corrections(flat, values, len(x), pred, groups) for groups in (1, 0)]
    return struct.pack("<Id", len(flat), grid) + min(coded, key=len)


def parse_residual(cur: Cursor, header: WvtHeader, major: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Inverse of code_residual: flat (frame, vertex) indices, corrections (count, 3) and the grid."""
    count, grid = cur.unpack("Id", "residual count")
    total = header.n_frames * len(header.coded)
    if count > total or not (math.isfinite(grid) and grid > 0):
        raise cur.fail("residual count or grid out of range")
    if major < 3:
        return *unpack_residual(cur, count, total), grid
    (flags,) = cur.unpack("B", "residual flags") if major >= 4 else (0,)
    if flags > 1:
        raise cur.fail(f"unknown residual flags {flags}")
    coded = decode_corrections(bytes(cur.take(len(cur.data) - cur.pos, "corrections")), header.n_frames,
                               count, header.predictors(), groups=bool(flags))
    if coded is None:
        raise cur.fail("corrections are damaged")
    return *coded, grid


def apply_residual(frames: np.ndarray, flat: np.ndarray, values: np.ndarray, grid: float) -> None:
    view = frames.reshape(-1, 3)
    view[flat] += values.astype(np.float32) * np.float32(grid)
