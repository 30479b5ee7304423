"""The project's own parametric body: a smooth, closed, A-posed human from six measurements.

Torso: superelliptic horizontal sections along z whose girths follow the measurements; limbs:
chains of tapered round cones; head, hands and feet: ellipsoids. The parts are blended by a
smooth minimum (Quilez's polynomial smin) into one signed field, sampled on a grid and extracted
by surface nets, then projected onto the zero level. Proportions are fractions of the height
from standard anthropometric tables (e.g. Drillis & Contini 1966). Metres, z up, facing -y.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit
from scipy.interpolate import PchipInterpolator

from efabric.avatar.body import Avatar, BodySection
from efabric.avatar.landmarks import torso_section
from efabric.avatar.surface_nets import surface_nets

TABLE_DZ = 1e-3  # m, resolution of the torso section lookup table


@dataclass(frozen=True)
class Measurements:
    """Body measurements in metres; girths are tape-measure circumferences, arm = acromion to wrist."""

    height: float = 1.68
    bust: float = 0.92
    waist: float = 0.74
    hip: float = 1.00
    inseam: float = 0.77
    arm_length: float = 0.57
    female: bool = True
    arm_angle_deg: float = 45.0  # A-pose: arms this far from vertical

    def __post_init__(self) -> None:
        if not 1.0 <= self.height <= 2.3:
            raise ValueError(f"height {self.height} m outside 1.0-2.3 m")
        if not self.waist < min(self.bust, self.hip):
            raise ValueError("the waist must be smaller than bust and hip")
        if not 0.38 * self.height <= self.inseam <= 0.53 * self.height:
            raise ValueError(f"inseam {self.inseam} m implausible for height {self.height} m")


def female() -> Measurements:
    """A mid-size adult woman (EN 13402 size 40-ish)."""
    return Measurements()


def male() -> Measurements:
    """A mid-size adult man."""
    return Measurements(height=1.78, bust=1.00, waist=0.86, hip=0.99, inseam=0.82, arm_length=0.61,
                        female=False)


# ---------------------------------------------------------------------------------------------
# the signed field


@njit(cache=True)
def _smin(a, b, k):
    """Polynomial smooth minimum (Quilez 2013): equals min(a, b) where |a - b| >= k."""
    if k <= 0.0:
        return min(a, b)
    h = max(k - abs(a - b), 0.0) / k
    return min(a, b) - h * h * k * 0.25


@njit(cache=True)
def _torso(p, z0, dz, table, z_bot, z_top, rho):
    """Distance-like value to the torso: superelliptic sections with rounded end caps."""
    n = table.shape[0]
    zc = min(max(p[2], z_bot), z_top)
    s = (zc - z0) / dz
    i = min(max(int(s), 0), n - 2)
    t = min(max(s - i, 0.0), 1.0)
    row = table[i] * (1.0 - t) + table[i + 1] * t
    a, bf, bb, ex, yc = row[0], row[1], row[2], row[3], row[4]
    x, y = p[0], p[1] - yc
    r = np.sqrt(x * x + y * y)
    if r < 1e-12:
        d2 = -min(a, bf, bb)
    else:
        b = bf if y < 0.0 else bb
        c, sn = abs(x) / r, abs(y) / r
        big = (c / a) ** ex + (sn / b) ** ex
        d2 = r - big ** (-1.0 / ex)
    # round the caps: distance to the slab shrunk by rho, combined with the section, minus rho
    qx = d2 + rho
    qz = max(z_bot - p[2], p[2] - z_top) + rho
    outside = np.sqrt(max(qx, 0.0) ** 2 + max(qz, 0.0) ** 2)
    return outside + min(max(qx, qz), 0.0) - rho


@njit(cache=True)
def _cone(p, a, b, ra, rb):
    ab = b - a
    t = min(max(((p - a) @ ab) / (ab @ ab), 0.0), 1.0)
    q = a + t * ab
    return np.sqrt(((p - q) ** 2).sum()) - (ra + t * (rb - ra))


@njit(cache=True)
def _ellipsoid(p, centre, axes, semi):
    """Quilez's ellipsoid bound; `axes` rows are the ellipsoid's unit axes."""
    q = axes @ (p - centre)
    k0 = np.sqrt(((q / semi) ** 2).sum())
    k1 = np.sqrt(((q / (semi * semi)) ** 2).sum())
    if k1 < 1e-12:
        return -semi.min()
    return k0 * (k0 - 1.0) / k1


@njit(cache=True)
def _field(points, z0, dz, table, z_bot, z_top, rho, cones, cone_part, ells, ell_part, part_k):
    """Signed field of the body at each point: negative inside."""
    out = np.empty(points.shape[0])
    n_parts = part_k.shape[0]
    for i in range(points.shape[0]):
        p = points[i]
        d = _torso(p, z0, dz, table, z_bot, z_top, rho)
        for part in range(n_parts):
            dp = 1e9
            for c in range(cones.shape[0]):
                if cone_part[c] == part:
                    dp = min(dp, _cone(p, cones[c, 0:3], cones[c, 3:6], cones[c, 6], cones[c, 7]))
            for e in range(ells.shape[0]):
                if ell_part[e] == part:
                    semi = ells[e, 12:15]
                    dp = _smin(dp, _ellipsoid(p, ells[e, 0:3], ells[e, 3:12].reshape(3, 3), semi),
                               ells[e, 15])
            d = _smin(d, dp, part_k[part])
        out[i] = d
    return out


# ---------------------------------------------------------------------------------------------
# the body plan


def _superellipse_perimeter(a: float, bf: float, bb: float, ex: float) -> float:
    theta = np.linspace(0.0, 2 * np.pi, 2049)
    c, s = np.cos(theta), np.sin(theta)
    b = np.where(s < 0.0, bf, bb)
    r = ((np.abs(c) / a) ** ex + (np.abs(s) / b) ** ex) ** (-1.0 / ex)
    pts = np.column_stack([r * c, r * s])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


@dataclass(frozen=True)
class BodyPlan:
    """Everything the field needs, plus the construction landmarks."""

    table: np.ndarray
    z0: float
    z_bot: float
    z_top: float
    rho: float
    cones: np.ndarray
    cone_part: np.ndarray
    ells: np.ndarray
    ell_part: np.ndarray
    part_k: np.ndarray
    landmarks: dict
    key_heights: dict

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """A box around every part of the body, m."""
        reach = np.abs(self.table[:, :3]).max()
        lo = [np.array([-reach, -reach, self.z_bot - self.rho])]
        hi = [np.array([reach, reach, self.z_top + self.rho])]
        for c in self.cones:
            lo.append(np.minimum(c[0:3], c[3:6]) - c[6:8].max())
            hi.append(np.maximum(c[0:3], c[3:6]) + c[6:8].max())
        for e in self.ells:
            lo.append(e[0:3] - e[12:15].max())
            hi.append(e[0:3] + e[12:15].max())
        return np.min(lo, axis=0), np.max(hi, axis=0)

    def field(self, points: np.ndarray) -> np.ndarray:
        return _field(np.ascontiguousarray(points, dtype=float), self.z0, TABLE_DZ, self.table,
                      self.z_bot, self.z_top, self.rho, self.cones, self.cone_part, self.ells,
                      self.ell_part, self.part_k)


def _frame(direction: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Orthonormal rows (direction, side, direction x side) for an ellipsoid."""
    d = direction / np.linalg.norm(direction)
    s = side - (side @ d) * d
    s /= np.linalg.norm(s)
    return np.array([d, s, np.cross(d, s)])


def body_plan(m: Measurements, girth_scale: dict | None = None, crotch_shift: float = 0.0) -> BodyPlan:
    """Lay out the torso sections, limbs and ellipsoids for measurements `m` (heights / H).

    girth_scale (section name -> factor) and crotch_shift (m) are the calibration corrections.
    """
    H = m.height
    scale = girth_scale or {}
    crotch = m.inseam + crotch_shift
    z = {"bottom": crotch - 0.01 * H, "hip": crotch + 0.05 * H, "waist": 0.62 * H,
         "bust": 0.72 * H, "armpit": 0.745 * H, "top": 0.845 * H}
    z["high_hip"] = 0.5 * (z["hip"] + z["waist"])
    z["underbust"] = 0.5 * (z["waist"] + z["bust"]) + 0.01 * H
    bust_front = 0.86 if m.female else 0.66
    # (height, girth or None, half-width if no girth, front depth / a, back depth / a, exponent, y centre)
    keys = [
        ("bottom", 0.88 * m.hip, None, 0.66, 0.74, 2.2, 0.0),
        ("hip", m.hip, None, 0.64, 0.80, 2.3, 0.004 * H),
        ("high_hip", 0.5 * (m.hip + m.waist) + 0.01, None, 0.66, 0.72, 2.2, 0.0),
        ("waist", m.waist, None, 0.70, 0.66, 2.2, 0.0),
        ("underbust", m.waist + 0.45 * (m.bust - m.waist), None, 0.70, 0.62, 2.3, 0.0),
        ("bust", m.bust, None, bust_front, 0.60, 2.4, 0.0),
        ("armpit", 0.97 * m.bust, None, 0.62, 0.62, 2.6, 0.0),
        ("top", None, 0.056 * H, 0.8, 0.8, 2.2, 0.0),
    ]
    rows = []
    for name, girth, half, bf, bb, ex, yc in keys:
        if girth is not None:
            a = girth * scale.get(name, 1.0) / _superellipse_perimeter(1.0, bf, bb, ex)
        else:
            a = half
        rows.append((z[name], a, a * bf, a * bb, ex, yc))
    rows = np.array(rows)
    sh = 0.107 * H if m.female else 0.118 * H  # acromion half-width
    shoulder_z = 0.818 * H
    # the section above the armpit narrows from the shoulder line to the neck
    extra = np.array([[0.78 * H, sh - 0.012 * H, 0.5 * (sh - 0.012 * H), 0.5 * (sh - 0.012 * H), 2.6, 0.0]])
    rows = np.concatenate([rows[:-1], extra, rows[-1:]])
    rows = rows[np.argsort(rows[:, 0])]
    zt = np.arange(z["bottom"], z["top"] + TABLE_DZ, TABLE_DZ)
    table = np.column_stack([PchipInterpolator(rows[:, 0], rows[:, k])(zt) for k in range(1, 6)])

    cones, cone_part, ells, ell_part = [], [], [], []
    marks: dict[str, np.ndarray] = {}
    alpha = np.radians(m.arm_angle_deg)
    for part, sign, name in ((0, 1.0, "left"), (1, -1.0, "right")):
        # legs: hip joint, knee, calf, ankle
        hipj = np.array([sign * 0.056 * H, 0.004 * H, crotch + 0.015 * H])
        knee = np.array([sign * 0.050 * H, 0.0, 0.285 * H])
        calf = np.array([sign * 0.047 * H, 0.006 * H, 0.215 * H])
        ankle = np.array([sign * 0.045 * H, 0.004 * H, 0.045 * H])
        for a, b, ra, rb in ((hipj, knee, 0.054, 0.034), (knee, calf, 0.034, 0.033),
                             (calf, ankle, 0.033, 0.021)):
            cones.append([*a, *b, ra * H, rb * H])
            cone_part.append(0)  # both legs in one part: a hard union, no web between the thighs
        foot_c = np.array([ankle[0], -0.04 * H, 0.024 * H])
        ells.append([*foot_c, *np.eye(3).ravel(), 0.030 * H, 0.078 * H, 0.024 * H, 0.01 * H])
        ell_part.append(0)
        marks[f"ankle_{name}"] = ankle
        # arms: shoulder joint, elbow, wrist; the hand is an ellipsoid flat towards the body
        joint = np.array([sign * (sh - 0.03 * H), 0.0, 0.805 * H])
        d = np.array([sign * np.sin(alpha), 0.0, -np.cos(alpha)])
        elbow = joint + 0.45 * m.arm_length * d
        wrist = joint + (m.arm_length - 0.01 * H) * d
        for a, b, ra, rb in ((joint, elbow, 0.029, 0.021), (elbow, wrist, 0.021, 0.0145)):
            cones.append([*a, *b, ra * H, rb * H])
            cone_part.append(1 + part)
        hand_c = wrist + 0.052 * H * d
        ells.append([*hand_c, *_frame(d, np.array([0.0, 1.0, 0.0])).ravel(),
                     0.052 * H, 0.021 * H, 0.016 * H, 0.015 * H])
        ell_part.append(1 + part)
        marks[f"wrist_{name}"] = wrist
        marks[f"shoulder_{name}"] = np.array([sign * sh, 0.0, shoulder_z])
    # neck and head
    neck_r = (0.33 if m.female else 0.38) / (2 * np.pi) * H / 1.7
    cones.append([0.0, 0.0, 0.80 * H, 0.0, -0.004 * H, 0.90 * H, neck_r, neck_r * 0.95])
    cone_part.append(3)
    head_semi = np.array([0.044, 0.056, 0.068]) * H
    ells.append([0.0, -0.008 * H, H - head_semi[2], *np.eye(3).ravel(), *head_semi, 0.015 * H])
    ell_part.append(3)
    marks["neck"] = np.array([0.0, 0.0, 0.86 * H])
    marks["head_top"] = np.array([0.0, -0.008 * H, H])
    marks["crotch"] = np.array([0.0, 0.0, crotch])
    marks["armpit"] = np.array([0.0, 0.0, z["armpit"]])
    for name in ("hip", "waist", "bust"):
        marks[name] = np.array([0.0, 0.0, z[name]])
    part_k = np.array([0.03, 0.03, 0.03, 0.02]) * H  # legs, left arm, right arm, head
    return BodyPlan(table, float(zt[0]), float(z["bottom"]), float(z["top"]), 0.04 * H,
                    np.array(cones, dtype=float), np.array(cone_part, dtype=np.int64),
                    np.array(ells, dtype=float), np.array(ell_part, dtype=np.int64), part_k, marks,
                    {k: float(v) for k, v in z.items()})


# ---------------------------------------------------------------------------------------------
# meshing


def _project(plan: BodyPlan, v: np.ndarray, steps: int = 3, eps: float = 1e-4) -> np.ndarray:
    """Newton steps along the numerical gradient onto the zero level of the field."""
    for _ in range(steps):
        f = plan.field(v)
        grad = np.column_stack([(plan.field(v + eps * e) - plan.field(v - eps * e)) / (2 * eps)
                                for e in np.eye(3)])
        g2 = np.maximum((grad**2).sum(axis=1), 1e-12)
        v = v - (f / g2)[:, None] * grad
    return v


def mesh_body(plan: BodyPlan, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample the field on a grid of `spacing` m and extract its zero level, projected onto it."""
    lo, hi = plan.bounds()
    v, f = _extract(plan, lo - 2 * spacing, hi + 2 * spacing, spacing)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    if not np.all(np.unique(edges, axis=0, return_counts=True)[1] == 2):
        raise ValueError("the body surface has features thinner than the grid; use a smaller spacing")
    return v, f


def _resolve_saddles(values: np.ndarray, origin: np.ndarray, spacing: float, plan: BodyPlan) -> None:
    """Remove ambiguous (checkerboard) grid faces, where surface nets would join four triangles
    at one edge: the field at the face centre decides whether the inside corners connect (the
    outside corners are moved just inside) or separate (the inside corners just outside)."""
    for _ in range(20):
        s = values < 0.0
        found = False
        for axis in range(3):
            u, w = [k for k in range(3) if k != axis]
            a = np.moveaxis(s, (u, w), (0, 1))
            c00, c10, c11, c01 = a[:-1, :-1], a[1:, :-1], a[1:, 1:], a[:-1, 1:]
            amb = (c00 == c11) & (c10 == c01) & (c00 != c10)
            if not amb.any():
                continue
            found = True
            idx = np.argwhere(amb)
            centre = np.zeros((len(idx), 3))
            centre[:, u] = idx[:, 0] + 0.5
            centre[:, w] = idx[:, 1] + 0.5
            centre[:, axis] = idx[:, 2]
            inside_centre = plan.field(origin + spacing * centre) < 0.0
            va = np.moveaxis(values, (u, w), (0, 1))
            for (i, j, k), join in zip(idx, inside_centre, strict=True):
                for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    corner_inside = va[i + di, j + dj, k] < 0.0
                    if corner_inside != join:
                        va[i + di, j + dj, k] = -1e-9 if join else 1e-9
        if not found:
            return


def _extract(plan: BodyPlan, lo: np.ndarray, hi: np.ndarray, spacing: float):
    lo = lo.copy()
    lo[2] = -2 * spacing
    shape = np.ceil((hi - lo) / spacing).astype(int) + 1
    axes = [lo[k] + spacing * np.arange(shape[k]) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # the floor: feet end at z = 0
    values = np.maximum(plan.field(grid), -grid[:, 2]).reshape(shape)
    _resolve_saddles(values, lo, spacing, plan)
    v, f = surface_nets(values, lo, spacing)
    below = v[:, 2] < 0.5 * spacing
    v[~below] = _project(plan, v[~below])
    v[below, 2] = np.maximum(v[below, 2], 0.0)
    return v, f


def generate_body(m: Measurements | None = None, *, spacing: float | None = None,
                  calibrate: bool = True) -> Avatar:
    """A closed body mesh with landmarks and measured torso sections for measurements `m`.

    calibrate: remesh once with the torso girths rescaled by target / measured, so that the
    mesh's tape-measure girths match the inputs (the blends and the meshing shift them slightly).
    """
    m = m or female()
    h = spacing or 0.016 * m.height / 1.7
    plan = body_plan(m)
    v, f = mesh_body(plan, h)
    targets = {"hip": m.hip, "waist": m.waist, "bust": m.bust}
    if calibrate:
        sections = _sections(v, f, plan)
        scale = {k: targets[k] / sections[k].girth for k in targets}
        plan = body_plan(m, scale, m.inseam - crotch_height(v, f))
        v, f = mesh_body(plan, h)
    sections = _sections(v, f, plan)
    landmarks = dict(plan.landmarks)
    landmarks["crotch"] = np.array([0.0, 0.0, crotch_height(v, f)])
    for name, s in sections.items():
        landmarks[name] = np.array([*s.centre, s.z])
    info = {"measurements": m, "targets": targets, "spacing": h}
    return Avatar(v, f, landmarks, sections, source=f"parametric {'female' if m.female else 'male'}",
                  info=info)


def crotch_height(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Where the vertical line x = y = 0 first enters the body from below (the crotch), m."""
    t = vertices[faces]
    a, b, c = t[:, 0, :2], t[:, 1, :2], t[:, 2, :2]
    den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        wa = ((b[:, 1] - c[:, 1]) * -c[:, 0] + (c[:, 0] - b[:, 0]) * -c[:, 1]) / den
        wb = ((c[:, 1] - a[:, 1]) * -c[:, 0] + (a[:, 0] - c[:, 0]) * -c[:, 1]) / den
    wc = 1.0 - wa - wb
    hit = (wa >= 0) & (wb >= 0) & (wc >= 0) & (np.abs(den) > 1e-15)
    z = wa * t[:, 0, 2] + wb * t[:, 1, 2] + wc * t[:, 2, 2]
    return float(z[hit].min())


def _sections(v, f, plan: BodyPlan) -> dict:
    return {k: torso_section(v, f, plan.key_heights[k], np.zeros(2)) for k in ("hip", "waist", "bust")}


PRESETS = {"female": female, "male": male}


def bundled_path(preset: str) -> Path:
    return Path(__file__).resolve().parents[1] / "data" / "avatars" / f"{preset}.npz"


def save_avatar_npz(avatar: Avatar, path: Path) -> None:
    """Store a body compactly: float32 vertices, int32 faces, landmarks and sections."""
    sections = {f"section_{k}": np.array([s.z, *s.centre, *s.semi_axes, s.girth])
                for k, s in avatar.sections.items()}
    marks = {f"landmark_{k}": np.asarray(p, dtype=float) for k, p in avatar.landmarks.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, vertices=avatar.vertices.astype(np.float32),
                        faces=avatar.faces.astype(np.int32), source=np.array(avatar.source),
                        **marks, **sections)


def load_avatar_npz(path: Path) -> Avatar:
    with np.load(path) as data:
        marks = {k[9:]: data[k] for k in data.files if k.startswith("landmark_")}
        sections = {k[8:]: BodySection(float(data[k][0]), data[k][1:3], data[k][3:5], float(data[k][5]))
                    for k in data.files if k.startswith("section_")}
        return Avatar(data["vertices"].astype(float), data["faces"].astype(np.int64), marks, sections,
                      source=str(data["source"]))


@lru_cache(maxsize=4)
def _cached(preset: str) -> Avatar:
    path = bundled_path(preset)
    return load_avatar_npz(path) if path.is_file() else generate_body(PRESETS[preset]())


def default_avatar(preset: str = "female") -> Avatar:
    """The bundled avatar ("female" or "male"): stored under efabric/data/avatars (made by
    `python -m efabric.avatar.parametric`), or generated deterministically if absent."""
    if preset not in PRESETS:
        raise ValueError(f"unknown avatar preset {preset!r} (female or male)")
    a = _cached(preset)
    return replace(a, vertices=a.vertices.copy(), faces=a.faces.copy(), landmarks=dict(a.landmarks))


if __name__ == "__main__":
    for name, preset in PRESETS.items():
        save_avatar_npz(generate_body(preset()), bundled_path(name))
