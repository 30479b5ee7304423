"""efabric's own parametric drafting of the bundled sample garments from body measurements (metres).

A straight or A-line skirt (front, back, waistband) and a sleeveless shift dress (front, back).
Pieces are drafted whole (no fold), centred on x = 0 with the hem on y = 0 and the grain along +y.
Seams join ranges that end at corners and have equal lengths (side seams are translates of each
other; the waistband is cut to the waist lengths), so they survive corner-preserving regularisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.polyline import arc_lengths, bezier, resample
from efabric.patterns.seams import BoundaryRange, Seam


@dataclass(frozen=True)
class Measurements:
    """Body measurements and drafting choices, metres; the defaults fit the default female avatar
    (efabric.avatar.parametric.female(): bust 0.92, waist 0.74, hip 1.00, about EU 40)."""

    bust: float = 0.92
    waist: float = 0.74
    hip: float = 1.00
    waist_to_hip: float = 0.15  # the default avatar's hip (widest hull girth) is 15 cm below its waist
    skirt_length: float = 0.60  # waist to hem
    shoulder_to_waist: float = 0.42  # neck point at the shoulder to waist, vertically
    dress_length: float = 0.95  # neck point at the shoulder to hem
    neck_width: float = 0.16  # between the two neck points
    shoulder_length: float = 0.12  # neck point to shoulder tip
    shoulder_slope_deg: float = 20.0
    # neck point to underarm, vertically: the default avatar's armpit is 19.3 cm under its neck
    # point, and a sleeveless armhole sits 3-4 cm below the armpit (at 21 cm the underarm corners
    # lay in the arm root, and the side seams closed through it: docs/dressing.md)
    armhole_depth: float = 0.24
    front_neck_depth: float = 0.08
    back_neck_depth: float = 0.02
    # ease for cloth resting 4 mm off the skin: 2 pi 4 mm = 2.5 cm of girth already
    ease_bust: float = 0.12
    ease_waist: float = 0.04  # the dress adds 0.08 (a shift is loose)
    ease_hip: float = 0.08
    flare: float = 0.06  # hem wider than the hip per side seam (0 gives a straight skirt)
    waistband_height: float = 0.035
    front_back_offset: float = 0.01  # front quarter wider, back narrower, at every height
    spacing: float = 0.02  # target distance between outline vertices

    def check(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise PatternError(f"must be a finite non-negative length, got {value!r}", item=name)
        if self.spacing <= 0:
            raise PatternError("must be positive", item="spacing")
        if self.hip + self.ease_hip < self.waist + self.ease_waist:
            raise PatternError("hip (with ease) smaller than waist: cannot draft the side curve", item="hip")


def _n(length: float, spacing: float) -> int:
    return max(1, math.ceil(length / spacing - 1e-9))


def _line(a, b, spacing: float) -> np.ndarray:
    """Points from a to b inclusive at about `spacing`."""
    t = np.linspace(0.0, 1.0, _n(math.dist(a, b), spacing) + 1)[:, None]
    return (1 - t) * np.asarray(a, float) + t * np.asarray(b, float)


def _resample(dense: np.ndarray, spacing: float) -> np.ndarray:
    """Equal-arc-length points along a dense polyline at about `spacing`, ends kept."""
    return resample(dense, _n(float(arc_lengths(dense)[-1]), spacing))


def _bezier(p0, p1, p2, p3, spacing: float) -> np.ndarray:
    return _resample(bezier(np.array([p0, p1, p2, p3], dtype=float), 400), spacing)


def _loop(parts: list[np.ndarray]) -> tuple[np.ndarray, list[int]]:
    """Close consecutive parts (each ending where the next starts) into one outline; the outline
    index where each part starts."""
    starts, pts = [], []
    for part in parts:
        starts.append(len(pts))
        pts.extend(part[:-1])
    return np.array(pts), starts


def _mirror(side: np.ndarray) -> np.ndarray:
    """The left side (walked downwards) from the right side (walked upwards)."""
    return (side * [-1.0, 1.0])[::-1]


def _grain_line(height: float) -> np.ndarray:
    return np.array([[0.0, 0.3 * height], [0.0, 0.7 * height]])


def _side_seams(front: str, fc: dict, back: str, bc: dict, lo: str, hi: str, name: str) -> list[Seam]:
    """The right and left seams joining a front and a back between corners `lo` and `hi`.

    The front's +x side meets the back's -x side (both pieces are seen from outside), each range
    walking from `lo` to `hi`: with the index on the front's right, against it on its left.
    """
    return [
        Seam(
            BoundaryRange(front, fc[f"{lo}_r"], fc[f"{hi}_r"], 1),
            BoundaryRange(back, bc[f"{lo}_l"], bc[f"{hi}_l"], -1),
            f"{name}_right",
        ),
        Seam(
            BoundaryRange(front, fc[f"{lo}_l"], fc[f"{hi}_l"], -1),
            BoundaryRange(back, bc[f"{lo}_r"], bc[f"{hi}_r"], 1),
            f"{name}_left",
        ),
    ]


def _skirt_side(m: Measurements, hip_half: float) -> np.ndarray:
    """Right side seam from hem to waist: straight (or flared) below the hip, a tangent-continuous
    cubic from the hip to the waist taking in the waist suppression."""
    L, d = m.skirt_length, m.waist_to_hip
    take_in = ((m.hip + m.ease_hip) - (m.waist + m.ease_waist)) / 4.0
    hem = np.array([hip_half + m.flare, 0.0])
    hip = np.array([hip_half, L - d])
    waist = np.array([hip_half - take_in, L])
    lower = _line(hem, hip, m.spacing)
    up = (hip - hem) / np.linalg.norm(hip - hem)
    upper = _bezier(hip, hip + up * d / 2.0, waist - np.array([0.0, d / 4.0]), waist, m.spacing)
    return np.concatenate([lower, upper[1:]])


def _skirt_panel(name: str, m: Measurements, hip_half: float, category: str) -> tuple[Piece, dict[str, int]]:
    side = _skirt_side(m, hip_half)
    hem = _line(side[0] * [-1.0, 1.0], side[0], m.spacing)
    waist = _line(side[-1], side[-1] * [-1.0, 1.0], m.spacing)
    outline, (hem_l, hem_r, waist_r, waist_l) = _loop([hem, side, waist, _mirror(side)])
    corners = {"hem_l": hem_l, "hem_r": hem_r, "waist_r": waist_r, "waist_l": waist_l}
    piece = Piece(
        name=name,
        outline=outline,
        grain_line=_grain_line(m.skirt_length),
        corners=tuple(sorted(corners.values())),
        category=category,
    )
    return piece, corners


def skirt(measurements: Measurements | None = None) -> tuple[Pattern, list[Seam]]:
    """A-line skirt (straight with flare = 0): front, back and waistband; side, waist and
    waistband-closing seams. The waistband's top edge vertices are its belt points."""
    m = measurements or Measurements()
    m.check()
    quarter = (m.hip + m.ease_hip) / 4.0
    front, fc = _skirt_panel("skirt_front", m, quarter + m.front_back_offset, "FRONT")
    back, bc = _skirt_panel("skirt_back", m, quarter - m.front_back_offset, "BACK")
    front_waist = 2.0 * float(front.outline[fc["waist_r"], 0])
    back_waist = 2.0 * float(back.outline[bc["waist_r"], 0])
    h = m.waistband_height
    total = front_waist + back_waist
    band, (b0, b_split, b_right, b_top_r, b_top_l) = _loop(
        [
            _line((0.0, 0.0), (front_waist, 0.0), m.spacing),
            _line((front_waist, 0.0), (total, 0.0), m.spacing),
            _line((total, 0.0), (total, h), m.spacing),
            _line((total, h), (0.0, h), m.spacing),
            _line((0.0, h), (0.0, 0.0), m.spacing),
        ]
    )
    waistband = Piece(
        name="waistband",
        outline=band,
        grain_line=_grain_line(h),
        corners=(b0, b_split, b_right, b_top_r, b_top_l),
        category="WAISTBAND",
        belt_points=tuple(range(b_top_r, b_top_l + 1)),
    )
    seams = [
        *_side_seams("skirt_front", fc, "skirt_back", bc, "hem", "waist", "side"),
        Seam(
            BoundaryRange("waistband", b0, b_split, 1),
            BoundaryRange("skirt_front", fc["waist_l"], fc["waist_r"], -1),
            "waist_front",
        ),
        Seam(
            BoundaryRange("waistband", b_split, b_right, 1),
            BoundaryRange("skirt_back", bc["waist_l"], bc["waist_r"], -1),
            "waist_back",
        ),
        Seam(
            BoundaryRange("waistband", b_right, b_top_r, 1),
            BoundaryRange("waistband", b0, b_top_l, -1),
            "waistband_close",
        ),
    ]
    return Pattern([front, back, waistband], source="efabric.patterns.samples.skirt"), seams


def _dress_panel(
    name: str, m: Measurements, offset: float, neck_depth: float, category: str
) -> tuple[Piece, dict[str, int]]:
    H = m.dress_length
    y_waist, y_under = H - m.shoulder_to_waist, H - m.armhole_depth
    y_hip = y_waist - m.waist_to_hip
    hip = (m.hip + m.ease_hip) / 4.0 + offset
    waist = (m.waist + m.ease_waist + 0.08) / 4.0 + offset
    bust = (m.bust + m.ease_bust) / 4.0 + offset
    knots_y = np.array([0.0, y_hip, y_waist, y_under])
    side_x = PchipInterpolator(knots_y, np.array([hip + m.flare / 2.0, hip, waist, bust]))
    ys_low, ys_up = np.linspace(0.0, y_waist, 400), np.linspace(y_waist, y_under, 400)
    side_low = _resample(np.column_stack([side_x(ys_low), ys_low]), m.spacing)
    side_up = _resample(np.column_stack([side_x(ys_up), ys_up]), m.spacing)
    slope = math.radians(m.shoulder_slope_deg)
    neck = np.array([m.neck_width / 2.0, H])
    tip = neck + m.shoulder_length * np.array([math.cos(slope), -math.sin(slope)])
    under = side_up[-1]
    armhole = _bezier(under, under - [0.06, 0.0], tip + [-0.01, -0.08], tip, m.spacing)
    shoulder = _line(tip, neck, m.spacing)
    t = np.linspace(0.0, math.pi, 400)
    neckline = _resample(np.column_stack([neck[0] * np.cos(t), H - neck_depth * np.sin(t)]), m.spacing)
    hem = _line(side_low[0] * [-1.0, 1.0], side_low[0], m.spacing)
    right_top = [side_low, side_up, armhole, shoulder]
    left_top = [_mirror(p) for p in reversed(right_top)]
    outline, idx = _loop([hem, *right_top, neckline, *left_top])
    names = [
        "hem_l",
        "hem_r",
        "waist_r",
        "under_r",
        "tip_r",
        "neck_r",
        "neck_l",
        "tip_l",
        "under_l",
        "waist_l",
    ]
    corners = dict(zip(names, idx, strict=True))
    piece = Piece(
        name=name,
        outline=outline,
        grain_line=_grain_line(H),
        corners=tuple(sorted(idx)),
        category=category,
        belt_points=(corners["waist_r"], corners["waist_l"]),
    )
    return piece, corners


def dress(measurements: Measurements | None = None) -> tuple[Pattern, list[Seam]]:
    """Sleeveless shift dress: front and back, side and shoulder seams; the side-seam waist
    vertices are belt points."""
    m = measurements or Measurements()
    m.check()
    front, f = _dress_panel("dress_front", m, m.front_back_offset, m.front_neck_depth, "FRONT")
    back, b = _dress_panel("dress_back", m, -m.front_back_offset, m.back_neck_depth, "BACK")
    seams = [
        *_side_seams("dress_front", f, "dress_back", b, "hem", "under", "side"),
        *_side_seams("dress_front", f, "dress_back", b, "tip", "neck", "shoulder"),
    ]
    return Pattern([front, back], source="efabric.patterns.samples.dress"), seams
