"""Packed integers (zigzag, narrowest width, byte planes) and float32 byte planes, layout in
docs/formats.md. The compiled unpackers share this file: Numba's cache does not see callees elsewhere."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.io.trj import Cursor


def pack_ints(q: np.ndarray) -> bytes:
    """Zigzag to unsigned, narrowest width, byte planes shuffled: one width byte + the planes."""
    z = (q.astype(np.int64) << 1) ^ (q.astype(np.int64) >> 63)
    top = int(z.max()) if z.size else 0
    width = 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4 if top < 1 << 32 else 8
    planes = np.ascontiguousarray(z.reshape(-1), dtype=f"<u{width}").view(np.uint8).reshape(-1, width).T
    return bytes([width]) + np.ascontiguousarray(planes).tobytes()


def unpack_ints(cur: Cursor, count: int, item: str) -> np.ndarray:
    (width,) = cur.unpack("B", f"{item} width")
    if width not in (1, 2, 4, 8):
        raise cur.fail(f"{item} has invalid integer width {width}")
    return _unzigzag(np.frombuffer(cur.take(width * count, item), np.uint8), width, count)


@njit(cache=True)
def _unzigzag_at(planes, width, count, i):  # pragma: no cover - compiled
    z = np.uint64(0)
    for w in range(width):
        z |= np.uint64(planes[w * count + i]) << np.uint64(8 * w)
    return np.int64(z >> np.uint64(1)) ^ -np.int64(z & np.uint64(1))


@njit(cache=True)
def _unzigzag(planes, width, count):  # pragma: no cover - compiled
    out = np.empty(count, np.int64)
    if width == 1:
        for i in range(count):
            u = np.int64(planes[i])
            out[i] = (u >> 1) ^ -(u & 1)
    elif width == 2:
        for i in range(count):
            u = np.int64(planes[i]) | (np.int64(planes[count + i]) << 8)
            out[i] = (u >> 1) ^ -(u & 1)
    else:
        for i in range(count):
            out[i] = _unzigzag_at(planes, width, count, i)
    return out


@njit(cache=True)
def unpack_predicted(planes, width, length, order, a, b, c, spatial, trajectory_major, step, ints,
                     floats):  # pragma: no cover - compiled
    """Unzigzag the byte planes and undo the parallelogram prediction frame by frame, into ints
    (length, n, 3) when it is not empty, else into floats (length, 3 n) scaled by the step."""
    n = len(order)
    count = 3 * length * n
    z = _unzigzag(planes, width, count)
    if not spatial:
        a = b = c = np.full(n, n, np.int64)
    work = np.zeros((n + 1, 3), np.int64)  # row n stays zero: the "no predictor" vertex
    keep = ints.size > 0
    for j in range(length):
        for v in order:
            av, bv, cv = a[v], b[v], c[v]
            for i in range(3):
                k = (v * 3 + i) * length + j if trajectory_major else (i * length + j) * n + v
                q = z[k] + work[av, i] + work[bv, i] - work[cv, i]
                work[v, i] = q
                if keep:
                    ints[j, v, i] = q
                else:
                    floats[j, 3 * v + i] = np.float32(q) * step


def shuffled_floats(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(np.asarray(a, "<f4").view(np.uint8).reshape(-1, 4).T).tobytes()


def unshuffled_floats(cur: Cursor, count: int, item: str) -> np.ndarray:
    planes = cur.array("u1", (4, count), item)
    return np.ascontiguousarray(planes.T).view("<f4").reshape(count)
