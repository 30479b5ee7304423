"""Ellipses fitted around a body's torso with a clearance, for placing pieces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d

from efabric.avatar.sections import polar_profile, slice_segments


@dataclass(frozen=True)
class Ellipse:
    """An ellipse around the vertical axis through `centre`: semi-axes a (along x) and b (along y)."""

    centre: tuple[float, float]
    a: float
    b: float

    def point(self, theta: np.ndarray) -> np.ndarray:
        return np.column_stack(
            [self.centre[0] + self.a * np.cos(theta), self.centre[1] + self.b * np.sin(theta)]
        )

    def normal(self, theta: np.ndarray) -> np.ndarray:
        n = np.column_stack([self.b * np.cos(theta), self.a * np.sin(theta)])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    @property
    def perimeter(self) -> float:
        """Ramanujan's second approximation of the perimeter, m (relative error < 1e-9 here)."""
        h = ((self.a - self.b) / (self.a + self.b)) ** 2
        return float(np.pi * (self.a + self.b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h))))

    def scaled(self, factor: float) -> Ellipse:
        return Ellipse(self.centre, factor * self.a, factor * self.b)

    def grown(self, perimeter: float) -> Ellipse:
        """The ellipse with both semi-axes enlarged by the same length to the given perimeter."""
        lo, hi = 0.0, perimeter / 4.0
        for _ in range(60):  # the perimeter grows monotonically with the added length
            mid = 0.5 * (lo + hi)
            short = Ellipse(self.centre, self.a + mid, self.b + mid).perimeter < perimeter
            lo, hi = (mid, hi) if short else (lo, mid)
        return Ellipse(self.centre, self.a + hi, self.b + hi)

    def angle_at_arc(self, theta0: float, arc: np.ndarray) -> np.ndarray:
        """Parameter angles reached by walking signed arc lengths `arc` (m) from theta0, CCW positive."""
        t = np.linspace(theta0 - 2 * np.pi, theta0 + 2 * np.pi, 4097)
        speed = np.hypot(self.a * np.sin(t), self.b * np.cos(t))
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
        s -= np.interp(theta0, t, s)
        return np.interp(arc, s, t)


def _outline(vertices: np.ndarray, faces: np.ndarray, z: float, centre: np.ndarray) -> np.ndarray:
    """Torso outline points at height z relative to `centre` (first ray crossings; may be empty)."""
    seg = slice_segments(vertices, faces, float(z))
    if len(seg) == 0:
        return np.zeros((0, 2))
    phi, r = polar_profile(seg, centre)
    ok = np.isfinite(r)
    return np.column_stack([r[ok] * np.cos(phi[ok]), r[ok] * np.sin(phi[ok])])


def _semi_axes(points: np.ndarray) -> tuple[float, float]:
    """Semi-axes of the axis-aligned ellipse about the origin with the points' aspect that holds them all."""
    a = max(np.abs(points[:, 0]).max(), 1e-3)
    b = max(np.abs(points[:, 1]).max(), 1e-3)
    scale = np.sqrt(((points[:, 0] / a) ** 2 + (points[:, 1] / b) ** 2).max())
    return float(scale * a), float(scale * b)


def enclosing_ellipse(
    vertices: np.ndarray, faces: np.ndarray, z_low: float, z_high: float, centre: np.ndarray,
    clearance: float, n_slices: int = 12,
) -> Ellipse:
    """Axis-aligned ellipse around the torso between two heights, enlarged by `clearance` (m).

    The torso outline at each height is the first crossing of rays from `centre`, so arms held
    away from the body are left out; the ellipse is scaled until every outline point is inside.
    """
    points = [_outline(vertices, faces, z, centre) for z in np.linspace(z_low, z_high, n_slices)]
    pts = np.concatenate(points)
    if not len(pts):
        return Ellipse((float(centre[0]), float(centre[1])), clearance, clearance)
    a, b = _semi_axes(pts)
    return Ellipse((float(centre[0]), float(centre[1])), a + clearance, b + clearance)


SLOT_FRONT = -0.5 * np.pi  # the front (-y) as an ellipse parameter angle


@dataclass(frozen=True)
class TorsoProfile:
    """Ellipses around the vertical axis through `centre` at ascending heights z (k,), semi-axes
    a (along x) and b (along y), each holding the torso outline at its height plus a clearance."""

    centre: tuple[float, float]
    z: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def ellipse(self, k: int) -> Ellipse:
        return Ellipse(self.centre, float(self.a[k]), float(self.b[k]))

    def holding(self, z: np.ndarray, reach: np.ndarray, ease: float) -> TorsoProfile:
        """The profile with each ellipse grown (both semi-axes by one length) until a quarter of it
        is `ease` times the largest `reach` (half widths, m, at heights z) within one level of its
        height, so that front and back pieces wrapped onto it stay on their own halves."""
        step = float(np.diff(self.z).max())
        a, b = self.a.copy(), self.b.copy()
        for k, level in enumerate(self.z):
            need = 4.0 * ease * float(reach[np.abs(z - level) <= step].max(initial=0.0))
            e = self.ellipse(k)
            if need > e.perimeter:
                e = e.grown(need)
                a[k], b[k] = e.a, e.b
        return TorsoProfile(self.centre, self.z, a, b)

    def wrap(self, points: np.ndarray, front: bool) -> np.ndarray:
        """Points (n, 3) bent onto the profile: each keeps its height, and its x offset from the
        axis becomes arc length on the ellipse at that height (interpolated between the two
        nearest ones) from the front (-y) or back (+y), the direction of +x kept."""
        p = np.asarray(points, dtype=float)
        s = (p[:, 0] - self.centre[0]) * (1.0 if front else -1.0)
        theta0 = SLOT_FRONT if front else -SLOT_FRONT
        k = np.clip(np.searchsorted(self.z, p[:, 2]) - 1, 0, len(self.z) - 2)
        w = np.clip((p[:, 2] - self.z[k]) / (self.z[k + 1] - self.z[k]), 0.0, 1.0)
        xy = np.zeros((len(p), 2))
        for level in np.unique(k):  # placement time only: a loop over the heights
            at = k == level
            for j, weight in ((level, 1.0 - w[at]), (level + 1, w[at])):
                e = self.ellipse(j)
                xy[at] += weight[:, None] * e.point(e.angle_at_arc(theta0, s[at]))
        return np.column_stack([xy, p[:, 2]])


def torso_profile(
    vertices: np.ndarray, faces: np.ndarray, centre: np.ndarray, z_low: float, z_high: float,
    clearance: float, *, hold_below: float | None = None, hold_above: float | None = None,
    step: float = 0.01, window: float = 0.02,
) -> TorsoProfile:
    """Torso ellipses every `step` m over [z_low, z_high] (widened to the hold heights).

    Below `hold_below` (the hip) an ellipse holds every outline from its height up to the hip, so
    the legs are inside it; above `hold_above` (the armpit) every outline from the armpit up, so
    the shoulders are; before that each height takes the largest semi-axes within `window` m.
    """
    lo = min(z_low, hold_below) if hold_below is not None else z_low
    hi = max(z_high, hold_above) if hold_above is not None else z_high
    z = np.arange(lo, max(hi, lo + step) + step, step)  # at least two heights
    outlines = [_outline(vertices, faces, h, centre) for h in z]
    ab = np.array([_semi_axes(o) if len(o) else (0.0, 0.0) for o in outlines])
    ab = maximum_filter1d(ab, 2 * int(round(0.5 * window / step)) + 1, axis=0, mode="nearest")
    if hold_below is not None:
        k = int(np.searchsorted(z, hold_below))
        ab[: k + 1] = np.maximum.accumulate(ab[: k + 1][::-1])[::-1]
    if hold_above is not None:
        k = int(np.searchsorted(z, hold_above))
        ab[k:] = np.maximum.accumulate(ab[k:])
    widest = np.maximum(ab, 1e-3) + clearance
    return TorsoProfile((float(centre[0]), float(centre[1])), z, widest[:, 0], widest[:, 1])
