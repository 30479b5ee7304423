"""Lossless hierarchical temporal prediction of integer trajectories, coarse to fine (interpolating lifting).

Level 0 holds frames 0, S, 2S, ... (S = 2^L) as second differences. Level j >= 1 holds the frames at
odd multiples of h = S / 2^j, each predicted from frames of coarser levels: the 4-point cubic
(-1, 9, 9, -1) / 16 of its neighbours at -3h, -h, +h, +3h where all exist, else the midpoint of -h and
+h, else the linear extrapolation 2 q(-h) - q(-3h), else q(-h). Exact in integers (floor division),
so the decoder rebuilds the same predictions; a missing level decodes as its prediction alone.
"""

from __future__ import annotations

import numpy as np


def depth_for(n_frames: int, max_levels: int) -> int:
    """Number of levels above level 0: at most max_levels, and S = 2^L no longer than the animation."""
    return max(0, min(max_levels, int(n_frames - 1).bit_length() - 1)) if n_frames > 1 else 0


def level_frames(n_frames: int, levels: int) -> list[np.ndarray]:
    """Frame indices carried by each level, coarse to fine (together every frame exactly once)."""
    out = [np.arange(0, n_frames, 1 << levels)]
    out += [np.arange(1 << (levels - j), n_frames, 2 << (levels - j)) for j in range(1, levels + 1)]
    return out


def _predict(q: np.ndarray, frames: np.ndarray, h: int) -> np.ndarray:
    """Prediction of q[frames] (odd multiples of h) from the multiples of 2h (module docstring)."""
    last = len(q) - 1
    a = q[frames - h]
    b = q[np.minimum(frames + h, last)]
    a3 = q[np.maximum(frames - 3 * h, 0)]
    b3 = q[np.minimum(frames + 3 * h, last)]
    has_next = (frames + h <= last)[:, None, None]
    has_prev3 = (frames >= 3 * h)[:, None, None]
    cubic = has_next & has_prev3 & (frames + 3 * h <= last)[:, None, None]
    return np.where(cubic, (9 * (a + b) - a3 - b3 + 8) // 16,
                    np.where(has_next, (a + b) // 2, np.where(has_prev3, 2 * a - a3, a)))


def forward(q: np.ndarray, levels: int) -> list[np.ndarray]:
    """Integer frames (F, n, 3) -> prediction residuals per level, each (frames of the level, n, 3)."""
    frames = level_frames(len(q), levels)
    coarse = q[frames[0]]
    r0 = coarse.copy()
    r0[1:] -= coarse[:-1]
    r0[2:] -= coarse[1:-1] - coarse[:-2]
    return [r0] + [q[fr] - _predict(q, fr, 1 << (levels - j)) for j, fr in enumerate(frames[1:], 1)]


def inverse(res: list[np.ndarray | None], n_frames: int, levels: int, shape: tuple[int, ...]) -> np.ndarray:
    """Residuals per level (None = not received, taken as zero) -> integer frames (F, *shape)."""
    q = np.zeros((n_frames, *shape), np.int64)
    frames = level_frames(n_frames, levels)
    r0 = res[0]
    if r0 is not None and len(r0):
        q[frames[0][0]] = r0[0]
        q[frames[0][1:]] = r0[0] + np.cumsum(np.cumsum(r0[1:], axis=0), axis=0)
    for j, fr in enumerate(frames[1:], 1):
        pred = _predict(q, fr, 1 << (levels - j))
        q[fr] = pred if res[j] is None else pred + res[j]
    return q
