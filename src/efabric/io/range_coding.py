"""Context-modelled adaptive binary range coding of integer fields over a mesh (compiled, Numba).

The coder is a carry-propagating binary range coder in the style of LZMA's: 32-bit range, 11-bit
probabilities adapted by 1/32 of the error after every decision. A signed integer is binarised as a
zero flag, a sign, up to K unary magnitude decisions and an Exp-Golomb escape. Band fields
(frames, vertices, 3) are coded frame by frame in the mesh-prediction order (efabric.io.mesh_prediction):
on sparse bands one decision may first say whether a vertex's three values are all zero, and before
those one decision whether a group of _GROUP vertices is (format version 4); each value is coded in a
context chosen from the magnitudes already decoded around it: the same vertex one sample earlier, its
two predictor vertices and its previous coordinate. The decoder undoes the parallelogram prediction
in the same pass. Residual-layer corrections are coded as one miss flag per (frame, vertex) with the
misses of the vertex one frame earlier and of its predictors as context, optionally after group flags.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.io.mesh_prediction import Predictors

_K = 14  # unary magnitude decisions before the Exp-Golomb escape
_ESC = 40  # escape-prefix contexts; a longer prefix than 62 is a damaged stream
_ACT = np.array([0, 1, 2, 3, 4, 5, 5, 6, 6, 7, 7, 7, 8, 8, 8, 8] + [9] * 16, np.int64)  # activity buckets
_N_ACT = 10
# band probabilities: all-zero vertex (activity), zero flag (activity x coordinate x nonzeros so far),
# sign (3), magnitudes (activity x K), escape
_B_VERTEX, _B_ZERO = 0, _N_ACT
_B_SIGN = _B_ZERO + 9 * _N_ACT
_B_MAG = _B_SIGN + 3
_B_ESC = _B_MAG + _N_ACT * _K
_B_GROUP = _B_ESC + _ESC  # group flags (version 4): busy vertices in the group one sample earlier
# (0, 1, more) x whether the group before it is busy
_B_SIZE = _B_GROUP + 6
# residual-layer probabilities: miss flag (6), zero flag (coordinate x nonzeros so far), sign, magnitudes
_R_MISS, _R_ZERO, _R_SIGN = 0, 6, 15
_R_MAG = _R_SIGN + 3
_R_ESC = _R_MAG + 3 * _K
_R_GROUP = _R_ESC + _ESC  # group flags (version 4), contexts as for the bands
_R_SIZE = _R_GROUP + 6
_GROUP = 16  # vertices (consecutive in decoding order) per group flag
_HALF = 1 << 10
_PAD = 8  # zero bytes after the input
_TOP = 1 << 24
_MASK32 = 0xFFFFFFFF


# ---------------------------------------------------------------- the binary coder
# Coder state travels as scalars through returned tuples, so the compiled loops keep it in registers.
# Encoder: low, range, cache, pending (bytes held back for a carry), pos; the buffer is sized by
# _capacity up front. Decoder: range, code, pos.


@njit(cache=True)
def _shift_low(low, cache, pending, pos, buf):  # pragma: no cover - compiled
    """Emit the top byte of low, holding back 0xFF bytes until a carry is settled."""
    if low < 0xFF000000 or low >= (1 << 32):
        carry = low >> 32
        temp = cache
        while True:
            buf[pos] = (temp + carry) & 0xFF
            pos += 1
            temp = 0xFF
            pending -= 1
            if pending == 0:
                break
        cache = (low >> 24) & 0xFF
    return (low & 0x00FFFFFF) << 8, cache, pending + 1, pos


@njit(cache=True)
def _enc_bit(low, rng, cache, pending, pos, buf, probs, k, bit):  # pragma: no cover - compiled
    p = probs[k]
    bound = (rng >> 11) * p
    if bit:
        low += bound
        rng -= bound
        probs[k] = p - (p >> 5)
    else:
        rng = bound
        probs[k] = p + ((2048 - p) >> 5)
    while rng < _TOP:
        rng <<= 8
        low, cache, pending, pos = _shift_low(low, cache, pending, pos, buf)
    return low, rng, cache, pending, pos


@njit(cache=True)
def _enc_direct(low, rng, cache, pending, pos, buf, bit):  # pragma: no cover - compiled
    rng >>= 1
    if bit:
        low += rng
    while rng < _TOP:
        rng <<= 8
        low, cache, pending, pos = _shift_low(low, cache, pending, pos, buf)
    return low, rng, cache, pending, pos


@njit(cache=True)
def _finish(low, cache, pending, pos, buf):  # pragma: no cover - compiled
    for _ in range(5):
        low, cache, pending, pos = _shift_low(low, cache, pending, pos, buf)
    return buf[:pos].copy()


@njit(cache=True)
def _capacity(values):  # pragma: no cover - compiled
    """Bytes that coding these values can never exceed: every adaptive decision costs at most
    log2(2048 / 31) < 6.1 bits (a probability never falls below 31), a direct bit 1 bit."""
    bits = 64.0
    for x in values.reshape(-1):
        m = abs(x) - 1
        decisions = 1 if x == 0 else 2 + min(m + 1, _K)
        direct = 0
        if x != 0 and m >= _K:
            e = m - _K + 1
            while (e >> (direct + 1)) > 0:
                direct += 1
            decisions += direct + 1
        bits += 6.1 * decisions + direct
    return int(bits / 8) + 64


def _padded(data: bytes) -> np.ndarray:
    """The input bytes followed by _PAD zeros, which the decoder reads in place of anything past the end."""
    return np.frombuffer(bytes(data) + bytes(_PAD), np.uint8)


@njit(cache=True)
def _decoder(data):  # pragma: no cover - compiled
    code = np.int64(0)
    for pos in range(5):
        code = ((code << 8) | np.int64(data[min(pos, len(data) - 1)])) & _MASK32
    return np.int64(_MASK32), code, np.int64(5)


@njit(cache=True)
def _read_all(pos, data):  # pragma: no cover - compiled
    """Whether a decoder that ended at pos stayed within the real bytes (plus the 5 it reads ahead)."""
    return pos <= len(data) - _PAD + 5


@njit(cache=True, inline="always")
def _dec_refill(rng, code, pos, data):  # pragma: no cover - compiled
    """Shift one input byte in when the range is below _TOP (one decision never needs two: the range
    stays above 2^24 31 / 2048 > 2^16). data ends in _PAD zero bytes; reading past them gives zeros."""
    while rng < _TOP:
        rng <<= 8
        code = ((code << 8) | np.int64(data[pos] if pos < len(data) else 0)) & _MASK32
        pos += 1
    return rng, code, pos


@njit(cache=True, inline="always")
def _dec_bit(rng, code, pos, data, probs, k):  # pragma: no cover - compiled
    p = probs[k]
    bound = (rng >> 11) * p
    if code < bound:
        rng = bound
        probs[k] = p + ((2048 - p) >> 5)
        bit = 0
    else:
        code -= bound
        rng -= bound
        probs[k] = p - (p >> 5)
        bit = 1
    rng, code, pos = _dec_refill(rng, code, pos, data)
    return rng, code, pos, bit


@njit(cache=True, inline="always")
def _dec_direct(rng, code, pos, data):  # pragma: no cover - compiled
    rng >>= 1
    bit = 0
    if code >= rng:
        code -= rng
        bit = 1
    rng, code, pos = _dec_refill(rng, code, pos, data)
    return rng, code, pos, bit


# ---------------------------------------------------------------- integers


@njit(cache=True)
def _enc_int(low, rng, cache, pending, pos, buf, probs, zero, sign, mag, esc, value):  # pragma: no cover
    """Zero flag, then (unless zero) _enc_nonzero."""
    low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs, zero, value != 0)
    if value == 0:
        return low, rng, cache, pending, pos
    return _enc_nonzero(low, rng, cache, pending, pos, buf, probs, sign, mag, esc, value)


@njit(cache=True)
def _enc_nonzero(low, rng, cache, pending, pos, buf, probs, sign, mag, esc, value):  # pragma: no cover
    """Sign, unary magnitude up to K, then Exp-Golomb (adaptive prefix, direct suffix)."""
    low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs, sign, value < 0)
    m = abs(value) - 1
    for k in range(_K):
        more = m > k
        low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs, mag + k, more)
        if not more:
            return low, rng, cache, pending, pos
    e = m - _K + 1
    nb = 0
    while (e >> (nb + 1)) > 0:
        nb += 1
    for i in range(nb + 1):
        low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs,
                                                 esc + min(i, _ESC - 1), i < nb)
    for i in range(nb - 1, -1, -1):
        low, rng, cache, pending, pos = _enc_direct(low, rng, cache, pending, pos, buf, (e >> i) & 1)
    return low, rng, cache, pending, pos


@njit(cache=True, inline="always")
def _dec_int(rng, code, pos, data, probs, zero, sign, mag, esc):  # pragma: no cover - compiled
    """Inverse of _enc_int: (range, code, pos, value, damaged)."""
    rng, code, pos, nonzero = _dec_bit(rng, code, pos, data, probs, zero)
    if nonzero == 0:
        return rng, code, pos, np.int64(0), False
    return _dec_nonzero(rng, code, pos, data, probs, sign, mag, esc)


@njit(cache=True, inline="always")
def _dec_nonzero(rng, code, pos, data, probs, sign, mag, esc):  # pragma: no cover - compiled
    """Inverse of _enc_nonzero: (range, code, pos, value, damaged); an escape prefix longer than 62
    is damage."""
    rng, code, pos, negative = _dec_bit(rng, code, pos, data, probs, sign)
    m = np.int64(0)
    while m < _K:
        rng, code, pos, more = _dec_bit(rng, code, pos, data, probs, mag + m)
        if not more:
            break
        m += 1
    if m == _K:
        nb = 0
        while True:
            rng, code, pos, more = _dec_bit(rng, code, pos, data, probs, esc + min(nb, _ESC - 1))
            if not more:
                break
            nb += 1
            if nb > 62:
                return rng, code, pos, np.int64(0), True
        e = np.int64(1)
        for _ in range(nb):
            rng, code, pos, bit = _dec_direct(rng, code, pos, data)
            e = (e << 1) | bit
        m = e + _K - 1
    return rng, code, pos, -(m + 1) if negative else m + 1, False


@njit(cache=True, inline="always")
def _vertex_context(prev, cur, v, a, b):  # pragma: no cover - compiled
    """Activity bucket of vertex v: its magnitudes one sample earlier and its predictors' in this one."""
    act = 0
    for i in range(3):
        act += 2 * abs(prev[v, i]) + abs(cur[a, i]) + abs(cur[b, i])
    return _ACT[min(act, 31)]


@njit(cache=True, inline="always")
def _band_context(prev, cur, v, a, b, i):  # pragma: no cover - compiled
    """Activity bucket and sign context of coordinate i of vertex v from decoded magnitudes around it."""
    act = 2 * abs(prev[v, i]) + abs(cur[a, i]) + abs(cur[b, i]) + (abs(cur[v, i - 1]) if i else 0)
    s = cur[a, i] + cur[b, i]
    return _ACT[min(act, 31)], (0 if s == 0 else 1 if s > 0 else 2)


# ---------------------------------------------------------------- bands


@njit(cache=True, inline="always")
def _group_context(base, before, now, g):  # pragma: no cover - compiled
    """Context of group g's flag: how busy the same group was one sample earlier (0, 1, more) and
    whether the group before it is busy in this one."""
    return base + 2 * min(before[g], 2) + (1 if g and now[g - 1] else 0)


@njit(cache=True)
def _enc_group(low, rng, cache, pending, pos, buf, probs, groups, base, before, now, g,
               busy):  # pragma: no cover - compiled
    """Code group g's decision "busy > 0" (when groups) and record busy for the next row's context."""
    if groups:
        low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs,
                                                 _group_context(base, before, now, g), busy > 0)
    now[g] = busy
    return low, rng, cache, pending, pos


@njit(cache=True)
def _encode_band(res, order, a, b, vertex_flags, groups):  # pragma: no cover - compiled
    length, n, _ = res.shape
    probs = np.full(_B_SIZE, _HALF, np.int64)
    buf = np.empty(_capacity(res) + length * (n // _GROUP + 1), np.uint8)
    low, rng, cache, pending, pos = np.int64(0), np.int64(_MASK32), np.int64(0), np.int64(1), np.int64(0)
    prev = np.zeros((n + 1, 3), np.int64)
    cur = np.zeros((n + 1, 3), np.int64)
    size = _GROUP if groups else max(n, 1)
    before = np.zeros(n // size + 1, np.int64)  # busy vertices per group one sample earlier
    now = np.zeros(n // size + 1, np.int64)
    for j in range(length):
        for g in range(now.size):
            k0, k1 = g * size, min(g * size + size, n)
            busy = 0
            for k in range(k0, k1):
                v = order[k]
                busy += 1 if res[j, v, 0] != 0 or res[j, v, 1] != 0 or res[j, v, 2] != 0 else 0
            low, rng, cache, pending, pos = _enc_group(low, rng, cache, pending, pos, buf, probs, groups,
                                                       _B_GROUP, before, now, g, busy)
            seen = 0
            for k in range(k0, k1):
                v = order[k]
                av, bv = a[v], b[v]
                nonzero = True
                if vertex_flags:
                    nonzero = res[j, v, 0] != 0 or res[j, v, 1] != 0 or res[j, v, 2] != 0
                    if groups and busy == 0:
                        nonzero = False
                    elif not (groups and k == k1 - 1 and seen == 0):  # else implied: the group is busy
                        vctx = _B_VERTEX + _vertex_context(prev, cur, v, av, bv)
                        low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs,
                                                                 vctx, nonzero)
                    seen += 1 if nonzero else 0
                nz = 0
                for i in range(3):
                    r = res[j, v, i]
                    cur[v, i] = r
                    if not nonzero:
                        continue
                    ctx, sctx = _band_context(prev, cur, v, av, bv, i)
                    zero, sign, mag = _B_ZERO + 9 * ctx + 3 * i + nz, _B_SIGN + sctx, _B_MAG + _K * ctx
                    if vertex_flags and i == 2 and nz == 0:  # the vertex is not all zero: this one cannot be
                        low, rng, cache, pending, pos = _enc_nonzero(low, rng, cache, pending, pos, buf,
                                                                     probs, sign, mag, _B_ESC, r)
                    else:
                        low, rng, cache, pending, pos = _enc_int(low, rng, cache, pending, pos, buf, probs,
                                                                 zero, sign, mag, _B_ESC, r)
                    nz += 1 if r != 0 and vertex_flags else 0
        prev, cur = cur, prev
        before, now = now, before
    return _finish(low, cache, pending, pos, buf)


@njit(cache=True)
def _ranked(order, a, b, c):  # pragma: no cover - compiled
    """Predictors renumbered by decoding rank (rank n: no predictor), so that per-vertex state is read
    sequentially."""
    n = len(order)
    rank = np.empty(n + 1, np.int64)
    rank[n] = n
    for k in range(n):
        rank[order[k]] = k
    return rank[a[order]], rank[b[order]], rank[c[order]]


@njit(cache=True, nogil=True)
def _decode_band(data, length, order, a, b, c, spatial, temporal, vertex_flags, groups, step, ints,
                 floats):  # pragma: no cover - compiled
    """Decode residuals, undo the temporal difference (when temporal) and the parallelogram prediction
    (when spatial) frame by frame, into ints (length, n, 3) when it is not empty, else into floats
    (length, 3 n) scaled by step; both start zeroed. Returns False for a damaged stream. Per-vertex
    state is kept in decoding order."""
    n = len(order)
    ra, rb, rc = _ranked(order, a, b, c)
    probs = np.full(_B_SIZE, _HALF, np.int64)
    rng, code, pos = _decoder(data)
    prev = np.zeros((n + 1, 3), np.int64)
    cur = np.zeros((n + 1, 3), np.int64)
    work = np.zeros((n + 1, 3), np.int64)  # row n stays zero: the "no predictor" vertex
    last = np.zeros((n, 3), np.int64)  # the previous sample's undifferenced residuals
    size = _GROUP if groups else max(n, 1)
    before = np.zeros(n // size + 1, np.int64)
    now = np.zeros(n // size + 1, np.int64)
    keep = ints.size > 0
    for j in range(length):
        for g in range(now.size):
            k0, k1 = g * size, min(g * size + size, n)
            if groups:
                rng, code, pos, busy = _dec_bit(rng, code, pos, data, probs,
                                                _group_context(_B_GROUP, before, now, g))
                if not busy:  # all residuals zero: only the predictions remain
                    now[g] = 0
                    for k in range(k0, k1):
                        for i in range(3):
                            cur[k, i] = 0
                            if spatial or temporal:  # as below with a zero residual
                                q = last[k, i] if temporal else 0
                                q += work[ra[k], i] + work[rb[k], i] - work[rc[k], i] if spatial else 0
                                work[k, i] = q
                                if keep:
                                    ints[j, order[k], i] = q
                                else:
                                    floats[j, 3 * order[k] + i] = np.float32(q) * step
                    continue
            seen = 0
            for k in range(k0, k1):
                v, av, bv, cv = order[k], ra[k], rb[k], rc[k]
                nonzero = 1
                if vertex_flags and not (groups and k == k1 - 1 and seen == 0):
                    rng, code, pos, nonzero = _dec_bit(rng, code, pos, data, probs,
                                                       _B_VERTEX + _vertex_context(prev, cur, k, av, bv))
                seen += nonzero
                nz = 0
                for i in range(3):
                    r = np.int64(0)
                    if nonzero:
                        ctx, sctx = _band_context(prev, cur, k, av, bv, i)
                        zero, sign, mag = _B_ZERO + 9 * ctx + 3 * i + nz, _B_SIGN + sctx, _B_MAG + _K * ctx
                        if vertex_flags and i == 2 and nz == 0:
                            rng, code, pos, r, damaged = _dec_nonzero(rng, code, pos, data, probs, sign, mag,
                                                                      _B_ESC)
                        else:
                            rng, code, pos, r, damaged = _dec_int(rng, code, pos, data, probs, zero, sign,
                                                                  mag, _B_ESC)
                        if damaged:
                            return False
                        nz += 1 if r != 0 and vertex_flags else 0
                    cur[k, i] = r
                    if temporal:
                        r += last[k, i]
                        last[k, i] = r
                    q = r + work[av, i] + work[bv, i] - work[cv, i] if spatial else r
                    work[k, i] = q
                    if keep:
                        ints[j, v, i] = q
                    else:
                        floats[j, 3 * v + i] = np.float32(q) * step
            now[g] = seen
        prev, cur = cur, prev
        before, now = now, before
    return _read_all(pos, data)


def encode_band(res: np.ndarray, pred: Predictors, vertex_flags: bool, groups: bool = True) -> bytes:
    """Range-code integer residuals (length, n, 3), frame by frame in the predictors' order; with
    vertex_flags, one decision first says whether a vertex's three values are all zero (worth it on
    sparse bands); with groups as well (version 4), one decision before each _GROUP vertices says
    whether any of them is nonzero."""
    return _encode_band(np.ascontiguousarray(res, np.int64), pred.order, pred.a, pred.b, vertex_flags,
                        groups and vertex_flags).tobytes()


def decode_band(data: bytes, length: int, pred: Predictors, spatial: bool, temporal: bool,
                vertex_flags: bool, step: float | None, out: np.ndarray | None = None,
                groups: bool = True) -> np.ndarray | None:
    """Inverse of encode_band plus the predictions (the temporal difference, then the parallelogram):
    integers (length, n, 3), or with a step the dequantised values (length, 3 n) float32, written into
    out (zeroed) when given; None when the stream is damaged."""
    n = len(pred.order)
    ints = np.zeros((0, 0, 0) if step else (length, n, 3), np.int64)
    floats = np.zeros((length, 3 * n) if step else (0, 0), np.float32) if out is None else out
    ok = _decode_band(_padded(data), length, pred.order, pred.a, pred.b, pred.c, spatial,
                      temporal, vertex_flags, groups and vertex_flags, np.float32(step or 0.0), ints, floats)
    if not ok:
        return None
    return floats if step else ints


# ---------------------------------------------------------------- residual-layer corrections


@njit(cache=True)
def _encode_corrections(miss, values, order, a, b, groups):  # pragma: no cover - compiled
    frames, n = miss.shape
    probs = np.full(_R_SIZE, _HALF, np.int64)
    buf = np.empty(_capacity(values) + (7 * miss.size) // 8 + frames * (n // _GROUP + 1) + 64, np.uint8)
    low, rng, cache, pending, pos = np.int64(0), np.int64(_MASK32), np.int64(0), np.int64(1), np.int64(0)
    was = np.zeros(n + 1, np.int64)
    now = np.zeros(n + 1, np.int64)  # row n stays zero
    size = _GROUP if groups else max(n, 1)
    before = np.zeros(n // size + 1, np.int64)  # misses per group one frame earlier
    busy = np.zeros(n // size + 1, np.int64)
    k = 0
    for f in range(frames):
        for g in range(busy.size):
            k0, k1 = g * size, min(g * size + size, n)
            count = 0
            for q in range(k0, k1):
                count += miss[f, order[q]]
            low, rng, cache, pending, pos = _enc_group(low, rng, cache, pending, pos, buf, probs, groups,
                                                       _R_GROUP, before, busy, g, count)
            seen = 0
            for q in range(k0, k1):
                v = order[q]
                m = miss[f, v]
                if not (groups and (count == 0 or (q == k1 - 1 and seen == 0))):  # else implied
                    low, rng, cache, pending, pos = _enc_bit(low, rng, cache, pending, pos, buf, probs,
                                                             _R_MISS + 3 * was[v] + now[a[v]] + now[b[v]], m)
                now[v] = m
                seen += m
                if m:
                    nz = 0
                    for i in range(3):
                        r = values[k, i]
                        low, rng, cache, pending, pos = _enc_int(low, rng, cache, pending, pos, buf, probs,
                                                                 _R_ZERO + 3 * i + nz, _R_SIGN + i,
                                                                 _R_MAG + _K * i, _R_ESC, r)
                        nz += 1 if r != 0 and nz < 2 else 0
                    k += 1
        was, now = now, was
        before, busy = busy, before
    return _finish(low, cache, pending, pos, buf)


@njit(cache=True, nogil=True)
def _decode_corrections(data, frames, order, a, b, count, groups, flat, values):  # pragma: no cover
    """Fill flat (frame-major index f n + v) and values (count, 3); False when the stream is damaged
    or holds a different number of corrections."""
    n = len(order)
    probs = np.full(_R_SIZE, _HALF, np.int64)
    rng, code, pos = _decoder(data)
    was = np.zeros(n + 1, np.int64)
    now = np.zeros(n + 1, np.int64)
    size = _GROUP if groups else max(n, 1)
    before = np.zeros(n // size + 1, np.int64)
    busy = np.zeros(n // size + 1, np.int64)
    k = 0
    for f in range(frames):
        for g in range(busy.size):
            k0, k1 = g * size, min(g * size + size, n)
            if groups:
                rng, code, pos, any_miss = _dec_bit(rng, code, pos, data, probs,
                                                    _group_context(_R_GROUP, before, busy, g))
                if not any_miss:
                    busy[g] = 0
                    for q in range(k0, k1):
                        now[order[q]] = 0
                    continue
            seen = 0
            for q in range(k0, k1):
                v = order[q]
                m = 1
                if not (groups and q == k1 - 1 and seen == 0):
                    rng, code, pos, m = _dec_bit(rng, code, pos, data, probs,
                                                 _R_MISS + 3 * was[v] + now[a[v]] + now[b[v]])
                now[v] = m
                seen += m
                if m:
                    if k == count:
                        return False
                    nz = 0
                    for i in range(3):
                        rng, code, pos, r, damaged = _dec_int(rng, code, pos, data, probs,
                                                              _R_ZERO + 3 * i + nz, _R_SIGN + i,
                                                              _R_MAG + _K * i, _R_ESC)
                        if damaged:
                            return False
                        values[k, i] = r
                        nz += 1 if r != 0 and nz < 2 else 0
                    flat[k] = f * n + v
                    k += 1
            busy[g] = seen
        was, now = now, was
        before, busy = busy, before
    return k == count and _read_all(pos, data)


def encode_corrections(flat: np.ndarray, values: np.ndarray, frames: int, pred: Predictors,
                       groups: bool = True) -> bytes:
    """Range-code corrections at increasing flat indices f n + v (values (count, 3) ints); with groups
    (version 4), one decision before each _GROUP vertices says whether any of them has one."""
    n = len(pred.order)
    miss = np.zeros((frames, n), np.int64)
    miss.reshape(-1)[flat] = 1
    rank = np.empty(n, np.int64)
    rank[pred.order] = np.arange(n)
    f, v = np.divmod(flat, max(n, 1))
    coding = np.lexsort((rank[v], f))  # the decoder meets the corrections frame by frame in pred order
    return _encode_corrections(miss, np.ascontiguousarray(values[coding], np.int64), pred.order,
                               pred.a, pred.b, groups).tobytes()


def decode_corrections(data: bytes, frames: int, count: int, pred: Predictors,
                       groups: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
    """Inverse of encode_corrections: (flat indices increasing, values (count, 3)); None when damaged."""
    flat = np.zeros(count, np.int64)
    values = np.zeros((count, 3), np.int64)
    if not _decode_corrections(_padded(data), frames, pred.order, pred.a, pred.b, count, groups,
                               flat, values):
        return None
    sort = np.argsort(flat, kind="stable")
    return flat[sort], values[sort]
