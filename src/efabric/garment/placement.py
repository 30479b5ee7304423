"""Pieces positioned around the avatar before simulation (the paper did this in 3D Studio).

Automatic placement bends a flat piece onto an ellipse fitted around the body between the
piece's top and bottom heights, with a clearance; explicit 4x4 transforms are the alternative.
The body faces -y with z up, so the person's left is +x; pieces are drawn as seen from outside.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, replace

import numpy as np

from efabric.errors import ConfigError
from efabric.garment.body_profile import enclosing_ellipse, torso_profile
from efabric.garment.limb_placement import LIMB_SLOTS, default_landmark, place_on_limb

WRAP_EASE = 1.05  # a quarter of the ellipse a wrapped piece is bent onto / its half width
SLOT_ANGLES = {"front": -np.pi / 2, "back": np.pi / 2, "left": 0.0, "right": np.pi}
# a flat piece (grain frame: x right, y up) stood upright facing the viewer at -y: x -> x, y -> z,
# its normal (+z for counter-clockwise pieces) -> -y; explicit rotations act after this
UPRIGHT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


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
    `rotation` (degrees) turns the placed piece about the vertical axis through the body centre
    (counter-clockwise seen from above; slot placements only); `flip` mirrors the flat piece
    about its vertical middle line (x -> x_min + x_max - x, anchor mirrored with it) first.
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
    rotation: float = 0.0
    flip: bool = False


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
    middle = p[:, 0].min() + p[:, 0].max()
    if placement.flip:
        p = np.column_stack([middle - p[:, 0], p[:, 1]])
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
    if placement.slot in LIMB_SLOTS:
        return place_on_limb(p, avatar, placement.slot, placement.height, placement.offset,
                             placement.clearance, placement.rotation, placement.girth)
    if placement.slot not in (*SLOT_ANGLES, "around"):
        raise ConfigError(f"unknown slot {placement.slot!r}: use front, back, left, right, around or "
                          f"{', '.join(LIMB_SLOTS)}")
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
    anchor = 0.5 * middle if placement.anchor is None else placement.anchor
    if placement.flip and placement.anchor is not None:
        anchor = middle - anchor
    s = p[:, 0] - anchor
    theta = ellipse.angle_at_arc(theta0, s)
    xy = ellipse.point(theta)
    if placement.rotation:
        a = np.deg2rad(placement.rotation)
        c, sn = np.cos(a), np.sin(a)
        d = xy - centre
        xy = centre + np.column_stack([c * d[:, 0] - sn * d[:, 1], sn * d[:, 0] + c * d[:, 1]])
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


# scene slot names: (Placement slot, landmark it implies or None)
SCENE_SLOTS = {
    "front": ("front", None), "back": ("back", None), "left": ("left", None), "right": ("right", None),
    "around": ("around", None), "waistband": ("around", "waist"), "collar": ("around", "neck"),
    **{slot: (slot, default_landmark(slot)) for slot in LIMB_SLOTS},
}
TRANSFORM_KEYS = ("matrix", "axis", "angle", "translation", "wrap")
SLOT_KEYS = ("slot", "landmark", "offset", "rotation", "girth", "anchor")


def axis_angle_matrix(axis, degrees: float) -> np.ndarray:
    """The rotation by `degrees` about `axis` (any non-zero length), right-handed (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    a = np.deg2rad(degrees)
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * cross + (1.0 - np.cos(a)) * (cross @ cross)


def rotation_problem(matrix) -> str | None:
    """Why `matrix` is not a rotation (3x3, finite, orthonormal within 1e-6, determinant +1), or None."""
    r = np.asarray(matrix, dtype=float)
    if r.shape != (3, 3):
        return f"a rotation matrix is 3x3, not {'x'.join(map(str, r.shape))}"
    if not np.all(np.isfinite(r)):
        return "a rotation matrix must be finite"
    error = float(np.abs(r.T @ r - np.eye(3)).max())
    if error > 1e-6:
        return f"not orthonormal (|R^T R - I| = {error:.3g} > 1e-6)"
    if np.linalg.det(r) < 0:
        return "a mirror, not a rotation (determinant -1): use flip = true to mirror a piece"
    return None


def placement_from_entry(entry: dict, automatic: Placement, points: np.ndarray,
                         grain: tuple[float, float]) -> Placement:
    """The Placement of a scene's [placement.NAME] entry (its keys that are set) for a piece with
    mesh nodes `points`; `automatic` is the piece's default placement.

    An explicit transform (matrix or axis + angle, translation; wrap) maps the flat piece stood
    upright (UPRIGHT: grain-frame x -> world x, y -> world z) by the rotation, then the translation.
    A slot entry overrides the automatic placement's values; one that names another slot starts
    from that slot's own defaults (landmark waist, or the slot's; an "around" piece's bottom at the
    landmark, 2 cm clearance)."""
    if any(k in entry for k in TRANSFORM_KEYS):
        if "matrix" in entry:
            rot = np.asarray(entry["matrix"], dtype=float)
        elif "axis" in entry:
            rot = axis_angle_matrix(entry["axis"], entry.get("angle", 0.0))
        else:
            rot = np.eye(3)
        t = np.eye(4)
        t[:3, :3] = rot @ UPRIGHT
        t[:3, 3] = entry.get("translation", (0.0, 0.0, 0.0))
        return Placement(transform=tuple(map(tuple, t.tolist())), wrap=bool(entry.get("wrap", False)),
                         clearance=float(entry.get("clearance", Placement.clearance)),
                         flip=bool(entry.get("flip", False)))
    base = automatic
    if "slot" in entry:
        kind, mark = SCENE_SLOTS[entry["slot"]]
        if automatic.transform is not None or kind != automatic.slot or mark not in (None, automatic.height):
            if kind == "around":
                height = float(np.ptp(grain_frame(np.asarray(points, dtype=float), grain)[:, 1]))
                base = Placement(kind, mark or "waist", offset=height, clearance=0.02)
            else:
                base = Placement(kind, mark or "waist")
        else:
            base = replace(automatic, slot=kind)
    names = {"landmark": "height"}
    changes = {names.get(k, k): v for k, v in entry.items() if k != "slot"}
    return replace(base, **changes)


def _toml_key(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name, ensure_ascii=False)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def placement_toml(placements: dict[str, Placement]) -> str:
    """`placements` in the scene's [placement] syntax, every value written out (floats exactly), so
    that the text pasted into a scene places every piece at the same positions."""
    lines = ["# the placement of every piece, in a scene's [placement] syntax (docs/formats.md)"]
    for name, p in placements.items():
        if p.extent:
            raise ConfigError("a placement with an extent cannot be written as a scene [placement]",
                              item=f"placement.{name}")
        lines += ["", f"[placement.{_toml_key(name)}]"]
        if p.transform is None:
            values = {"slot": p.slot, "landmark": p.height, "offset": p.offset, "clearance": p.clearance,
                      "girth": p.girth, "rotation": p.rotation, "flip": p.flip}
            if p.anchor is not None:
                values["anchor"] = p.anchor
        else:
            t = np.asarray(p.transform, dtype=float)
            if not np.array_equal(t[3], [0.0, 0.0, 0.0, 1.0]):
                raise ConfigError("a projective placement transform cannot be written",
                                  item=f"placement.{name}")
            values = {"matrix": (t[:3, :3] @ UPRIGHT.T).tolist(), "translation": t[:3, 3].tolist(),
                      "wrap": p.wrap, "clearance": p.clearance, "flip": p.flip}
        lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"
