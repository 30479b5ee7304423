"""Pieces positioned around the avatar before simulation (the paper did this in 3D Studio).

Automatic placement bends a flat piece onto an ellipse fitted around the body between the
piece's top and bottom heights, with a clearance; explicit 4x4 transforms are the alternative.
The body faces -y with z up, so the person's left is +x; pieces are drawn as seen from outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.errors import ConfigError
from efabric.garment.body_profile import enclosing_ellipse, torso_profile

WRAP_EASE = 1.05  # a quarter of the ellipse a wrapped piece is bent onto / its half width
SLOT_ANGLES = {"front": -np.pi / 2, "back": np.pi / 2, "left": 0.0, "right": np.pi}


@dataclass(frozen=True)
class Placement:
    """Where one piece goes: a slot (front/back/left/right/around) at a landmark, or a transform.

    An "around" piece (a waistband) wraps the body once, its anchor on the front.

    The piece's top (along its grain) sits `offset` m above landmark `height`; `clearance` is
    the gap between body and cloth; `anchor` is the piece x (grain frame) put on the slot, by
    default the middle of the piece; `girth` (m) is the least perimeter of the ellipse, so that
    pieces sharing it (a flared front and back) do not overlap; `transform` (4x4, metres)
    replaces the automatic placement, and with `wrap` the transformed piece is then bent around
    the body (`wrap_around_body`) at `clearance`; `extent` rows (z, x_low, x_high) are the
    horizontal extent of all the pieces wrapped together (default: this piece's own).
    """

    slot: str = "front"
    height: str = "waist"
    offset: float = 0.0
    clearance: float = 0.03
    transform: tuple[tuple[float, ...], ...] | None = None
    anchor: float | None = None
    girth: float = 0.0
    wrap: bool = False
    extent: tuple[tuple[float, float, float], ...] = ()


def grain_frame(points: np.ndarray, grain: tuple[float, float]) -> np.ndarray:
    """Piece coordinates rotated so that the grain (warp) direction points along +y."""
    gx, gy = grain
    # rotation taking (gx, gy) to (0, 1)
    return np.column_stack([gy * points[:, 0] - gx * points[:, 1], gx * points[:, 0] + gy * points[:, 1]])


def place_piece(points: np.ndarray, grain: tuple[float, float], placement: Placement, avatar) -> np.ndarray:
    """3D positions (n, 3) of a piece's 2D mesh nodes (n, 2) for `placement` around `avatar`.

    `avatar` needs `vertices`, `faces` and `landmarks` (name -> (3,) point).
    """
    p = grain_frame(np.asarray(points, dtype=float), grain)
    if placement.transform is not None:
        t = np.asarray(placement.transform, dtype=float)
        if t.shape != (4, 4):
            raise ConfigError("a placement transform must be a 4x4 matrix")
        h = np.column_stack([p, np.zeros(len(p)), np.ones(len(p))])
        x = (h @ t.T)[:, :3]
        if not placement.wrap:
            return x
        return wrap_around_body(x, avatar, placement.clearance, placement.extent or None)
    if placement.height not in avatar.landmarks:
        raise ConfigError(
            f"unknown landmark {placement.height!r} (avatar has: {', '.join(sorted(avatar.landmarks))})"
        )
    if placement.slot not in (*SLOT_ANGLES, "around"):
        raise ConfigError(f"unknown slot {placement.slot!r}: use front, back, left, right or around")
    landmark = np.asarray(avatar.landmarks[placement.height], dtype=float)
    top = p[:, 1].max()
    z = landmark[2] + placement.offset - (top - p[:, 1])
    centre = _body_axis(avatar, landmark[2])
    ellipse = enclosing_ellipse(
        avatar.vertices, avatar.faces, float(z.min()), float(z.max()), centre, placement.clearance
    )
    if ellipse.perimeter < placement.girth:
        ellipse = ellipse.grown(placement.girth)
    if placement.slot == "around":
        # a band wraps once: its ends meet when the ellipse's perimeter equals its length
        ellipse = ellipse.scaled(min(1.0, float(np.ptp(p[:, 0])) / ellipse.perimeter))
    theta0 = SLOT_ANGLES.get(placement.slot, SLOT_ANGLES["front"])
    anchor = 0.5 * (p[:, 0].min() + p[:, 0].max()) if placement.anchor is None else placement.anchor
    s = p[:, 0] - anchor
    theta = ellipse.angle_at_arc(theta0, s)
    xy = ellipse.point(theta)
    return np.column_stack([xy, z])


def wrap_around_body(
    points: np.ndarray, avatar, clearance: float, extent: np.ndarray | None = None
) -> np.ndarray:
    """A piece laid out in a plane before or behind the body (3D points, n x 3) bent around it:
    heights kept, each point's x offset from the body axis turned into arc length on the torso
    ellipse at its height, `clearance` m from the body (legs held inside the hip's ellipse below
    the hip landmark, shoulders inside the armpit's above the armpit landmark), the ellipse grown
    where the pieces are wider, so that front and back pieces do not overlap at the sides.
    `extent` rows (z, x_low, x_high): the horizontal extent of the pieces wrapped together
    (default: these points')."""
    x = np.asarray(points, dtype=float)
    z = x[:, 2]
    centre = _body_axis(avatar, float(z.mean()))
    marks = avatar.landmarks
    hold = {k: float(marks[m][2]) for k, m in (("hold_below", "hip"), ("hold_above", "armpit")) if m in marks}
    profile = torso_profile(avatar.vertices, avatar.faces, centre, float(z.min()), float(z.max()), clearance,
                            **hold)
    ext = x[:, [2, 0, 0]] if extent is None else np.asarray(extent, dtype=float).reshape(-1, 3)
    reach = np.maximum(ext[:, 2] - centre[0], centre[0] - ext[:, 1])
    return profile.holding(ext[:, 0], reach, WRAP_EASE).wrap(x, front=bool(x[:, 1].mean() < centre[1]))


def _body_axis(avatar, z: float) -> np.ndarray:
    """The (x, y) centre of the torso at height z: midpoint of the landmarks' x, y if given."""
    names = [k for k in ("neck", "waist", "hip") if k in avatar.landmarks]
    if names:
        pts = np.array([avatar.landmarks[k] for k in names], dtype=float)
        return pts[:, :2].mean(axis=0)
    return np.asarray(avatar.vertices, dtype=float)[:, :2].mean(axis=0)
