"""Landmarks of a standing body (z up, facing -y, left = +x) from horizontal slices.

Tape-measure conventions: a girth is the convex hull perimeter of the torso outline; the waist
is the smallest torso girth between hip and bust, the hip the largest between crotch and waist,
the bust the largest between waist and armpit, the neck the smallest above the shoulders.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from efabric.avatar.body import BodySection
from efabric.avatar.sections import polar_profile, slice_segments

HAND_LENGTH = 0.108  # of stature: wrist crease to fingertip (anthropometric average)
SHOULDER_REACH = 0.5  # of the fingertip's reach from the axis: a shoulder farther out is the hand
N_SLICES = 240


def torso_section(vertices: np.ndarray, faces: np.ndarray, z: float, centre: np.ndarray) -> BodySection:
    """The torso outline at height z seen from `centre` (arms held away are left out)."""
    seg = slice_segments(vertices, faces, z)
    if len(seg) == 0:
        raise ValueError(f"no body at height {z:.3f} m")
    phi, r = polar_profile(seg, centre, n_angles=180)
    ok = np.isfinite(r)
    if ok.sum() < 3:
        raise ValueError(f"no closed torso outline around the centre at height {z:.3f} m")
    pts = centre + np.column_stack([r[ok] * np.cos(phi[ok]), r[ok] * np.sin(phi[ok])])
    return section_of_outline(pts, z)


def section_of_outline(points: np.ndarray, z: float) -> BodySection:
    """Girth (convex hull perimeter), bounding centre and semi-axes of a 2D outline at height z."""
    try:
        girth = float(ConvexHull(points).area)  # in 2D qhull's "area" is the perimeter
    except QhullError as exc:
        raise ValueError(f"degenerate outline at height {z:.3f} m") from exc
    lo, hi = points.min(axis=0), points.max(axis=0)
    return BodySection(float(z), (lo + hi) / 2, (hi - lo) / 2, girth)


def _ray_crossings(seg: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Distances along a 2D ray from `origin` at which it crosses the segments, sorted."""
    p = seg[:, 0] - origin
    e = seg[:, 1] - seg[:, 0]
    den = direction[0] * e[:, 1] - direction[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]) / den
        s = (p[:, 0] * direction[1] - p[:, 1] * direction[0]) / den
    hit = (np.abs(den) > 1e-15) & (s >= 0) & (s < 1) & (r > 0)
    return np.sort(r[hit])


def detect_landmarks(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[dict[str, np.ndarray], dict[str, BodySection]]:
    """Named landmarks (points, m) and torso sections of a standing body; ValueError if not found."""
    v = np.asarray(vertices, dtype=float)
    z0, height = float(v[:, 2].min()), float(np.ptp(v[:, 2]))
    cx = float((v[:, 0].min() + v[:, 0].max()) / 2)
    mid = slice_segments(v, faces, z0 + 0.6 * height).reshape(-1, 2)
    core = mid[np.abs(mid[:, 0] - cx) < 0.05 * height]
    if len(core) == 0:
        raise ValueError("no torso at 60 % of the height")
    centre = np.array([cx, (core[:, 1].min() + core[:, 1].max()) / 2])
    zs = z0 + height * np.linspace(0.02, 0.98, N_SLICES)
    inside = np.zeros(N_SLICES, dtype=bool)
    reach = np.full((N_SLICES, 2), np.nan)  # first crossing towards +x and -x
    count = np.zeros((N_SLICES, 2), dtype=np.int64)
    for k, z in enumerate(zs):
        seg = slice_segments(v, faces, float(z))
        for side, d in enumerate((1.0, -1.0)):
            hits = _ray_crossings(seg, centre, np.array([d, 0.0]))
            if side == 0:
                inside[k] = len(hits) % 2 == 1
            count[k, side] = len(hits)
            if len(hits):
                reach[k, side] = hits[0]

    def girth(k: int) -> float:
        try:
            return torso_section(v, faces, float(zs[k]), centre).girth
        except ValueError:
            return np.nan

    body = np.flatnonzero(inside & (zs < z0 + 0.7 * height))
    if len(body) == 0:
        raise ValueError("the body's vertical axis is never inside the mesh")
    outside_below = np.flatnonzero(~inside[: body[-1]] & (zs[: body[-1]] < z0 + 0.6 * height))
    k_crotch = int(outside_below[-1]) + 1 if len(outside_below) else int(body[0])
    # The arm joins the torso where the sideways ray stops crossing the arm separately (A-pose)
    # or where the first crossing jumps outwards (T-pose).
    with np.errstate(invalid="ignore"):
        merged = ((count[1:] == 1) & (count[:-1] >= 3)) | (reach[1:] > 1.25 * reach[:-1])
    merged &= (zs[1:] > zs[k_crotch] + 0.1 * height)[:, None]
    if not merged[:, 0].any() or not merged[:, 1].any():
        raise ValueError("no armpit found (arms must be held away from the torso)")
    k_armpit = 1 + int(max(np.argmax(merged[:, 0]), np.argmax(merged[:, 1])))
    girths = np.array([girth(k) if k_crotch <= k <= N_SLICES - 1 else np.nan for k in range(N_SLICES)])

    def extreme(lo: int, hi: int, pick) -> int:
        window = girths[lo : max(hi, lo + 1)]
        if np.all(np.isnan(window)):
            raise ValueError(f"no torso girth between {zs[lo]:.3f} and {zs[min(hi, N_SLICES - 1)]:.3f} m")
        return lo + int(pick(window))

    span = k_armpit - k_crotch
    k_hip = extreme(k_crotch + 1, k_crotch + int(0.35 * span), np.nanargmax)
    k_waist = extreme(k_hip + int(0.1 * span), (k_hip + k_armpit) // 2 + int(0.1 * span), np.nanargmin)
    k_bust = extreme(k_waist + 1, k_armpit - int(0.1 * span), np.nanargmax)
    k_top = int(np.searchsorted(zs, z0 + 0.95 * height))
    k_neck = extreme(k_armpit + int(0.2 * span), k_top, np.nanargmin)
    sections = {
        name: torso_section(v, faces, float(zs[k]), centre)
        for name, k in (("hip", k_hip), ("waist", k_waist), ("bust", k_bust), ("neck", k_neck))
    }
    marks = {name: np.array([*s.centre, s.z]) for name, s in sections.items()}
    marks["crotch"] = np.array([*centre, zs[k_crotch]])
    marks["armpit"] = np.array([*centre, zs[k_armpit]])
    marks["head_top"] = np.array([*centre, z0 + height])
    neck_half = sections["neck"].semi_axes[0]
    # the torso's side just below the armpit: the arm, where a slice crosses it, lies farther out
    torso_reach = np.nanmin(reach[max(k_armpit - 6, 0):max(k_armpit, 1)], axis=0)
    for k, (sign, name) in enumerate(((1.0, "left"), (-1.0, "right"))):
        side = v[sign * (v[:, 0] - cx) > neck_half]
        tip = side[np.argmax(sign * (side[:, 0] - cx))]
        marks[f"shoulder_{name}"] = _shoulder(side, tip, sign, cx, marks["neck"][2], float(torso_reach[k]))
        marks[f"wrist_{name}"] = _wrist(side, tip, marks[f"shoulder_{name}"], height)
        marks[f"ankle_{name}"] = _ankle(v, faces, sign, cx, z0, height)
    return marks, sections


def _shoulder(side: np.ndarray, tip: np.ndarray, sign: float, cx: float, z_neck: float,
              torso_reach: float) -> np.ndarray:
    """The convex corner of the frontal outline's top between the neck and the fingertip; where
    there is none on the inner half of that stretch (a T-pose: the outline turns up from the
    neck's slope into the level arm), the outline's top above the torso's side just below the
    armpit (`torso_reach` m from the axis)."""
    top = side[side[:, 2] < z_neck]
    x = sign * (top[:, 0] - cx)
    bins = np.linspace(x.min(), sign * (tip[0] - cx), 41)
    k = np.clip(np.digitize(x, bins) - 1, 0, 39)
    best = np.full(40, -1)
    for i in np.argsort(top[:, 2]):
        best[k[i]] = i
    outline = top[best[best >= 0]]
    a = outline[0, [0, 2]]
    chord = tip[[0, 2]] - a
    rel = outline[:, [0, 2]] - a
    above = sign * (chord[0] * rel[:, 1] - chord[1] * rel[:, 0])
    corner = outline[int(np.argmax(above))]
    if sign * (corner[0] - cx) <= SHOULDER_REACH * sign * (tip[0] - cx) or not np.isfinite(torso_reach):
        return corner
    return outline[int(np.argmin(np.abs(sign * (outline[:, 0] - cx) - torso_reach)))]


def _wrist(side: np.ndarray, tip: np.ndarray, shoulder: np.ndarray, height: float) -> np.ndarray:
    """Centre of the arm's vertices one hand length from the fingertip, towards the shoulder."""
    axis = (shoulder - tip) / np.linalg.norm(shoulder - tip)
    rel = side - tip
    along = rel @ axis
    across = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    ring = side[(np.abs(along - HAND_LENGTH * height) < 0.01 * height) & (across < 0.05 * height)]
    return ring.mean(axis=0) if len(ring) else tip + HAND_LENGTH * height * axis


def _ankle(v: np.ndarray, faces: np.ndarray, sign: float, cx: float, z0: float, height: float) -> np.ndarray:
    """Centre of the thinnest leg section between 3 % and 12 % of the height on one side."""
    best = (np.inf, None)
    for z in z0 + height * np.linspace(0.03, 0.12, 19):
        pts = slice_segments(v, faces, float(z)).reshape(-1, 2)
        pts = pts[sign * (pts[:, 0] - cx) > 0]
        if len(pts) < 3:
            continue
        try:
            s = section_of_outline(pts, float(z))
        except ValueError:
            continue
        if s.girth < best[0]:
            best = (s.girth, np.array([*s.centre, z]))
    if best[1] is None:
        raise ValueError("no legs found near the floor")
    return best[1]
