"""The avatar: a closed body mesh in metres (z up, facing -y) with named landmarks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from efabric.errors import EfabricError


class AvatarError(EfabricError):
    """A body mesh is unreadable or unusable as a collider (open, inconsistent, degenerate)."""


@dataclass(frozen=True)
class BodySection:
    """A horizontal torso section at height z: centre (x, y), semi-axes (along x, along y), girth.

    The girth is the tape-measure circumference (convex hull perimeter of the outline), m.
    """

    z: float
    centre: np.ndarray
    semi_axes: np.ndarray
    girth: float


@dataclass
class Avatar:
    """vertices (n, 3) m, faces (m, 3) outward counter-clockwise, landmarks name -> point (3,) m.

    `sections` holds the torso section at some landmarks (waist, hip, bust); `info` reports the
    usability check (boundary edges, fixes applied).
    """

    vertices: np.ndarray
    faces: np.ndarray
    landmarks: dict[str, np.ndarray] = field(default_factory=dict)
    sections: dict[str, BodySection] = field(default_factory=dict)
    source: str = ""
    info: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        height = float(np.ptp(self.vertices[:, 2])) if len(self.vertices) else 0.0
        return (f"Avatar({len(self.vertices)} vertices, {len(self.faces)} faces, {height:.3f} m tall, "
                f"landmarks {', '.join(self.landmarks)}{'; ' + self.source if self.source else ''})")

    @property
    def height(self) -> float:
        return float(np.ptp(self.vertices[:, 2]))

    @property
    def n_triangles(self) -> int:
        return len(self.faces)
