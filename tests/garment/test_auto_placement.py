"""Automatic slots from piece names, DXF categories and seams: sleeves on the arm they are sewn
to, trouser legs, bands and collars around, tops from the neck when sewn at the shoulders."""

import sys
from pathlib import Path

import numpy as np
import pytest

from efabric.garment.auto_placement import automatic_placements, piece_face, piece_role
from efabric.garment.job import default_placements, scene_garment
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.pieces import Piece
from efabric.patterns.seams import BoundaryRange, Seam

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
sys.path.insert(0, str(EXAMPLES))
from scenes import load_example  # noqa: E402


@pytest.mark.parametrize(("name", "category", "role", "face"), [
    ("GMH1006FSL", "SLEEVE SHORT", "sleeve", None),
    ("GMH1006FLS", "", "sleeve", None),  # a style code ending in LS: long sleeve
    ("REGULAR TEESL1", "", "sleeve", None),
    ("REGULAR TEESL BK", "", "sleeve", "back"),  # half of a two-piece sleeve
    ("left sleeve", "", "sleeve", None),
    ("PANELS", "", "torso", None),  # a word ending in LS without digits is no sleeve
    ("GMH1006FFR", "FRONT", "torso", "front"),
    ("REGULAR TEEBK", "REGULAR TEEBK1", "torso", "back"),
    ("TANK_SR_FR", "", "torso", "front"),
    ("skirt_back", "", "torso", "back"),
    ("waistband", "", "band", None),
    ("REGULAR TEECO", "COLLAR RIB", "collar", None),
    ("GMH1006FNR", "REGULAR_NECKRIB X", "collar", None),
    ("trouser_front", "", "leg", "front"),
    ("Pants back", "", "leg", "back"),
])
def test_roles_and_faces_from_words(name, category, role, face):
    assert piece_role(name, category) == role
    assert piece_face(name, category) == face


def _rectangle(name: str, width: float, height: float):
    corners = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    return mesh_piece(Piece(name, corners), edge_length=0.05)


def _torso_and_sleeves():
    """A front and a back (0.5 x 0.6 m, outline corners 0..3 counter-clockwise from the bottom
    left) sewn along their tops (2 -> 3), and two sleeves sewn to the front's right-hand edge
    (1 -> 2, +x seen from outside) and left-hand edge (0 -> 3)."""
    meshes = {n: _rectangle(n, 0.5, 0.6) for n in ("bodice FR", "bodice BK")}
    meshes.update({n: _rectangle(n, 0.4, 0.3) for n in ("sleeve a", "sleeve b")})
    assert all(len(m.boundary) == 4 for m in meshes.values())
    seams = [Seam(BoundaryRange("bodice FR", 2, 3), BoundaryRange("bodice BK", 3, 2, -1), "shoulders"),
             Seam(BoundaryRange("sleeve a", 0, 1), BoundaryRange("bodice FR", 1, 2), "armhole a"),
             Seam(BoundaryRange("sleeve b", 0, 1), BoundaryRange("bodice FR", 0, 3, -1), "armhole b")]
    return meshes, seams


def test_sleeves_go_to_the_arm_of_the_armhole_they_are_sewn_to():
    meshes, seams = _torso_and_sleeves()
    placed = automatic_placements(meshes, seams)
    # the front seen from outside: its +x half is the body's left
    assert placed["sleeve a"].slot == "left_arm" and placed["sleeve a"].height == "shoulder_left"
    assert placed["sleeve b"].slot == "right_arm" and placed["sleeve b"].height == "shoulder_right"
    # sewn along both tops: hung from the neck, sharing one ellipse of the torso pieces' widths
    for name, slot in (("bodice FR", "front"), ("bodice BK", "back")):
        assert (placed[name].slot, placed[name].height) == (slot, "neck")
        assert placed[name].girth == pytest.approx(1.1 * 1.0, rel=0.02)


def test_unsewn_sleeves_and_legs_take_left_then_right():
    meshes = {n: _rectangle(n, 0.3, 0.3) for n in ("SLEEVE", "SLEEVE copy", "trouser front", "trouser back",
                                                   "trouser front 2", "skirt")}
    placed = automatic_placements(meshes, [])
    assert [placed[n].slot for n in meshes] == ["left_arm", "right_arm", "left_leg_front", "left_leg_back",
                                                "right_leg_front", "front"]
    assert placed["skirt"].height == "waist"  # no shoulder seams
    named = automatic_placements({"right sleeve": meshes["SLEEVE"]}, [])
    assert named["right sleeve"].slot == "right_arm"
    # a piece named for its side leaves the other side to its unnamed kin
    trousers = ("Trousers_Front_Block", "Trousers_Back_Block", "Trousers_Front_Block_R",
                "Trousers_Back_Block_L")
    placed = automatic_placements({n: meshes["skirt"] for n in trousers}, [])
    assert [placed[n].slot for n in trousers] == ["left_leg_front", "right_leg_back", "right_leg_front",
                                                  "left_leg_back"]


@pytest.mark.parametrize(("example", "expected"), [
    ("tee/scene.toml", {"REGULAR TEEFR": ("front", "neck"), "REGULAR TEEBK": ("back", "neck"),
                        "REGULAR TEESL1": ("left_arm", "shoulder_left"),
                        "REGULAR TEESL1 R": ("right_arm", "shoulder_right")}),
    ("gmh1006f18/scene.toml", {"GMH1006FFR": ("front", "neck"), "GMH1006FBK": ("back", "neck"),
                               "GMH1006FSL": ("right_arm", "shoulder_right"),
                               "GMH1006FSL L": ("left_arm", "shoulder_left"),
                               "GMH1006FNR": ("around", "neck")}),
])
def test_the_example_garments_are_placed_by_their_seams(shared, example, expected):
    """The real AccuMark patterns: sleeves on the arm of the armhole they are sewn to (the tee's
    drawn halves are the body's left; GMH's drawn sleeve is sewn to the right armholes), front
    and back from the neck (shoulder seams), the neck rib around the neck."""
    if not (shared / "data" / "real").is_dir():
        pytest.skip("../shared/data/real is not present")
    path = EXAMPLES / example
    garment = scene_garment(load_example(path, shared), path.parent)
    placed = default_placements(garment)
    assert {n: (p.slot, p.height) for n, p in placed.items()} == expected
