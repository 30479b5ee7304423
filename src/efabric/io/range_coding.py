"""Context-modelled adaptive binary range coding of integer fields over a mesh (compiled, Numba).

The coder is a carry-propagating binary range coder in the style of LZMA's: 32-bit range, 11-bit
probabilities adapted by 1/32 of the error after every decision. A signed integer is binarised as a
zero flag, a sign, up to K unary magnitude decisions and an Exp-Golomb escape. Band fields
(frames, vertices, 3) are coded frame by frame in the mesh-prediction order (efabric.io.mesh_prediction),
each value in a context chosen from the magnitudes already decoded around it: the same vertex one
sample earlier, its two predictor vertices and its previous coordinate. The decoder undoes the
parallelogram prediction in the same pass. Residual-layer corrections are coded as one miss flag per
(frame, vertex) with the misses of the vertex one frame earlier and of its predictors as context.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.io.mesh_prediction import Predictors

_K = 14  # unary magnitude decisions before the Exp-Golomb escape
_ESC = 40  # escape-prefix contexts; a longer prefix than 62 is a damaged stream
_ACT = np.array([0, 1, 2, 3, 4, 5, 5, 6, 6, 7, 7, 7, 8, 8, 8, 8] + [9] * 16, np.int64)  # activity buckets
_N_ACT = 10
# band probabilities: zero flag (activity x coordinate), sign (3), magnitudes (activity x K), escape
_B_ZERO, _B_SIGN = 0, 3 * _N_ACT
_B_MAG = _B_SIGN + 3
_B_ESC = _B_MAG + _N_ACT * _K
_B_SIZE = _B_ESC + _ESC
# residual-layer probabilities: miss flag (6), zero flag (coordinate x nonzeros so far), sign, magnitudes
_R_MISS, _R_ZERO, _R_SIGN = 0, 6, 15
_R_MAG = _R_SIGN + 3
_R_ESC = _R_MAG + 3 * _K
_R_SIZE = _R_ESC + _ESC
_HALF = 1 << 10
_TOP = 1 << 24
_MASK32 = 0xFFFFFFFF


# ---------------------------------------------------------------- the binary coder


@njit(cache=True)
def _put(buf, st, byte):  # pragma: no cover - compiled
    """Append a byte to the growable output buffer; st[4] is the write position."""
    if st[4] == len(buf):
        bigger = np.empty(2 * len(buf), np.uint8)
        bigger[: len(buf)] = buf
        buf = bigger
    buf[st[4]] = byte
    st[4] += 1
    return buf


@njit(cache=True)
def _shift_low(st, buf):  # pragma: no cover - compiled
    """Emit the top byte of low, holding back 0xFF bytes until a carry is settled (st: low, range,
    cache, cache size, position)."""
    low = st[0]
    if low < 0xFF000000 or low >= (1 << 32):
        carry = low >> 32
        temp = st[2]
        while True:
            buf = _put(buf, st, (temp + carry) & 0xFF)
            temp = 0xFF
            st[3] -= 1
            if st[3] == 0:
                break
        st[2] = (low >> 24) & 0xFF
    st[3] += 1
    st[0] = (low & 0x00FFFFFF) << 8
    return buf


@njit(cache=True)
def _enc_normalise(st, buf):  # pragma: no cover - compiled
    while st[1] < _TOP:
        st[1] <<= 8
        buf = _shift_low(st, buf)
    return buf


@njit(cache=True)
def _enc_bit(st, buf, probs, k, bit):  # pragma: no cover - compiled
    p = probs[k]
    bound = (st[1] >> 11) * p
    if bit:
        st[0] += bound
        st[1] -= bound
        probs[k] = p - (p >> 5)
    else:
        st[1] = bound
        probs[k] = p + ((2048 - p) >> 5)
    return _enc_normalise(st, buf)


@njit(cache=True)
def _enc_direct(st, buf, bit):  # pragma: no cover - compiled
    st[1] >>= 1
    if bit:
        st[0] += st[1]
    return _enc_normalise(st, buf)


@njit(cache=True)
def _encoder(capacity):  # pragma: no cover - compiled
    st = np.zeros(5, np.int64)
    st[1] = _MASK32
    st[3] = 1
    return st, np.empty(max(capacity, 64), np.uint8)


@njit(cache=True)
def _finish(st, buf):  # pragma: no cover - compiled
    for _ in range(5):
        buf = _shift_low(st, buf)
    return buf[: st[4]].copy()


@njit(cache=True)
def _next_byte(data, ds):  # pragma: no cover - compiled
    """Next input byte; reading past the end gives zeros (ds[2] counts how far)."""
    pos = ds[2]
    ds[2] += 1
    return np.int64(data[pos]) if 0 <= pos < len(data) else np.int64(0)


@njit(cache=True)
def _decoder(data):  # pragma: no cover - compiled
    ds = np.zeros(4, np.int64)  # range, code, position, damaged
    ds[0] = _MASK32
    for _ in range(5):
        ds[1] = ((ds[1] << 8) | _next_byte(data, ds)) & _MASK32
    return ds


@njit(cache=True)
def _dec_normalise(ds, data):  # pragma: no cover - compiled
    while ds[0] < _TOP:
        ds[0] <<= 8
        ds[1] = ((ds[1] << 8) | _next_byte(data, ds)) & _MASK32


@njit(cache=True)
def _dec_bit(ds, data, probs, k):  # pragma: no cover - compiled
    p = probs[k]
    bound = (ds[0] >> 11) * p
    if ds[1] < bound:
        ds[0] = bound
        probs[k] = p + ((2048 - p) >> 5)
        bit = 0
    else:
        ds[1] -= bound
        ds[0] -= bound
        probs[k] = p - (p >> 5)
        bit = 1
    _dec_normalise(ds, data)
    return bit


@njit(cache=True)
def _dec_direct(ds, data):  # pragma: no cover - compiled
    ds[0] >>= 1
    bit = 0
    if ds[1] >= ds[0]:
        ds[1] -= ds[0]
        bit = 1
    _dec_normalise(ds, data)
    return bit


# ---------------------------------------------------------------- integers


@njit(cache=True)
def _enc_int(st, buf, probs, zero, sign, mag, esc, value):  # pragma: no cover - compiled
    """Zero flag, sign, unary magnitude up to K, then Exp-Golomb (adaptive prefix, direct suffix)."""
    buf = _enc_bit(st, buf, probs, zero, value != 0)
    if value == 0:
        return buf
    buf = _enc_bit(st, buf, probs, sign, value < 0)
    m = abs(value) - 1
    for k in range(_K):
        more = m > k
        buf = _enc_bit(st, buf, probs, mag + k, more)
        if not more:
            return buf
    e = m - _K + 1
    nb = 0
    while (e >> (nb + 1)) > 0:
        nb += 1
    for i in range(nb):
        buf = _enc_bit(st, buf, probs, esc + min(i, _ESC - 1), 1)
    buf = _enc_bit(st, buf, probs, esc + min(nb, _ESC - 1), 0)
    for i in range(nb - 1, -1, -1):
        buf = _enc_direct(st, buf, (e >> i) & 1)
    return buf


@njit(cache=True)
def _dec_int(ds, data, probs, zero, sign, mag, esc):  # pragma: no cover - compiled
    """Inverse of _enc_int; an escape prefix longer than 62 marks the stream damaged (ds[3])."""
    if _dec_bit(ds, data, probs, zero) == 0:
        return np.int64(0)
    negative = _dec_bit(ds, data, probs, sign)
    m = np.int64(0)
    while m < _K and _dec_bit(ds, data, probs, mag + m):
        m += 1
    if m == _K:
        nb = 0
        while _dec_bit(ds, data, probs, esc + min(nb, _ESC - 1)):
            nb += 1
            if nb > 62:
                ds[3] = 1
                return np.int64(0)
        e = np.int64(1)
        for _ in range(nb):
            e = (e << 1) | _dec_direct(ds, data)
        m = e + _K - 1
    return -(m + 1) if negative else m + 1


@njit(cache=True)
def _band_context(prev, cur, v, a, b, i):  # pragma: no cover - compiled
    """Activity bucket and sign context of coordinate i of vertex v from decoded magnitudes around it."""
    act = 2 * abs(prev[v, i]) + abs(cur[a, i]) + abs(cur[b, i]) + (abs(cur[v, i - 1]) if i else 0)
    s = cur[a, i] + cur[b, i]
    return _ACT[min(act, 31)], (0 if s == 0 else 1 if s > 0 else 2)


# ---------------------------------------------------------------- bands


@njit(cache=True)
def _encode_band(res, order, a, b):  # pragma: no cover - compiled
    length, n, _ = res.shape
    probs = np.full(_B_SIZE, _HALF, np.int64)
    st, buf = _encoder(length * n // 2 + 64)
    prev = np.zeros((n + 1, 3), np.int64)
    cur = np.zeros((n + 1, 3), np.int64)
    for j in range(length):
        for v in order:
            av, bv = a[v], b[v]
            for i in range(3):
                ctx, sctx = _band_context(prev, cur, v, av, bv, i)
                r = res[j, v, i]
                buf = _enc_int(st, buf, probs, _B_ZERO + 3 * ctx + i, _B_SIGN + sctx, _B_MAG + _K * ctx,
                               _B_ESC, r)
                cur[v, i] = r
        prev, cur = cur, prev
    return _finish(st, buf)


@njit(cache=True)
def _decode_band(data, length, order, a, b, c, spatial, temporal, step, ints,
                 floats):  # pragma: no cover - compiled
    """Decode residuals, undo the temporal difference (when temporal) and the parallelogram prediction
    (when spatial) frame by frame, into ints (length, n, 3) when it is not empty, else into floats
    (length, 3 n) scaled by step. Returns False for a damaged stream."""
    n = len(order)
    probs = np.full(_B_SIZE, _HALF, np.int64)
    ds = _decoder(data)
    prev = np.zeros((n + 1, 3), np.int64)
    cur = np.zeros((n + 1, 3), np.int64)
    work = np.zeros((n + 1, 3), np.int64)  # row n stays zero: the "no predictor" vertex
    last = np.zeros((n, 3), np.int64)  # the previous sample's undifferenced residuals
    keep = ints.size > 0
    for j in range(length):
        for v in order:
            av, bv, cv = a[v], b[v], c[v]
            for i in range(3):
                ctx, sctx = _band_context(prev, cur, v, av, bv, i)
                r = _dec_int(ds, data, probs, _B_ZERO + 3 * ctx + i, _B_SIGN + sctx, _B_MAG + _K * ctx,
                             _B_ESC)
                cur[v, i] = r
                if temporal:
                    r += last[v, i]
                    last[v, i] = r
                q = r + work[av, i] + work[bv, i] - work[cv, i] if spatial else r
                work[v, i] = q
                if keep:
                    ints[j, v, i] = q
                else:
                    floats[j, 3 * v + i] = np.float32(q) * step
        if ds[3]:
            return False
        prev, cur = cur, prev
    return ds[2] <= len(data) + 5


def encode_band(res: np.ndarray, pred: Predictors) -> bytes:
    """Range-code integer residuals (length, n, 3), frame by frame in the predictors' order."""
    return _encode_band(np.ascontiguousarray(res, np.int64), pred.order, pred.a, pred.b).tobytes()


def decode_band(data: bytes, length: int, pred: Predictors, spatial: bool, temporal: bool,
                step: float | None) -> np.ndarray | None:
    """Inverse of encode_band plus the predictions (the temporal difference, then the parallelogram):
    integers (length, n, 3), or with a step the dequantised values (length, 3 n) float32; None when the
    stream is damaged."""
    n = len(pred.order)
    ints = np.empty((0, 0, 0) if step else (length, n, 3), np.int64)
    floats = np.empty((length, 3 * n) if step else (0, 0), np.float32)
    ok = _decode_band(np.frombuffer(data, np.uint8), length, pred.order, pred.a, pred.b, pred.c, spatial,
                      temporal, np.float32(step or 0.0), ints, floats)
    if not ok:
        return None
    return floats if step else ints


# ---------------------------------------------------------------- residual-layer corrections


@njit(cache=True)
def _encode_corrections(miss, values, order, a, b):  # pragma: no cover - compiled
    frames, n = miss.shape
    probs = np.full(_R_SIZE, _HALF, np.int64)
    st, buf = _encoder(frames * n // 8 + 64)
    was = np.zeros(n + 1, np.int64)
    now = np.zeros(n + 1, np.int64)  # row n stays zero
    k = 0
    for f in range(frames):
        for v in order:
            m = miss[f, v]
            buf = _enc_bit(st, buf, probs, _R_MISS + 3 * was[v] + now[a[v]] + now[b[v]], m)
            now[v] = m
            if m:
                nz = 0
                for i in range(3):
                    r = values[k, i]
                    buf = _enc_int(st, buf, probs, _R_ZERO + 3 * i + nz, _R_SIGN + i, _R_MAG + _K * i,
                                   _R_ESC, r)
                    nz += 1 if r != 0 and nz < 2 else 0
                k += 1
        was, now = now, was
    return _finish(st, buf)


@njit(cache=True)
def _decode_corrections(data, frames, order, a, b, count, flat, values):  # pragma: no cover - compiled
    """Fill flat (frame-major index f n + v) and values (count, 3); False when the stream is damaged
    or holds a different number of corrections."""
    n = len(order)
    probs = np.full(_R_SIZE, _HALF, np.int64)
    ds = _decoder(data)
    was = np.zeros(n + 1, np.int64)
    now = np.zeros(n + 1, np.int64)
    k = 0
    for f in range(frames):
        for v in order:
            m = _dec_bit(ds, data, probs, _R_MISS + 3 * was[v] + now[a[v]] + now[b[v]])
            now[v] = m
            if m:
                if k == count:
                    return False
                nz = 0
                for i in range(3):
                    r = _dec_int(ds, data, probs, _R_ZERO + 3 * i + nz, _R_SIGN + i, _R_MAG + _K * i, _R_ESC)
                    values[k, i] = r
                    nz += 1 if r != 0 and nz < 2 else 0
                flat[k] = f * n + v
                k += 1
        if ds[3]:
            return False
        was, now = now, was
    return k == count and ds[2] <= len(data) + 5


def encode_corrections(flat: np.ndarray, values: np.ndarray, frames: int, pred: Predictors) -> bytes:
    """Range-code corrections at increasing flat indices f n + v (values (count, 3) ints)."""
    n = len(pred.order)
    miss = np.zeros((frames, n), np.int64)
    miss.reshape(-1)[flat] = 1
    rank = np.empty(n, np.int64)
    rank[pred.order] = np.arange(n)
    f, v = np.divmod(flat, max(n, 1))
    coding = np.lexsort((rank[v], f))  # the decoder meets the corrections frame by frame in pred order
    return _encode_corrections(miss, np.ascontiguousarray(values[coding], np.int64), pred.order,
                               pred.a, pred.b).tobytes()


def decode_corrections(data: bytes, frames: int, count: int,
                       pred: Predictors) -> tuple[np.ndarray, np.ndarray] | None:
    """Inverse of encode_corrections: (flat indices increasing, values (count, 3)); None when damaged."""
    flat = np.zeros(count, np.int64)
    values = np.zeros((count, 3), np.int64)
    if not _decode_corrections(np.frombuffer(data, np.uint8), frames, pred.order, pred.a, pred.b, count,
                               flat, values):
        return None
    sort = np.argsort(flat, kind="stable")
    return flat[sort], values[sort]
