"""Readers of the format version 1 and 2 payloads (zstd on packed integers instead of the range coder),
which still decode; their layout is in docs/formats.md."""

from __future__ import annotations

import numpy as np

from efabric.io.animation import Topology
from efabric.io.mesh_prediction import Predictors, reconstruct
from efabric.io.trj import Cursor, unpack_topology
from efabric.io.wvt.packing import unpack_ints, unpack_predicted


def unpack_band(cur: Cursor, length: int, pred: Predictors, step: float | None, spatial: bool = True,
                trajectory_major: bool = False) -> np.ndarray:
    """Zigzag byte planes of [parallelogram residuals over the mesh], laid out coordinate-major
    (3, length, n_coded) or trajectory-major (n_coded, 3, length) -> integers (length, n_coded, 3),
    or with a step the dequantised coefficients (length, 3 n_coded) float32."""
    n = len(pred.order)
    (width,) = cur.unpack("B", "coefficient width")
    if width not in (1, 2, 4, 8):
        raise cur.fail(f"coefficients have invalid integer width {width}")
    planes = np.frombuffer(cur.take(width * 3 * length * n, "coefficients"), np.uint8)
    ints = np.empty((0, 0, 0) if step else (length, n, 3), np.int64)
    floats = np.empty((length, 3 * n) if step else (0, 0), np.float32)
    unpack_predicted(planes, width, length, pred.order, pred.a, pred.b, pred.c, spatial, trajectory_major,
                     np.float32(step or 0.0), ints, floats)
    return floats if step else ints


def unpack_level(cur: Cursor, length: int, pred: Predictors) -> np.ndarray:
    """A grid level: a layout flags byte (bit 0: spatial prediction, bit 1: trajectory-major), the band."""
    (flags,) = cur.unpack("B", "layout flags")
    if flags > 3:
        raise cur.fail(f"unknown layout flags {flags}")
    return unpack_band(cur, length, pred, None, bool(flags & 1), bool(flags & 2))


def unpack_topology_and_times(cur: Cursor, n: int, m: int, n_pieces: int, n_fields: int,
                              n_frames: int) -> tuple[Topology, np.ndarray]:
    """HEAD: the topology as a .trj stores it, then the f64 times."""
    return unpack_topology(cur, n, m, n_pieces, n_fields), cur.array("<f8", (n_frames,), "times")


def unpack_trend_ends(cur: Cursor, n_coded: int, pred: Predictors) -> np.ndarray:
    """HEAD: the trend ends (n_coded, 2, 3), packed parallelogram residuals."""
    res = unpack_ints(cur, n_coded * 6, "trend ends").reshape(2, 3, n_coded).transpose(2, 0, 1)
    return reconstruct(res, pred)


def unpack_residual(cur: Cursor, count: int, total: int) -> tuple[np.ndarray, np.ndarray]:
    """RESD after its count and grid: packed gaps between the flat (frame, vertex) indices, then the
    packed corrections (count, 3)."""
    flat = np.cumsum(unpack_ints(cur, count, "residual positions"))
    values = unpack_ints(cur, count * 3, "residual values").reshape(count, 3)
    if count and (flat[0] < 0 or flat[-1] >= total or np.any(np.diff(flat) <= 0)):
        raise cur.fail("residual positions are not increasing within the animation")
    return flat, values
