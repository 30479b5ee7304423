"""Multi-level inverse periodised DWT along time for many signals at once, plus the trend (compiled).

The coefficients sit in one (padded frames, columns) float32 array in the usual in-place layout:
approximation, then the details from coarse to fine. Each level's output sample r is a short sum over
the coefficients whose PyWavelets `idwt(..., mode="periodization")` response reaches r; the sums run
in the same order as a scatter over coefficients k = 0, 1, ... (approximation tap, then detail tap),
so the result is bit for bit what that scatter gives. Columns are processed in blocks that stay in
cache through all levels, and column ranges can run in parallel threads (the kernel releases the GIL).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pywt
from numba import njit

_BLOCK = 512  # columns per block: (3 padded frames + 1) x 512 float32 of work (64-1024 tried)
_FUSED = 4  # terms added in one pass over a block row


@dataclass(frozen=True)
class SynthesisPlan:
    """Per level, for each output sample: its terms (0 approximation / 1 detail, coefficient, weight),
    in compressed rows; row_offset[j] is level j's first row (coarsest level first)."""

    levels: int
    padded: int
    row_offset: np.ndarray
    ptr: np.ndarray
    source: np.ndarray
    index: np.ndarray
    weight: np.ndarray


def _unit_responses(wavelet: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nonzero samples of the periodised single-level inverse DWT, at output length n, of a unit
    approximation and a unit detail coefficient 0; coefficient k gives the same shifted by 2k."""
    unit = np.zeros(n // 2)
    unit[0] = 1.0
    ra = pywt.idwt(unit, np.zeros_like(unit), wavelet, mode="periodization")
    rd = pywt.idwt(np.zeros_like(unit), unit, wavelet, mode="periodization")
    pa, pd = np.flatnonzero(ra), np.flatnonzero(rd)
    return pa, ra[pa].astype(np.float32), pd, rd[pd].astype(np.float32)


@lru_cache(maxsize=32)
def synthesis_plan(wavelet: str, levels: int, padded: int) -> SynthesisPlan:
    """The gather form of each level's scatter out[(p + 2k) mod n] += w c[k], terms kept in scatter order;
    each output sample's terms are padded to a multiple of _FUSED with zero terms (source 2)."""
    rows, ptr, terms = [0], [0], []
    for j in range(levels):
        n = padded >> (levels - 1 - j)
        pa, wa, pd, wd = _unit_responses(wavelet, n)
        k = np.arange(n // 2)
        # scatter order: coefficient k, then its approximation taps, then its detail taps
        r = np.concatenate([(pa[None] + 2 * k[:, None]) % n, (pd[None] + 2 * k[:, None]) % n], axis=1).ravel()
        src = np.concatenate([np.zeros((len(k), len(pa))), np.ones((len(k), len(pd)))], axis=1).ravel()
        kk = np.broadcast_to(k[:, None], (len(k), len(pa) + len(pd))).ravel()
        ww = np.concatenate([np.broadcast_to(wa, (len(k), len(pa))), np.broadcast_to(wd, (len(k), len(pd)))],
                            axis=1).ravel()
        by_row = np.argsort(r, kind="stable")
        count = np.bincount(r, minlength=n)
        room = -(-count // _FUSED) * _FUSED
        first, slot = np.cumsum(count) - count, np.cumsum(room) - room
        dest = slot[r[by_row]] + np.arange(len(r)) - first[r[by_row]]
        level = np.zeros((3, room.sum()))
        level[0] = 2.0
        level[:, dest] = src[by_row], kk[by_row], ww[by_row]
        terms.append(level)
        ptr.extend(ptr[-1] + np.cumsum(room))
        rows.append(rows[-1] + n)
    t = np.concatenate(terms, axis=1) if terms else np.zeros((3, 0))
    return SynthesisPlan(levels, padded, np.array(rows, np.int64), np.array(ptr, np.int64),
                         t[0].astype(np.int64), t[1].astype(np.int64), t[2].astype(np.float32))


@njit(cache=True, nogil=True)
def _synthesise_columns(coef, levels, row_offset, ptr, source, index, weight, base, slope, out, c0,
                        c1):  # pragma: no cover - compiled
    """Columns c0..c1 of out (F, C) = inverse DWT of coef (padded, C) + base + slope f / (F - 1). One
    work array holds the block's coefficients, two level buffers and a zero row, so that every term
    reads a work row; the terms of a sample are added _FUSED at a time, left to right."""
    m = coef.shape[0]
    n_frames = out.shape[0]
    work = np.zeros((3 * m + 1, _BLOCK), np.float32)  # coefficients, level buffer, level buffer, zeros
    offset = np.zeros(3, np.int64)
    offset[2] = 3 * m
    denom = np.float32(max(n_frames - 1, 1))
    for b0 in range(c0, c1, _BLOCK):
        width = min(_BLOCK, c1 - b0)
        for r in range(m):
            work[r, :width] = coef[r, b0:b0 + width]
        h = m >> levels
        done = 0  # where the finished level sits: the coefficients themselves when levels = 0
        for j in range(levels):
            target = m if j % 2 == 0 else 2 * m
            offset[0], offset[1] = done, h  # approximation rows of the coarser level, detail rows
            for r in range(n_frames if j == levels - 1 else 2 * h):
                g = row_offset[j] + r
                acc = work[target + r]
                acc[:] = 0.0
                for e in range(ptr[g], ptr[g + 1], _FUSED):
                    s0 = offset[source[e]] + index[e]
                    s1 = offset[source[e + 1]] + index[e + 1]
                    s2 = offset[source[e + 2]] + index[e + 2]
                    s3 = offset[source[e + 3]] + index[e + 3]
                    w0, w1, w2, w3 = weight[e], weight[e + 1], weight[e + 2], weight[e + 3]
                    for c in range(width):
                        acc[c] = (((acc[c] + w0 * work[s0, c]) + w1 * work[s1, c]) + w2 * work[s2, c]) + \
                            w3 * work[s3, c]
            done = target
            h *= 2
        for f in range(n_frames):
            t = np.float32(f) / denom
            for c in range(width):
                out[f, b0 + c] = work[done + f, c] + (base[b0 + c] + slope[b0 + c] * t)


def synthesise(coef: np.ndarray, plan: SynthesisPlan, base: np.ndarray, slope: np.ndarray, n_frames: int,
               threads: int = 1) -> np.ndarray:
    """(n_frames, C) float32: the inverse DWT of coef (padded, C) plus the straight line base + slope t,
    t = f / (n_frames - 1); with threads > 1 the column range is split over that many threads."""
    cols = coef.shape[1]
    out = np.empty((n_frames, cols), np.float32)
    args = (np.ascontiguousarray(coef, np.float32), plan.levels, plan.row_offset, plan.ptr, plan.source,
            plan.index, plan.weight, base, slope, out)
    cuts = np.linspace(0, -(-cols // _BLOCK), max(1, threads) + 1).round().astype(int) * _BLOCK
    ranges = [(int(a), min(int(b), cols)) for a, b in zip(cuts, cuts[1:], strict=False) if a < min(b, cols)]
    if len(ranges) <= 1:
        _synthesise_columns(*args, 0, cols)
        return out
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(ranges)) as pool:
        list(pool.map(lambda r: _synthesise_columns(*args, *r), ranges))
    return out
