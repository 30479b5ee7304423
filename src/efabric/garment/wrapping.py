"""Pieces already laid out in 3D (GarmentCode's own placement, explicit transforms) bent around
the body part they lie over: an arm when the piece lies beyond that side's shoulder, else the torso.

The torso pieces are wrapped together (`placement.wrap_around_body` with their joint extent, so
that front and back stay on their own halves); an arm piece is bent onto a cylinder about the
arm's axis (`avatar.limbs.find_limb`), the way the torso pieces are bent onto the torso ellipses.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from efabric.avatar.limbs import Limb, LimbSections, find_limb
from efabric.errors import ConfigError
from efabric.garment.body_profile import torso_profile
from efabric.garment.placement import WRAP_EASE, _body_axis, wrap_around_body

STATION = 0.01  # m between the arm sections a wrap samples
WINDOW = 0.03  # m along the arm over which the cylinder holds the widest section and piece row
NARROW = 0.25  # share of the clearance a sleeve about as wide as the arm may come down to


def arm_of(points: np.ndarray, avatar) -> str | None:
    """The arm ("left_arm", "right_arm") a placed piece (n, 3) lies along, or None: its centroid is
    farther from the body's mid plane than that side's shoulder landmark (sleeves do, bodices not)."""
    marks = avatar.landmarks
    if "neck" not in marks:
        return None
    mid = float(marks["neck"][0])
    cx = float(np.mean(points[:, 0])) - mid
    side = "left" if cx > 0 else "right"
    shoulder, wrist = marks.get(f"shoulder_{side}"), marks.get(f"wrist_{side}")
    if shoulder is None or wrist is None:
        return None
    return f"{side}_arm" if abs(cx) > abs(float(shoulder[0]) - mid) else None


def _band_extent(s: np.ndarray, u: np.ndarray, stations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest u of the points in each STATION band of s, widened over WINDOW along
    the axis, bands without points interpolated from their neighbours."""
    band = np.clip(np.round((s - stations[0]) / STATION).astype(np.int64), 0, len(stations) - 1)
    lo, hi = np.full(len(stations), np.inf), np.full(len(stations), -np.inf)
    np.minimum.at(lo, band, u)
    np.maximum.at(hi, band, u)
    seen = np.isfinite(lo)
    lo = np.interp(stations, stations[seen], lo[seen])
    hi = np.interp(stations, stations[seen], hi[seen])
    size = 2 * int(round(0.5 * WINDOW / STATION)) + 1
    return minimum_filter1d(lo, size, mode="nearest"), maximum_filter1d(hi, size, mode="nearest")


def _oblique(points: np.ndarray, limb: Limb, depth: np.ndarray) -> np.ndarray:
    """Coordinates (u, w, s) of points = root + u crown + w depth + s axis: the station and the
    offset across the limb read in the pieces' own planes (depth: their normal), so that partners
    laid one behind the other (GarmentCode's front and back) share them."""
    frame = np.column_stack([limb.u, depth, limb.axis])
    return np.linalg.solve(frame, (np.asarray(points, dtype=float) - limb.root).T).T


def _along_axis(piece: tuple[np.ndarray, np.ndarray], extent: tuple[np.ndarray, np.ndarray]):
    """(u, s) of a piece and of the pieces' extent turned in their plane about the extent's middle
    so that the extent's middle line (a least-squares line through the band middles) runs along
    the limb's axis: a sleeve drawn at another angle than the arm (GarmentCode's A-pose for a
    body whose arm hangs steeper or flatter) is laid along it, rigidly."""
    eu, es = extent
    stations = np.arange(es.min(), es.max() + STATION, STATION)
    lo, hi = _band_extent(es, eu, stations)
    slope, _ = np.polyfit(stations, 0.5 * (lo + hi), 1)
    pivot = np.array([float(np.mean(eu)), float(np.mean(es))])
    c, sn = 1.0 / np.hypot(1.0, slope), slope / np.hypot(1.0, slope)

    def turned(u: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        du, ds = u - pivot[0], s - pivot[1]
        return pivot[0] + c * du - sn * ds, pivot[1] + sn * du + c * ds

    return turned(*piece), turned(*extent)


def wrap_around_limb(points: np.ndarray, avatar, limb: Limb, clearance: float,
                     extent: np.ndarray | None = None, depth: np.ndarray | None = None,
                     ease: float = WRAP_EASE) -> np.ndarray:
    """A piece laid out in a plane beside a limb (n, 3) bent onto a tube along its axis: each point
    keeps its station s along the axis, and its offset in the crown direction u from the middle of
    the pieces' extent at that station becomes arc length from the side (front or back) the piece
    lies on, the direction of +u kept. The pieces are first turned in their plane so that their
    middle line runs along the axis (`_along_axis`), and the tube follows that line moved across
    the limb onto the axis (a sleeve raised with its bodice, or laid out for another body, goes
    round the arm all the same). Its radius at a station is 2 ease / pi times the half extent, so
    that a quarter turn takes `ease` times it (front and back pieces stay on their own halves,
    their edges meeting at the crown and under the limb), but at least the limb's section there
    plus NARROW x `clearance` (a sleeve about as wide as the arm is bent closer than the
    clearance, so that its seams start nearly closed). `extent`: the world points of all the pieces wrapped
    together (default: these); `depth`: the direction the pieces are laid apart in, their planes'
    normal (default: across the limb, v)."""
    depth = limb.v if depth is None else np.asarray(depth, dtype=float)
    u, w, s = _oblique(points, limb, depth).T
    eu, _, es = _oblique(points if extent is None else extent, limb, depth).T
    (u, s), (eu, es) = _along_axis((u, s), (eu, es))
    stations = np.arange(min(s.min(), es.min()) - STATION, max(s.max(), es.max()) + 2 * STATION, STATION)
    lo, hi = _band_extent(es, eu, stations)
    middle, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    centre = middle - middle.mean()
    sections = LimbSections(avatar, limb)
    body = np.array([np.hypot(o[:, 0] - c, o[:, 1]).max(initial=0.0)
                     for o, c in zip(map(sections.outline, stations), centre, strict=True)])
    radius = np.maximum(body + NARROW * clearance, 2.0 * ease / np.pi * half)
    r, m, c = (np.interp(s, stations, f) for f in (radius, middle, centre))
    phi = (u - m) / r
    side = 1.0 if float(np.mean(w)) * float(depth @ limb.v) >= 0.0 else -1.0
    return limb.world(np.column_stack([c + r * np.sin(phi), side * r * np.cos(phi), s]))


def wrap_pieces(points: Mapping[str, np.ndarray], clearance: Mapping[str, float],
                avatar) -> dict[str, np.ndarray]:
    """Placed pieces (name -> (n, 3)) bent around the body at their clearances (m): those along an
    arm (`arm_of`) around that arm, the others around the torso together."""
    arms = {name: arm_of(x, avatar) for name, x in points.items()}
    limbs = {}
    for name in sorted({a for a in arms.values() if a}):
        try:
            limbs[name] = find_limb(avatar, name)
        except ConfigError:  # no arm found along the landmarks: its pieces go round the torso
            pass
    torso = [name for name, arm in arms.items() if arm not in limbs]
    extent = _extent(np.concatenate([points[n] for n in torso])) if torso else None
    together = {a: [points[n] for n in points if arms[n] == a] for a in limbs}
    depth = {a: _mean_normal(pieces) for a, pieces in together.items()}
    out = {}
    for name, x in points.items():
        if name in torso:
            out[name] = wrap_around_body(x, avatar, clearance[name], extent)
        else:
            arm = arms[name]
            wrapped = wrap_around_limb(x, avatar, limbs[arm], clearance[name], np.concatenate(together[arm]),
                                       depth[arm])
            out[name] = off_torso(wrapped, avatar, clearance[name])
    return out


def _mean_normal(pieces: list[np.ndarray]) -> np.ndarray:
    """The unit mean of the pieces' plane normals (least-squares planes, signs made to agree)."""
    normals = [np.linalg.svd(p - p.mean(axis=0), full_matrices=False)[2][2] for p in pieces]
    total = sum(n if n @ normals[0] >= 0 else -n for n in normals)
    return total / np.linalg.norm(total)


def off_torso(points: np.ndarray, avatar, clearance: float) -> np.ndarray:
    """Points below the armpit landmark that lie inside the torso's ellipse at their height (an arm
    cylinder's underside beside the chest) moved out to it, horizontally from the body's axis."""
    x = np.array(points, dtype=float)
    low = x[:, 2] < float(avatar.landmarks["armpit"][2]) if "armpit" in avatar.landmarks else []
    if not np.any(low):
        return x
    centre = _body_axis(avatar, float(x[low, 2].mean()))
    z = x[low, 2]
    profile = torso_profile(avatar.vertices, avatar.faces, centre, float(z.min()), float(z.max()), clearance)
    k = np.clip(np.searchsorted(profile.z, z), 0, len(profile.z) - 1)
    d = x[low, :2] - centre
    scale = np.hypot(d[:, 0] / profile.a[k], d[:, 1] / profile.b[k])  # < 1 inside the ellipse
    moved = np.where((scale < 1.0)[:, None], centre + d / np.maximum(scale, 1e-9)[:, None], x[low, :2])
    x[np.flatnonzero(low), :2] = moved
    return x


def _extent(points: np.ndarray, step: float = 0.01) -> np.ndarray:
    """Rows (z, x_low, x_high): the x extent of 3D points in bands `step` m high."""
    band = np.floor(points[:, 2] / step).astype(np.int64)
    rows = [((b + 0.5) * step, float(points[band == b, 0].min()), float(points[band == b, 0].max()))
            for b in np.unique(band)]
    return np.array(rows)
