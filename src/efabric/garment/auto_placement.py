"""Automatic slots for a garment's pieces, from their names, DXF categories and seams.

Rules (docs/dressing.md, "Automatic placement"), on the words of a piece's name and category
(split at anything not a letter or digit, upper case; a style code such as GMH1006FSL counts by
its ending):
- sleeve: a word SLEEVE, SLV, SL or LS, or ending in SLEEVE, SLV or SL (TEESL1: digits may
  follow), or a style code (a word with digits) ending in LS;
- trouser leg: a word TROUSER(S), PANT(S), LEG(S), JEAN(S), SHORTS;
- band: a word with BAND or WB; collar: a word with COLLAR or NECK, or ending in CO, NR or RN;
- front / back: a word FRONT, FR, FRT / BACK, BK, BCK, or ending in one of them;
- everything else is a torso piece, front unless its words say back.
A sleeve or leg that says front or back is half of a two-piece one (`left_arm_front` ...). Its
side: a word LEFT / RIGHT (LT, RT, L, R); else the torso piece it is sewn to and where: a range on
the front's +x half (seen from outside) is the body's left, on the back's +x half its right; else
the side its kind (sleeve, leg front, ...) has free, left first. Torso pieces sewn to each other
near both their tops (shoulder seams) hang from the neck, others sit at the waist.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np

from efabric.garment.placement import Placement, grain_frame
from efabric.patterns.mesh import PieceMesh
from efabric.patterns.seams import Seam

RING_EASE = 1.1  # ellipse perimeter / summed piece widths for pieces placed around the body
TOP_BAND = 0.15  # of a torso piece's height: a seam this near its top is a shoulder seam
LIMB_CLEARANCE = 0.03  # m between a sleeve or trouser leg and the limb
LIMB_SLOT = {"sleeve": "arm", "leg": "leg"}


def _words(text: str) -> list[str]:
    return [w for w in re.split(r"[^A-Z0-9]+", text.upper()) if w]


def _ends(word: str, endings: Sequence[str]) -> bool:
    """`word` is one of `endings` or ends in one, digits allowed after it."""
    return any(re.fullmatch(rf"[A-Z0-9]*{e}\d*", word) for e in endings)


def piece_role(name: str, category: str = "") -> str:
    """sleeve, leg, band, collar or torso (module docstring)."""
    words = _words(f"{name} {category}")
    if any(_ends(w, ("SLEEVE", "SLV", "SL")) or w == "LS" or (re.search(r"\d", w) and _ends(w, ("LS",)))
           for w in words):
        return "sleeve"
    if any(w in ("TROUSER", "TROUSERS", "PANT", "PANTS", "LEG", "LEGS", "JEAN", "JEANS", "SHORTS")
           for w in words):
        return "leg"
    if any("BAND" in w or w == "WB" for w in words):
        return "band"
    if any("COLLAR" in w or "NECK" in w or _ends(w, ("CO", "NR", "RN")) for w in words):
        return "collar"
    return "torso"


def piece_face(name: str, category: str = "") -> str | None:
    """front or back from the words (module docstring), or None."""
    for w in _words(f"{name} {category}"):
        if _ends(w, ("FRONT", "FRT", "FR")):
            return "front"
        if _ends(w, ("BACK", "BCK", "BK")):
            return "back"
    return None


def _named_side(name: str) -> str | None:
    for w in _words(name):
        if w in ("LEFT", "LT", "L"):
            return "left"
        if w in ("RIGHT", "RT", "R"):
            return "right"
    return None


def _sewn_side(name: str, seams: Sequence[Seam], meshes: Mapping[str, PieceMesh],
               torso: Mapping[str, str]) -> str | None:
    """The body side of the first torso range `name` is sewn to: the front's +x half (seen from
    outside) is the body's left, the back's +x half its right."""
    for seam in seams:
        for own, other in ((seam.a, seam.b), (seam.b, seam.a)):
            if own.piece != name or other.piece not in torso:
                continue
            mesh = meshes[other.piece]
            p = grain_frame(mesh.vertices, mesh.grain)[:, 0]
            x = p[mesh.boundary[other.indices(len(mesh.boundary))]].mean()
            plus = x > 0.5 * (p.min() + p.max())
            return "left" if plus == (torso[other.piece] == "front") else "right"
    return None


def _hangs_from_shoulders(seams: Sequence[Seam], meshes: Mapping[str, PieceMesh],
                          torso: Mapping[str, str]) -> bool:
    """Whether a front and a back torso piece are sewn near both their tops (shoulder seams)."""
    def near_top(r) -> bool:
        mesh = meshes[r.piece]
        y = grain_frame(mesh.vertices, mesh.grain)[:, 1]
        ys = y[mesh.boundary[r.indices(len(mesh.boundary))]]
        return bool(ys.min() > y.max() - TOP_BAND * np.ptp(y))

    return any({torso.get(s.a.piece), torso.get(s.b.piece)} == {"front", "back"} and near_top(s.a)
               and near_top(s.b) for s in seams)


def automatic_placements(meshes: Mapping[str, PieceMesh], seams: Sequence[Seam],
                         categories: Mapping[str, str] | None = None) -> dict[str, Placement]:
    """Each piece's slot by the rules of the module docstring. Torso pieces share one ellipse at
    least RING_EASE times their summed widths round, so that a flared hem does not overlap itself
    at the sides; bands and collars wrap around with their front part centred on the front."""
    categories = categories or {}
    roles = {n: piece_role(n, categories.get(n, "")) for n in meshes}
    faces = {n: piece_face(n, categories.get(n, "")) for n in meshes}
    torso = {n: faces[n] or "front" for n, r in roles.items() if r == "torso"}
    widths = {n: float(np.ptp(grain_frame(m.vertices, m.grain)[:, 0])) for n, m in meshes.items()}
    girth = RING_EASE * sum(widths[n] for n in torso)
    top, offset = ("neck", 0.01) if _hangs_from_shoulders(seams, meshes, torso) else ("waist", 0.0)
    out: dict[str, Placement] = {}
    limbs = [n for n in meshes if roles[n] in LIMB_SLOT]
    sides = {n: _named_side(n) or _sewn_side(n, seams, meshes, torso) for n in limbs}
    for name in limbs:  # the rest take the side their kind (sleeve front, leg back ...) has free
        if sides[name] is None:
            kin = [sides[k] for k in limbs if (roles[k], faces[k]) == (roles[name], faces[name])]
            sides[name] = "right" if "left" in kin and "right" not in kin else "left"
    for name, mesh in meshes.items():
        role = roles[name]
        if role in ("band", "collar"):
            height = float(np.ptp(grain_frame(mesh.vertices, mesh.grain)[:, 1]))
            out[name] = Placement("around", "waist" if role == "band" else "neck", offset=height,
                                  clearance=0.02, anchor=_front_anchor(name, seams, meshes))
        elif role in LIMB_SLOT:
            side = sides[name]
            slot = f"{side}_{LIMB_SLOT[role]}" + (f"_{faces[name]}" if faces[name] else "")
            out[name] = Placement(slot, f"shoulder_{side}" if role == "sleeve" else "waist",
                                  clearance=LIMB_CLEARANCE)
        else:
            out[name] = Placement(torso[name], top, offset=offset, girth=girth)
    return out


def _front_anchor(name: str, seams: Sequence[Seam], meshes: Mapping[str, PieceMesh]) -> float | None:
    """Grain-frame x of the middle of `name`'s ranges sewn to front pieces (all of them: a rib
    sewn to both halves of a front)."""
    mesh = meshes[name]
    p = grain_frame(mesh.vertices, mesh.grain)
    idx = [mesh.boundary[own.indices(len(mesh.boundary))] for seam in seams
           for own, other in ((seam.a, seam.b), (seam.b, seam.a))
           if own.piece == name and other.piece in meshes and piece_face(other.piece) == "front"]
    if not idx:
        return None
    x = p[np.concatenate(idx), 0]
    return float(0.5 * (x.min() + x.max()))
