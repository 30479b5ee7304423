"""Pieces wrapped around an arm or a leg: sleeves and trouser legs.

The piece's grain runs down the limb axis from its top (the sleeve cap, the trouser waist) at a
landmark; each row across the grain is bent onto the ellipse fitted to the limb's section at its
station (avatar.limbs), arc length kept, centred on the slot's side of the limb, the ellipse
grown where the row is wider so that a whole piece's edges (`left_arm`) meet on the far side and
a half piece (`left_arm_front`) covers its half.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.spatial import cKDTree

from efabric.avatar.limbs import Limb, LimbSections, find_limb
from efabric.errors import ConfigError
from efabric.garment.body_profile import Ellipse, _semi_axes
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import inside_mask

LIMB_SIDES = ("", "_front", "_back")
LIMB_SLOTS = tuple(f"{side}_{limb}{face}" for limb in ("arm", "leg") for side in ("left", "right")
                   for face in LIMB_SIDES)
DEFAULT_LANDMARK = {"arm": "shoulder_{side}", "leg": "waist"}
TIP = 0.97  # of the root-to-wrist/ankle length: the last station whose section is the limb's
WINDOW = 0.03  # m along the axis: each station's ellipse holds the sections this close


def limb_of(slot: str) -> str:
    """The limb a slot wraps: left_arm_front -> left_arm."""
    return "_".join(slot.split("_")[:2])


def default_landmark(slot: str) -> str:
    side, kind = slot.split("_")[:2]
    return DEFAULT_LANDMARK[kind].format(side=side)


def _rows(p: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row heights y (k,) every `step` m from the piece's top down, and the piece's x extent
    (x_low, x_high) at each: the extreme nodes within a node spacing of the row."""
    spacing = float(np.median(cKDTree(p).query(p, k=2)[0][:, 1]))
    half = max(0.75 * spacing, 0.5 * step)
    top, bottom = p[:, 1].max(), p[:, 1].min()
    y = top - np.arange(0.0, top - bottom + step, step)
    lo, hi = np.empty(len(y)), np.empty(len(y))
    for k, level in enumerate(y):
        near = np.abs(p[:, 1] - level) <= half
        if not near.any():
            near = np.abs(p[:, 1] - level) <= np.abs(p[:, 1] - level).min()
        lo[k], hi[k] = p[near, 0].min(), p[near, 0].max()
    return y, lo, hi


def _crown_angle(limb: Limb, slot: str) -> float:
    """The ellipse angle the middle of the piece goes to: the crown (u) for a whole piece, the
    limb's front (-y) or back (+y) for a half piece."""
    if slot.endswith("_front"):
        return limb.angle_of(np.array([0.0, -1.0, 0.0]))
    if slot.endswith("_back"):
        return limb.angle_of(np.array([0.0, 1.0, 0.0]))
    return 0.0


def place_on_limb(p: np.ndarray, avatar, slot: str, landmark: str, offset: float, clearance: float,
                  rotation: float = 0.0, girth: float = 0.0, step: float = 0.01) -> np.ndarray:
    """3D positions (n, 3) of grain-frame piece nodes `p` (n, 2; grain along +y) wrapped around
    the limb of `slot`: the top `offset` m above (towards the root) the landmark's station, each
    row centred on the slot's side (turned by `rotation` degrees, right-handed about the axis from
    root to tip), on an ellipse `clearance` m off the limb, at least `girth` m round and at least
    the row's width (a half piece: twice its width), the piece's outside facing away."""
    limb = find_limb(avatar, limb_of(slot))
    sections = LimbSections(avatar, limb)
    y, lo, hi = _rows(p, step)
    s_top = limb.station(avatar.landmarks[landmark]) - offset
    stations = s_top + (y[0] - y)
    # past the wrist or ankle the hand or foot is no part of the limb: its last section is kept
    outlines = [sections.outline(s) for s in np.minimum(stations, TIP * limb.length)]
    centres = np.array([0.5 * (o.min(axis=0) + o.max(axis=0)) if len(o) >= 3 else (np.nan, np.nan)
                        for o in outlines])
    found = np.isfinite(centres[:, 0])
    if not found.any():
        raise ConfigError(f"the {limb.name} has no section between {stations.min():.3f} and "
                          f"{stations.max():.3f} m along its axis (placing a {slot} piece)")
    centres[~found] = centres[found][np.abs(np.flatnonzero(found)[None, :]
                                            - np.flatnonzero(~found)[:, None]).argmin(axis=1)]
    reach = int(round(0.5 * WINDOW / step))
    centres = uniform_filter1d(centres, 4 * reach + 1, axis=0, mode="nearest")
    ab = np.array([_semi_axes(o - c) if len(o) >= 3 else (0.0, 0.0)
                   for o, c in zip(outlines, centres, strict=True)])
    ab = maximum_filter1d(ab, 2 * reach + 1, axis=0, mode="nearest") + clearance
    fraction = 1.0 if limb_of(slot) == slot else 0.5
    theta0 = _crown_angle(limb, slot) + np.deg2rad(rotation)
    ellipses = []
    for (a, b), c, width in zip(ab, centres, hi - lo, strict=True):
        e = Ellipse((float(c[0]), float(c[1])), float(a), float(b))
        need = max(girth, width / fraction)
        ellipses.append(e.grown(need) if e.perimeter < need else e)
    # each node between its two rows; the piece's +x walks clockwise in (u, v) so that its
    # counter-clockwise outline faces away from the axis
    t = np.clip((y[0] - p[:, 1]) / step, 0.0, len(y) - 1.0)
    k = np.minimum(t.astype(int), len(y) - 2) if len(y) > 1 else np.zeros(len(p), dtype=int)
    w = t - k if len(y) > 1 else np.zeros(len(p))
    uv = np.zeros((len(p), 2))
    for level in np.unique(k):  # placement time only: a loop over the rows
        at = k == level
        for j, weight in ((level, 1.0 - w[at]), (min(level + 1, len(y) - 1), w[at])):
            mid = 0.5 * (lo[j] + hi[j])
            e = ellipses[j]
            uv[at] += weight[:, None] * e.point(e.angle_at_arc(theta0, mid - p[at, 0]))
    s = s_top + (y[0] - p[:, 1])
    x = limb.world(np.column_stack([uv, s]))
    if limb.name.endswith("leg"):  # the crotch: a leg's piece stays on its own side of the body
        centre = float(avatar.landmarks["crotch"][0])
        sign = 1.0 if limb.name.startswith("left") else -1.0
        x[:, 0] = centre + sign * np.maximum(sign * (x[:, 0] - centre), 0.0)
    inside = inside_mask(x, avatar.vertices, avatar.faces)
    if inside.any():  # where the limb meets the torso (armpit, crotch) the ellipse may cut the body
        body = BodyCollider(avatar.vertices, avatar.faces, thickness=0.5 * clearance)
        x[inside] = body.project_out(x[inside])[0]
    return x
