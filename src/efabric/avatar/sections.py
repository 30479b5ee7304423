"""Horizontal cross-sections of a body mesh: the cut segments and the torso outline seen from its axis."""

from __future__ import annotations

import numpy as np


def slice_segments(vertices: np.ndarray, faces: np.ndarray, z: float) -> np.ndarray:
    """Segments (k, 2, 2) where the plane at height z cuts the mesh (x, y of each end)."""
    tri = vertices[faces]
    d = tri[:, :, 2] - z
    above = d > 0
    cut = above.any(axis=1) & (~above).any(axis=1)
    tri, d, above = tri[cut], d[cut], above[cut]
    # the lone vertex is the one whose side differs from the other two
    lone = np.where(above.sum(axis=1) == 1, np.argmax(above, axis=1), np.argmin(above, axis=1))
    idx = np.arange(len(tri))
    ends = []
    for k in (1, 2):
        other = (lone + k) % 3
        t = d[idx, lone] / (d[idx, lone] - d[idx, other])
        p = tri[idx, lone] + t[:, None] * (tri[idx, other] - tri[idx, lone])
        ends.append(p[:, :2])
    return np.stack(ends, axis=1)


def polar_profile(
    segments: np.ndarray, centre: np.ndarray, n_angles: int = 72
) -> tuple[np.ndarray, np.ndarray]:
    """First crossing radius r(phi) of rays from `centre` with the segments (the torso, not the arms).

    Returns (angles, radii); radii are nan where a ray crosses nothing.
    """
    phi = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    direction = np.column_stack([np.cos(phi), np.sin(phi)])
    p = segments[:, 0] - centre
    e = segments[:, 1] - segments[:, 0]
    # solve centre + r * dir = seg0 + s * e for (r, s)
    den = direction[:, None, 0] * e[None, :, 1] - direction[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (p[None, :, 0] * e[None, :, 1] - p[None, :, 1] * e[None, :, 0]) / den
        s = (p[None, :, 0] * direction[:, None, 1] - p[None, :, 1] * direction[:, None, 0]) / den
    hit = (np.abs(den) > 1e-15) & (s >= 0) & (s <= 1) & (r > 0)
    radii = np.where(hit, r, np.inf).min(axis=1)
    return phi, np.where(np.isfinite(radii), radii, np.nan)
