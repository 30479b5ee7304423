"""Arms and legs of a standing body (z up, facing -y, left = +x): an axis per limb fitted through
the centres of its cross-sections, and elliptical sections perpendicular to that axis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.avatar.sections import polar_profile, slice_segments
from efabric.errors import ConfigError

LIMBS = ("left_arm", "right_arm", "left_leg", "right_leg")
# the stretch of the root -> tip line whose section centres fix the axis (clear of torso and hand)
FIT_SPAN = {"arm": (0.4, 0.9), "leg": (0.15, 0.85)}
# a ray from the axis that runs farther than this times the limb's typical radius has left the limb
# (into the torso at the shoulder): its length is capped there
ARM_RAY_CAP = 1.6
GATHER = 0.05  # of stature: section points this close to the axis belong to the limb


@dataclass(frozen=True)
class Limb:
    """A limb's axis from `root` (s = 0: the shoulder landmark's projection, or the hip joint at the
    hip landmark's height) along unit `axis` to the wrist/ankle at s = `length` (m); `u` is the
    crown direction across the axis (arms: up, legs: outward), `v = axis x u`."""

    name: str
    root: np.ndarray
    axis: np.ndarray
    length: float
    u: np.ndarray
    v: np.ndarray

    @property
    def frame(self) -> np.ndarray:
        """Rows u, v, axis: world offsets from the root times frame.T are (u, v, s)."""
        return np.array([self.u, self.v, self.axis])

    def local(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=float) - self.root) @ self.frame.T

    def world(self, local: np.ndarray) -> np.ndarray:
        return self.root + np.asarray(local, dtype=float) @ self.frame

    def angle_of(self, direction: np.ndarray) -> float:
        """The ellipse parameter angle (about the axis, from u towards v) of a world direction."""
        d = np.asarray(direction, dtype=float)
        return float(np.arctan2(d @ self.v, d @ self.u))

    def station(self, point: np.ndarray) -> float:
        """The axis coordinate s (m from the root) of a point's projection."""
        return float((np.asarray(point, dtype=float) - self.root) @ self.axis)


def _side(name: str) -> float:
    return 1.0 if name.startswith("left") else -1.0


def _needed(name: str) -> tuple[str, str]:
    side = name.split("_")[0]
    return (f"shoulder_{side}", f"wrist_{side}") if name.endswith("arm") else ("crotch", f"ankle_{side}")


def _across(axis: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """`direction` made perpendicular to `axis` and unit."""
    d = direction - (direction @ axis) * axis
    n = np.linalg.norm(d)
    if n < 1e-6:
        raise ConfigError("a limb axis is parallel to its reference direction")
    return d / n


def _side_faces(avatar, sign: float) -> np.ndarray:
    """The body's faces with a vertex on one side of its mid plane (the other arm or leg left out)."""
    v, f = np.asarray(avatar.vertices, dtype=float), np.asarray(avatar.faces)
    cx = float(avatar.landmarks["neck"][0]) if "neck" in avatar.landmarks else float(v[:, 0].mean())
    return f[(sign * (v[f, 0] - cx) > 0).any(axis=1)]


def _section_centre(local: np.ndarray, faces: np.ndarray, s: float, near: float) -> np.ndarray | None:
    """Bounding-box centre (u, v) of the section points within `near` m of the axis at station s."""
    seg = slice_segments(local, faces, s).reshape(-1, 2)
    seg = seg[np.hypot(seg[:, 0], seg[:, 1]) < near]
    if len(seg) < 6:
        return None
    return 0.5 * (seg.min(axis=0) + seg.max(axis=0))


def find_limb(avatar, name: str) -> Limb:
    """The axis of `name` (left_arm, right_arm, left_leg, right_leg): from the shoulder landmark
    towards the wrist, or from the leg's section centre below the crotch to the ankle, refitted
    through the centres of sections perpendicular to it; ConfigError if landmarks are missing."""
    if name not in LIMBS:
        raise ConfigError(f"unknown limb {name!r}: use {', '.join(LIMBS)}")
    missing = [m for m in _needed(name) if m not in avatar.landmarks]
    if missing:
        raise ConfigError(f"the avatar has no {' or '.join(missing)} landmark, needed for the {name} "
                          f"(it has: {', '.join(sorted(avatar.landmarks)) or 'none'})")
    v = np.asarray(avatar.vertices, dtype=float)
    stature = float(np.ptp(v[:, 2]))
    sign = _side(name)
    faces = _side_faces(avatar, sign)
    marks = {k: np.asarray(x, dtype=float) for k, x in avatar.landmarks.items()}
    arm = name.endswith("arm")
    side = name.split("_")[0]
    if arm:
        start, tip = marks[f"shoulder_{side}"], marks[f"wrist_{side}"]
    else:
        tip = marks[f"ankle_{side}"]
        z = marks["crotch"][2] - 0.03 * stature
        pts = slice_segments(v, faces, z).reshape(-1, 2)
        pts = pts[sign * (pts[:, 0] - marks["crotch"][0]) > 0]
        if len(pts) < 6:
            raise ConfigError(f"no {name} section below the crotch at {z:.3f} m")
        start = np.array([*(0.5 * (pts.min(axis=0) + pts.max(axis=0))), z])
    axis = (tip - start) / np.linalg.norm(tip - start)
    root = start
    for _ in range(2):  # refit: section centres along the current axis, then a line through them
        u = _across(axis, np.array([0.0, 0.0, 1.0]) if arm else np.array([sign, 0.0, 0.0]))
        frame = np.array([u, np.cross(axis, u), axis])
        local = (v - root) @ frame.T
        length = float((tip - root) @ axis)
        lo, hi = FIT_SPAN["arm" if arm else "leg"]
        centres = [c3 for s in np.linspace(lo * length, hi * length, 12)
                   if (c := _section_centre(local, faces, float(s), GATHER * stature)) is not None
                   for c3 in [root + np.array([*c, s]) @ frame]]
        if len(centres) < 3:
            raise ConfigError(f"the {name} was not found along the line from its landmarks")
        c = np.array(centres)
        mean = c.mean(axis=0)
        fitted = np.linalg.svd(c - mean)[2][0]
        axis = fitted if fitted @ axis > 0 else -fitted
        anchor = marks[f"shoulder_{side}"] if arm else marks.get("hip", start)
        # the root: the axis point level with the hip (legs) or nearest the shoulder landmark (arms)
        root = mean + ((anchor - mean) @ axis if arm else (anchor[2] - mean[2]) / axis[2]) * axis
    u = _across(axis, np.array([0.0, 0.0, 1.0]) if arm else np.array([sign, 0.0, 0.0]))
    return Limb(name, root, axis, float((tip - root) @ axis), u, np.cross(axis, u))


class LimbSections:
    """Sections of one limb perpendicular to its axis, as outlines seen from the axis (first
    crossings of rays, so the torso beside an arm is left out; rays that leave an arm into the
    torso at the shoulder are capped at ARM_RAY_CAP times the arm's typical radius)."""

    N_RAYS = 72

    def __init__(self, avatar, limb: Limb):
        self.limb = limb
        self.local = limb.local(np.asarray(avatar.vertices, dtype=float))
        self.faces = _side_faces(avatar, _side(limb.name))
        self.cap = np.inf
        if limb.name.endswith("arm"):
            mid = [self._radii(float(s)) for s in np.linspace(0.4, 0.8, 5) * limb.length]
            self.cap = ARM_RAY_CAP * float(np.nanmedian([np.nanmax(r) for r in mid if np.isfinite(r).any()]))

    def _radii(self, s: float) -> np.ndarray:
        seg = slice_segments(self.local, self.faces, s)
        if not len(seg):
            return np.full(self.N_RAYS, np.nan)
        return polar_profile(seg, np.zeros(2), n_angles=self.N_RAYS)[1]

    def outline(self, s: float) -> np.ndarray:
        """Outline points (k, 2) in the limb's (u, v) plane at station s (m); may be empty."""
        r = np.minimum(self._radii(float(s)), self.cap)
        phi = np.linspace(0.0, 2 * np.pi, self.N_RAYS, endpoint=False)
        ok = np.isfinite(r)
        return np.column_stack([r[ok] * np.cos(phi[ok]), r[ok] * np.sin(phi[ok])])
