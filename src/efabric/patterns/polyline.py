"""Open polylines and curves: Bezier evaluation and resampling at equal arc length."""

from __future__ import annotations

from math import comb

import numpy as np


def bezier(control: np.ndarray, samples: int) -> np.ndarray:
    """`samples` points of the Bezier curve with these (k, 2) control points, t evenly in [0, 1]
    (Bernstein form: sum_i C(n, i) (1 - t)^(n - i) t^i P_i, n = k - 1)."""
    p = np.asarray(control, dtype=float)
    n = len(p) - 1
    t = np.linspace(0.0, 1.0, samples)[:, None]
    return sum(comb(n, i) * (1 - t) ** (n - i) * t**i * p[i] for i in range(n + 1))


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def resample(points: np.ndarray, segments: int) -> np.ndarray:
    """segments + 1 points at equal arc length along a polyline; the end points are kept exactly."""
    s = arc_lengths(points)
    u = np.linspace(0.0, s[-1], segments + 1)
    out = np.column_stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])])
    out[0], out[-1] = points[0], points[-1]
    return out
