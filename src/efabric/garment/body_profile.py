"""Ellipses fitted around a body's torso with a clearance, for placing pieces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def enclosing_ellipse(
    vertices: np.ndarray, faces: np.ndarray, z_low: float, z_high: float, centre: np.ndarray,
    clearance: float, n_slices: int = 12,
) -> Ellipse:
    """Axis-aligned ellipse around the torso between two heights, enlarged by `clearance` (m).

    The torso outline at each height is the first crossing of rays from `centre`, so arms held
    away from the body are left out; the ellipse is scaled until every outline point is inside.
    """
    points = []
    for z in np.linspace(z_low, z_high, n_slices):
        seg = slice_segments(vertices, faces, float(z))
        if len(seg) == 0:
            continue
        phi, r = polar_profile(seg, centre)
        ok = np.isfinite(r)
        points.append(np.column_stack([r[ok] * np.cos(phi[ok]), r[ok] * np.sin(phi[ok])]))
    if not points:
        return Ellipse((float(centre[0]), float(centre[1])), clearance, clearance)
    pts = np.concatenate(points)
    a = max(np.abs(pts[:, 0]).max(), 1e-3)
    b = max(np.abs(pts[:, 1]).max(), 1e-3)
    scale = np.sqrt(((pts[:, 0] / a) ** 2 + (pts[:, 1] / b) ** 2).max())
    return Ellipse((float(centre[0]), float(centre[1])), scale * a + clearance, scale * b + clearance)
