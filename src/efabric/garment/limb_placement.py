"""Pieces wrapped around an arm or a leg: sleeves and trouser legs.

The piece's grain runs down the limb axis from its top (the sleeve cap, the trouser waist) at a
landmark; each row across the grain is bent onto the ellipse fitted to the limb's section at its
station (avatar.limbs), arc length kept, centred on the slot's side of the limb, the ellipse
grown where the row is wider so that a whole piece's edges (`left_arm`) meet on the far side and
a half piece (`left_arm_front`) covers its half. A trouser leg's half piece (`left_leg_front`) is
spread over exactly its half of the leg, and above the crotch over its quarter of the pelvis (the
torso ellipse), so that the side seams, inseams and crotch seams start closed.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.spatial import cKDTree

from efabric.avatar.limbs import Limb, LimbSections, find_limb
from efabric.errors import ConfigError
from efabric.garment.body_profile import SLOT_FRONT, Ellipse, _semi_axes, torso_profile
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import inside_mask

LIMB_SIDES = ("", "_front", "_back")
LIMB_SLOTS = tuple(f"{side}_{limb}{face}" for limb in ("arm", "leg") for side in ("left", "right")
                   for face in LIMB_SIDES)
DEFAULT_LANDMARK = {"arm": "shoulder_{side}", "leg": "waist"}
TIP = 0.97  # of the root-to-wrist/ankle length: the last station whose section is the limb's
WINDOW = 0.03  # m along the axis: each station's ellipse holds the sections this close
MID_GAP = 0.005  # m between a trouser leg and the body's mid plane, between the thighs
BLEND = (0.02, 0.06)  # m below and above the crotch over which a trouser row goes from leg to pelvis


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
    # past the wrist the hand is no part of the arm: its last section is kept; a trouser hem
    # goes round the foot
    last = np.inf if limb.name.endswith("leg") else TIP * limb.length
    outlines = [sections.outline(s) for s in np.minimum(stations, last)]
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
    # a trouser leg's half pieces each cover exactly half of the ellipse, so that front and back
    # meet at the leg's sides (side seam and inseam) whatever their widths: a row narrower than
    # half the ellipse (the hip's half-pelvis section) is spread over it
    spread = fraction < 1.0 and limb.name.endswith("leg")
    ellipses, scales = [], []
    for (a, b), c, width in zip(ab, centres, hi - lo, strict=True):
        e = Ellipse((float(c[0]), float(c[1])), float(a), float(b))
        need = max(girth, width / fraction)
        ellipses.append(e.grown(need) if e.perimeter < need else e)
        scales.append(fraction * ellipses[-1].perimeter / width if spread and width > 0 else 1.0)
    rows = [_limb_row(e, theta0, scale, 0.5 * (a + b)) for e, scale, a, b
            in zip(ellipses, scales, lo, hi, strict=True)]
    # each node between its two rows; the piece's +x walks clockwise in (u, v) so that its
    # counter-clockwise outline faces away from the axis
    t = np.clip((y[0] - p[:, 1]) / step, 0.0, len(y) - 1.0)
    k = np.minimum(t.astype(int), len(y) - 2) if len(y) > 1 else np.zeros(len(p), dtype=int)
    w = t - k if len(y) > 1 else np.zeros(len(p))
    s = s_top + (y[0] - p[:, 1])
    if spread:  # above the crotch a trouser piece covers its quarter of the pelvis, not of a leg
        world = _pelvis_rows([_on_limb(limb, row) for row in rows], limb, avatar, slot, stations, lo, hi,
                             clearance)
        x = _between_rows(world, k, w, p[:, 0], s)
    else:
        x = limb.world(np.column_stack([_between_rows(rows, k, w, p[:, 0], s), s]))
    if limb.name.endswith("leg"):  # the crotch: a leg's piece stays on its own side of the body,
        # MID_GAP off the mid plane so that the two legs' inner sides do not lie in one plane
        centre = float(avatar.landmarks["crotch"][0])
        sign = 1.0 if limb.name.startswith("left") else -1.0
        x[:, 0] = centre + sign * np.maximum(sign * (x[:, 0] - centre), MID_GAP)
    inside = inside_mask(x, avatar.vertices, avatar.faces)
    if inside.any():  # where the limb meets the torso (armpit, crotch) the ellipse may cut the body
        body = BodyCollider(avatar.vertices, avatar.faces, thickness=0.5 * clearance)
        x[inside] = body.project_out(x[inside])[0]
    return x


def _between_rows(rows: list, k: np.ndarray, w: np.ndarray, px: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Each node's point between rows k and k + 1 (weights 1 - w, w) of the row maps (piece x,
    station s) -> points."""
    out = None
    for level in np.unique(k):  # placement time only: a loop over the rows
        at = k == level
        for j, weight in ((level, 1.0 - w[at]), (min(level + 1, len(rows) - 1), w[at])):
            value = rows[j](px[at], s[at])
            out = np.zeros((len(px), value.shape[1])) if out is None else out
            out[at] += weight[:, None] * value
    return out


def _limb_row(e: Ellipse, theta0: float, scale: float, mid: float):
    """A row's map (piece x, station s) -> (u, v) on the limb ellipse `e`: arc length `scale`
    times the offset from the row's middle `mid`, clockwise from theta0."""
    def place(px: np.ndarray, s: np.ndarray) -> np.ndarray:
        return e.point(e.angle_at_arc(theta0, scale * (mid - px)))
    return place


def _on_limb(limb: Limb, row):
    """A (u, v) row map as world points at the nodes' stations."""
    def place(px: np.ndarray, s: np.ndarray) -> np.ndarray:
        return limb.world(np.column_stack([row(px, s), s]))
    return place


def _pelvis_rows(rows: list, limb: Limb, avatar, slot: str, stations: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, clearance: float) -> list:
    """The rows of a trouser half piece from just below the crotch landmark up moved onto the torso
    ellipse at their height (legs held inside it below the hip; BLEND: the way there), spread over
    the quarter from the centre front or back to the side, so that left and right meet on the mid
    line (the crotch seams) and front and back at the sides."""
    marks = avatar.landmarks
    z = np.array([limb.world(np.array([[0.0, 0.0, st]]))[0, 2] for st in stations])
    # from the leg's ellipse at BLEND[0] m below the crotch to the pelvis' at BLEND[1] above
    share = np.clip((z - float(marks["crotch"][2]) + BLEND[0]) / (BLEND[0] + BLEND[1]), 0.0, 1.0)
    above = share > 0.0
    if not above.any():
        return rows
    centre = np.mean([np.asarray(marks[m], dtype=float)[:2] for m in ("waist", "hip") if m in marks]
                     or [np.asarray(marks["crotch"], dtype=float)[:2]], axis=0)
    hold = {"hold_below": float(marks["hip"][2])} if "hip" in marks else {}
    profile = torso_profile(avatar.vertices, avatar.faces, centre, float(z[above].min()),
                            float(z[above].max()), clearance, **hold)
    front, left = slot.endswith("_front"), limb.name.startswith("left")
    theta0 = SLOT_FRONT if front else -SLOT_FRONT
    # the row's end on the mid line; piece +x runs counter-clockwise seen from above, front or back
    anchor = lo if front == left else hi
    out = list(rows)
    for j in np.flatnonzero(above):
        e = profile.ellipse(int(np.clip(np.searchsorted(profile.z, z[j]), 0, len(profile.z) - 1)))
        width = float(hi[j] - lo[j])
        if 0.25 * e.perimeter < width:
            e = e.grown(4.0 * width)
        scale = 0.25 * e.perimeter / width if width > 0 else 1.0
        pelvis = _pelvis_row(e, theta0, scale, float(anchor[j]), float(z[j]))
        out[j] = _blend(rows[j], pelvis, float(share[j]))
    return out


def _blend(leg, pelvis, share: float):
    """A row's map between its place on the leg and on the pelvis: `share` (0-1) of the way."""
    if share >= 1.0:
        return pelvis

    def place(px: np.ndarray, s: np.ndarray) -> np.ndarray:
        return (1.0 - share) * leg(px, s) + share * pelvis(px, s)
    return place


def _pelvis_row(e: Ellipse, theta0: float, scale: float, anchor: float, z: float):
    """A row's map (piece x, station s) -> world points on the torso ellipse `e` at height z: arc
    `scale` times the offset from `anchor` (the mid-line end), counter-clockwise from theta0."""
    def place(px: np.ndarray, s: np.ndarray) -> np.ndarray:
        xy = e.point(e.angle_at_arc(theta0, scale * (px - anchor)))
        return np.column_stack([xy, np.full(len(px), z)])
    return place
