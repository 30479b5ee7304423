"""Unfolding half pieces about their fold (mirror) line: the real Gerber half pieces in ../shared
against their DXF mirror lines (area, perimeter, symmetry, simplicity, meshing, seams), synthetic
halves, named internal lines, the project operation and its replay, the command line, bad input."""

from __future__ import annotations

import functools
import json
import warnings

import ezdxf
import numpy as np
import pytest

from efabric.cli.main import run as cli_run
from efabric.errors import PatternError
from efabric.patterns.dxf import read_dxf
from efabric.patterns.mesh import mesh_piece, mesh_quality
from efabric.patterns.operations import replay_operations
from efabric.patterns.pieces import Pattern, Piece, polygon_area
from efabric.patterns.project import load_project
from efabric.patterns.regularise import regularise
from efabric.patterns.seams import BoundaryRange, Seam, check_seams, range_points
from efabric.patterns.unfold import unfold_piece, unfold_pieces

# file -> the half pieces with a mirror line (layer 6) on their outline
HALVES = {
    "WM SLIM TANK.DXF": ("TANK_SR_BK", "TANK_SR_FR"),
    "MEN CLASSIC TEE.DXF": ("REGULAR TEEFR", "REGULAR TEEBK"),
}
REAL_HALVES = [(f, p) for f, pieces in HALVES.items() for p in pieces]


@functools.cache
def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_dxf(path)


@pytest.fixture
def ksons(real_data):
    return real_data / "ksons-astm-parser"


def reflect(points, a, b):
    """Mirror images of points across the line through a and b (written out, not efabric's)."""
    d = (b - a) / np.hypot(*(b - a))
    rel = np.asarray(points, dtype=float) - a
    along = rel @ d
    return a + 2 * along[:, None] * d - rel


def _cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def is_simple(loop) -> bool:
    """O(n^2): no two non-adjacent edges of the closed polygon touch or cross; no repeated vertex."""
    p = [tuple(q) for q in np.asarray(loop, dtype=float)]
    n = len(p)
    if len(set(p)) < n:
        return False
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            c, d = p[j], p[(j + 1) % n]
            d1, d2, d3, d4 = _cross(a, b, c), _cross(a, b, d), _cross(c, d, a), _cross(c, d, b)
            if d1 * d2 <= 0 and d3 * d4 <= 0:
                if d1 == d2 == 0:  # collinear: overlap of their boxes
                    if max(min(a[0], b[0]), min(c[0], d[0])) > min(max(a[0], b[0]), max(c[0], d[0])):
                        continue
                    if max(min(a[1], b[1]), min(c[1], d[1])) > min(max(a[1], b[1]), max(c[1], d[1])):
                        continue
                return False
    return True


def perimeter(loop) -> float:
    return float(np.hypot(*(np.roll(loop, -1, axis=0) - loop).T).sum())


def nearest(points, loop):
    """Distance from each point to the nearest vertex of `loop`."""
    return np.hypot(points[:, None, 0] - loop[None, :, 0], points[:, None, 1] - loop[None, :, 1]).min(axis=1)


# --- the real half pieces --------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "piece_name"), REAL_HALVES)
def test_real_half_pieces_unfold_about_their_mirror_line(ksons, name, piece_name):
    half = _read(ksons / name).piece(piece_name)
    a, b = np.asarray(half.mirror_line)
    u = unfold_piece(half)
    full = u.piece
    assert full.area == pytest.approx(2 * half.area, rel=1e-9)
    assert polygon_area(full.outline) > 0  # counter-clockwise
    assert is_simple(full.outline)
    # symmetric about the DXF's own mirror line: each vertex's mirror image is a vertex
    assert nearest(reflect(full.outline, a, b), full.outline).max() < 1e-9
    assert perimeter(full.outline) == pytest.approx(2 * perimeter(half.outline) - 2 * np.hypot(*(b - a)),
                                                    rel=1e-9)
    # the fold's end points are the mirror line's, vertices and corners; nothing else on the line
    assert nearest(np.array([a, b]), full.outline).max() < 1e-9
    assert set(u.fold) <= set(full.corners)
    assert np.allclose(np.sort(u.points, axis=0), np.sort(np.array([a, b]), axis=0), atol=1e-12)
    # the half is still there, in order, the mirror image follows
    kept = full.outline[[u.old_to_new[i] for i in sorted(u.old_to_new)]]
    assert np.array_equal(kept, half.outline[sorted(u.old_to_new)])
    assert np.allclose(full.outline[u.mirror], reflect(full.outline, a, b), atol=1e-9)
    assert full.grain == half.grain and np.array_equal(full.grain_line, half.grain_line)
    # notches, drill holes, internal lines: mirrored too (those on the fold line once)
    notches = np.vstack([half.notches, reflect(half.notches, a, b)])
    assert nearest(notches, full.notches).max() < 1e-9
    assert nearest(full.notches, notches).max() < 1e-9
    if len(half.drill_holes):
        assert nearest(reflect(half.drill_holes, a, b), full.drill_holes).max() < 1e-9
    assert len(half.internal_lines) <= len(full.internal_lines) <= 2 * len(half.internal_lines)
    for line in half.internal_lines:
        image = reflect(line, a, b)
        assert any(len(other) == len(line) and np.allclose(other, image, atol=1e-9)
                   for other in full.internal_lines) or np.allclose(image, line, atol=1e-9)
    # corners: the half's, their mirror images and the fold ends
    corners = {u.old_to_new[i] for i in half.corners if i in u.old_to_new}
    assert set(full.corners) == corners | {int(u.mirror[i]) for i in corners} | set(u.fold)


@pytest.mark.parametrize(("name", "piece_name"), REAL_HALVES)
def test_unfolded_real_pieces_mesh(ksons, name, piece_name):
    half = _read(ksons / name).piece(piece_name)
    full = unfold_piece(half).piece
    q = mesh_quality(mesh_piece(full, 20.0, edge_length=0.03), full, 20.0)  # as unfolded
    assert q.boundary_preserved and q.area_relative_error < 1e-9
    assert full.area == pytest.approx(2 * half.area, rel=1e-9)
    piece, _ = regularise(full, spacing=0.03)  # as the import would
    q = mesh_quality(mesh_piece(piece, 28.0, edge_length=0.03), piece, 28.0)
    assert q.boundary_preserved and q.area_relative_error < 1e-9
    assert q.min_angle_deg > 25.0  # a few below 28 deg where a short side meets a long one


def test_tank_seams_follow_and_get_mirror_twins(ksons):
    pattern = _read(ksons / "WM SLIM TANK.DXF")
    back, front = pattern.piece("TANK_SR_BK"), pattern.piece("TANK_SR_FR")
    # as a pattern maker writes them on the drawn halves, end to matching end: hem to hem, armhole
    # to armhole, centre to centre; the halves are drawn with their folds on the same side, so
    # every range walks its outline the same way as its partner
    seams = [
        Seam(BoundaryRange("TANK_SR_BK", 1, 7), BoundaryRange("TANK_SR_FR", 1, 6), "side"),
        Seam(BoundaryRange("TANK_SR_BK", 22, 23), BoundaryRange("TANK_SR_FR", 15, 16), "shoulder"),
        Seam(BoundaryRange("TANK_SR_BK", 28, 23, -1), BoundaryRange("TANK_SR_FR", 24, 16, -1), "neck"),
    ]
    new_pattern, new_seams, report = unfold_pieces(pattern, seams, ["TANK_SR_BK", "TANK_SR_FR"])
    assert report.twins == ["side-mirrored", "shoulder-mirrored", "neck-mirrored"]
    assert [s.name for s in new_seams[:3]] == ["side", "shoulder", "neck"]
    halves = {"TANK_SR_BK": back, "TANK_SR_FR": front}

    def image(r):
        a, b = np.asarray(halves[r.piece].mirror_line)
        return reflect(range_points(halves[r.piece], r), a, b)

    full = {name: new_pattern.piece(name) for name in halves}
    for old, new, twin in zip(seams, new_seams[:3], new_seams[3:], strict=True):
        # the back's range keeps its points, the front's becomes its mirror image; the twin the
        # other way round, so each back half is sewn to the front half on the same side of the body
        assert np.array_equal(range_points(back, old.a), range_points(full["TANK_SR_BK"], new.a))
        assert np.allclose(range_points(full["TANK_SR_FR"], new.b), image(old.b), atol=1e-9)
        assert np.allclose(range_points(full["TANK_SR_BK"], twin.a), image(old.a), atol=1e-9)
        assert np.array_equal(range_points(front, old.b), range_points(full["TANK_SR_FR"], twin.b))
        for s in (new, twin):  # right sides out: the two outlines run the seam in opposite directions
            assert s.a.direction == -s.b.direction
    kinds = {p.kind for p in check_seams(new_pattern, new_seams, 1.0)}
    assert kinds <= {"count"}  # the side seam's 7 and 6 vertices; no overlaps


def test_unfolded_tank_seams_join_the_same_side_of_the_body(ksons):
    """Placed on the avatar (front before, back behind, tops at the neck), every sewn pair of the
    unfolded tank lies on one side of the body: partners' x (left/right) agree in sign."""
    from efabric.avatar.parametric import default_avatar
    from efabric.garment.placement import Placement, place_piece

    pattern = _read(ksons / "WM SLIM TANK.DXF")
    seams = [Seam(BoundaryRange("TANK_SR_BK", 1, 8), BoundaryRange("TANK_SR_FR", 1, 7), "side"),
             Seam(BoundaryRange("TANK_SR_BK", 22, 23), BoundaryRange("TANK_SR_FR", 15, 16), "shoulder")]
    new_pattern, new_seams, _ = unfold_pieces(pattern, seams, None)
    avatar = default_avatar("female")
    slots = {"TANK_SR_BK": "back", "TANK_SR_FR": "front"}
    placed = {}
    for name, slot in slots.items():
        piece = new_pattern.piece(name)
        placed[name] = place_piece(piece.outline, piece.grain, Placement(slot, "neck", offset=0.01), avatar)
    for seam in new_seams:
        xa = placed[seam.a.piece][seam.a.indices(len(placed[seam.a.piece]))][:, 0]
        xb = placed[seam.b.piece][seam.b.indices(len(placed[seam.b.piece]))][:, 0]
        assert min(np.abs(xa).min(), np.abs(xb).min()) > 0.05  # side and shoulder: off the centre
        assert len({*np.sign(xa), *np.sign(xb)}) == 1, seam.name


def test_a_seam_written_both_ways_round_keeps_its_ranges():
    """A seam whose ranges already run opposite ways (right sides out) is kept, its twin mirrored."""
    half, other = rectangle_half(), rectangle_half(name="o")
    seam = Seam(BoundaryRange("half", 1, 2), BoundaryRange("o", 2, 1, -1), "side")  # x = 1, both
    new, seams, report = unfold_pieces(Pattern([half, other]), [seam], None)
    assert seams[0] == seam and report.twins == ["side-mirrored"]
    twin = seams[1]
    assert np.array_equal(range_points(new.piece("half"), twin.a), [(-1, 0), (-1, 2)])
    assert np.array_equal(range_points(new.piece("o"), twin.b), [(-1, 2), (-1, 0)])
    # written the same way round, the other range is its mirror image: x = 1 sewn to x = -1
    same = Seam(BoundaryRange("half", 1, 2), BoundaryRange("o", 1, 2), "same")
    new, seams, _ = unfold_pieces(Pattern([half, other]), [same], None)
    assert np.array_equal(range_points(new.piece("half"), seams[0].a), [(1, 0), (1, 2)])
    assert np.array_equal(range_points(new.piece("o"), seams[0].b), [(-1, 0), (-1, 2)])
    assert np.array_equal(range_points(new.piece("half"), seams[1].a), [(-1, 0), (-1, 2)])
    assert np.array_equal(range_points(new.piece("o"), seams[1].b), [(1, 0), (1, 2)])
    # one piece unfolded: its range becomes the image, the whole piece's stays
    new, seams, report = unfold_pieces(Pattern([half, other]), [same], ["o"])
    assert report.twins == [] and seams[0].a == same.a
    assert np.array_equal(range_points(new.piece("o"), seams[0].b), [(-1, 0), (-1, 2)])


def test_unfolding_one_piece_of_a_seam_adds_no_twin(ksons):
    pattern = _read(ksons / "WM SLIM TANK.DXF")
    seams = [Seam(BoundaryRange("TANK_SR_BK", 1, 7), BoundaryRange("TANK_SR_FR", 1, 6), "side")]
    _, new_seams, report = unfold_pieces(pattern, seams, ["TANK_SR_BK"])
    assert report.twins == [] and len(new_seams) == 1


def test_automatic_unfold_takes_pieces_with_a_mirror_line_on_their_outline(ksons):
    pattern = _read(ksons / "MEN CLASSIC TEE.DXF")
    new, _, report = unfold_pieces(pattern, [], None)
    assert sorted(report.unfolded) == ["REGULAR TEEBK", "REGULAR TEEFR"]
    assert len(report.skipped) == 5  # sleeves, collar ... have no mirror line
    for p in pattern.pieces:
        factor = 2 if p.name in report.unfolded else 1
        assert new.piece(p.name).area == pytest.approx(factor * p.area, rel=1e-9)


# --- synthetic halves -------------------------------------------------------------------------------


def rectangle_half(**changes) -> Piece:
    """A 1 x 2 m rectangle whose left side (x = 0, edge 3 -> 0) is the fold."""
    fields = dict(
        name="half",
        outline=np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0)]),
        grain=(0.0, 1.0),
        grain_line=np.array([(0.5, 0.5), (0.5, 1.5)]),
        mirror_line=np.array([(0.0, 2.0), (0.0, 0.0)]),
        notches=np.array([(1.0, 1.0), (0.0, 1.0)]),
        drill_holes=np.array([(0.5, 1.0)]),
        internal_lines=(np.array([(0.2, 0.2), (0.8, 0.2)]), np.array([(0.0, 0.5), (0.0, 1.5)])),
        internal_line_names=("dart", "centre"),
        corners=(0, 1, 2, 3),
        belt_points=(2, 3),
    )
    fields.update(changes)
    return Piece(**fields)


def test_rectangle_half_unfolds_into_the_whole_rectangle():
    u = unfold_piece(rectangle_half())
    full = u.piece
    assert np.array_equal(full.outline, [(0, 0), (1, 0), (1, 2), (0, 2), (-1, 2), (-1, 0)])
    assert full.area == pytest.approx(4.0) and perimeter(full.outline) == pytest.approx(8.0)
    assert u.fold == (0, 3) and u.removed == ()
    assert u.old_to_new == {0: 0, 1: 1, 2: 2, 3: 3}
    assert u.mirror.tolist() == [0, 5, 4, 3, 2, 1]
    assert full.corners == (0, 1, 2, 3, 4, 5)
    assert full.belt_points == (2, 3, 4)  # vertex 3 is on the fold: its own image
    assert np.array_equal(full.notches, [(1, 1), (0, 1), (-1, 1)])
    assert np.array_equal(full.drill_holes, [(0.5, 1.0), (-0.5, 1.0)])
    assert len(full.internal_lines) == 3  # the dart and its image, the centre line once
    assert full.internal_line_names == ("dart", "dart", "centre")
    assert np.allclose(full.internal_lines[1], [(-0.2, 0.2), (-0.8, 0.2)])
    assert full.grain == (0.0, 1.0) and np.array_equal(full.grain_line, [(0.5, 0.5), (0.5, 1.5)])


def test_points_inside_the_fold_go_and_vertex_zero_moves_only_when_it_goes():
    # vertex 0 lies inside the fold (0, 1) -> (0, 0) -> ... -> (0, 2): it disappears
    half = Piece("h", np.array([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0)]),
                 mirror_line=np.array([(0.0, 0.0), (0.0, 2.0)]), corners=(0, 2))
    u = unfold_piece(half)
    assert u.removed == (0,)
    assert np.array_equal(u.piece.outline, [(0, 0), (1, 0), (1, 2), (0, 2), (-1, 2), (-1, 0)])
    assert u.old_to_new == {1: 0, 2: 1, 3: 2, 4: 3}
    assert u.piece.corners == (0, 1, 3, 5)
    # the fold in the middle of the numbering (edge 2 -> 3): the vertices after it follow the image
    half = Piece("h", np.array([(1.0, 2.0), (0.5, 2.5), (0.0, 2.0), (0.0, 0.0), (1.0, 0.0)]),
                 mirror_line=np.array([(0.0, 2.0), (0.0, 0.0)]))
    u = unfold_piece(half)
    assert u.old_to_new == {0: 0, 1: 1, 2: 2, 3: 6, 4: 7}
    full = u.piece.outline
    assert np.array_equal(full[:3], half.outline[:3]) and np.array_equal(full[6:], half.outline[3:])
    assert np.array_equal(full[3:6], [(-0.5, 2.5), (-1.0, 2.0), (-1.0, 0.0)])
    assert u.fold == (6, 2) and u.piece.area == pytest.approx(2 * half.area, rel=1e-12)
    assert is_simple(full)
    assert nearest(reflect(full, np.array([0.0, 0.0]), np.array([0.0, 1.0])), full).max() < 1e-12


def test_seam_ranges_keep_their_points_and_one_along_the_fold_is_refused():
    half = Piece("h", np.array([(1.0, 2.0), (0.5, 2.5), (0.0, 2.0), (0.0, 0.0), (1.0, 0.0)]),
                 mirror_line=np.array([(0.0, 2.0), (0.0, 0.0)]))
    other = Piece("o", np.array([(5.0, 0.0), (6.0, 0.0), (6.0, 3.0), (5.0, 3.0)]))
    pattern = Pattern([half, other])
    wrap = Seam(BoundaryRange("h", 3, 1), BoundaryRange("o", 3, 0, -1), "wrap")  # 3, 4, 0, 1: wraps past 4
    back = Seam(BoundaryRange("h", 2, 0, -1), BoundaryRange("o", 1, 3), "back")
    new, seams, _ = unfold_pieces(pattern, [wrap, back], ["h"])
    for old, r in ((wrap.a, seams[0].a), (back.a, seams[1].a)):
        assert np.array_equal(range_points(half, old), range_points(new.piece("h"), r))
    assert seams[0].b == wrap.b
    along = Seam(BoundaryRange("h", 1, 4), BoundaryRange("o", 0, 3), "along")  # 1, 2, 3, 4: the fold 2-3
    with pytest.raises(PatternError, match=r"seam along: its range h:1-4 runs along the fold"):
        unfold_pieces(pattern, [along], ["h"])


def test_named_internal_line_and_one_not_on_the_outline():
    lines = (np.array([(0.0, 0.0), (0.0, 2.0)]), np.array([(0.5, 0.0), (0.5, 2.0)]))
    half = rectangle_half(mirror_line=None, internal_lines=lines, internal_line_names=("FOLD", "inside"))
    u = unfold_piece(half, "fold")  # names match case-insensitively
    assert u.piece.area == pytest.approx(4.0)
    with pytest.raises(PatternError, match=r"^half: internal line 'inside' is not on the outline's boundary"):
        unfold_piece(half, "inside")
    with pytest.raises(PatternError, match=r"no internal line named 'CF' \(named lines: FOLD, inside\)"):
        unfold_piece(half, "CF")


# --- bad input ---------------------------------------------------------------------------------------


ACROSS = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (-0.2, 2.5), (0.0, 2.0)])
TOUCHING = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.5), (0.5, 2.2), (0.0, 2.0)])
CROSSES = r"^half: unfolding would make the outline intersect itself: vertex 3 "
BENT = (np.array([(0.0, 0.0), (0.1, 1.0), (0.0, 2.0)]),)
HOLE = (np.array([(0.0, 0.5), (0.2, 0.5), (0.2, 0.7)]),)


@pytest.mark.parametrize(
    ("changes", "line", "message"),
    [
        ({"mirror_line": None}, "mirror", r"^half: piece has no mirror line to unfold about$"),
        ({"mirror_line": np.array([(0.3, 0.0), (0.3, 2.0)])}, "mirror",
         r"^half: the mirror line is not on the outline's boundary \(up to 300 mm from it, tolerance 0\.224"),
        ({"mirror_line": np.array([(0.0, 2.0), (0.0, 2.0)])}, "mirror", r"^half: the mirror line has zero"),
        ({"internal_lines": BENT, "internal_line_names": ("F",)}, "F",
         r"^half: internal line 'F' is not straight$"),
        ({"outline": ACROSS}, "mirror", CROSSES + r"\(-0\.2, 2\.5 m\) lies across the mirror line$"),
        ({"outline": TOUCHING}, "mirror", CROSSES + r"\(0, 2\.5 m\) lies on the mirror line$"),
        ({"outline": np.array([(0.0, 0.0), (0.0, 2.0), (1.0, 2.0), (1.0, 0.0)])}, "mirror",
         r"^half: outline runs clockwise"),
        ({"holes": HOLE}, "mirror", r"^half: a hole touches the fold line"),
    ],
)
def test_bad_input_is_one_line_naming_the_piece(changes, line, message):
    with pytest.raises(PatternError, match=message) as ex:
        unfold_piece(rectangle_half(**changes), line)
    assert "\n" not in str(ex.value)


def test_a_line_meeting_the_outline_twice_is_refused():
    # a U: both arms end on the line x = 0, so the "fold" would be two stretches
    u_shape = np.array([(0, 0), (2, 0), (2, 3), (0, 3), (0, 2), (1, 2), (1, 1), (0, 1)], dtype=float)
    piece = Piece("u", u_shape, mirror_line=np.array([(0.0, 0.0), (0.0, 3.0)]))
    with pytest.raises(PatternError, match=r"^u: the mirror line meets the outline in 2 separate stretches"):
        unfold_piece(piece)


def test_unknown_piece_and_automatic_mode_skips_pieces_drawn_whole():
    whole = unfold_piece(rectangle_half()).piece  # its mirror line is now its centre line
    pattern = Pattern([whole, rectangle_half(name="plain", mirror_line=None)])
    with pytest.raises(PatternError, match="no piece named 'x'"):
        unfold_pieces(pattern, [], ["x"])
    with pytest.warns(UserWarning, match="half: the mirror line is not on the outline's boundary"):
        new, _, report = unfold_pieces(pattern, [], None)
    assert report.unfolded == {} and [n for n, _ in report.skipped] == ["half", "plain"]
    assert new.piece("half").area == whole.area
    with pytest.raises(PatternError, match="unfolded already"):
        unfold_pieces(pattern, [], ["half"])


# --- DXF: named fold lines -----------------------------------------------------------------------------


def aama_half(tmp_path, label="FOLD"):
    """An AAMA file: a 100 x 200 mm half whose left side carries a layer-8 line labelled `label`."""
    doc = ezdxf.new("R12")
    doc.modelspace().add_text("Units: METRIC")
    block = doc.blocks.new("HALF_M")
    block.add_polyline2d([(0, 0), (100, 0), (100, 200), (0, 200)], close=True, dxfattribs={"layer": "1"})
    block.add_text("Piece Name: HALF", dxfattribs={"layer": "1", "insert": (10, 10)})
    block.add_line((50, 20), (50, 180), dxfattribs={"layer": "7"})
    block.add_line((0, 200), (0, 0), dxfattribs={"layer": "8"})
    block.add_text(label, dxfattribs={"layer": "8", "insert": (0, 200)})
    block.add_line((20, 50), (80, 50), dxfattribs={"layer": "8"})
    block.add_text("# 3", dxfattribs={"layer": "8", "insert": (20, 50)})  # a grade rule, not a name
    doc.modelspace().add_blockref("HALF_M", (0, 0))
    path = tmp_path / "half.dxf"
    doc.saveas(path)
    return path


def test_aama_internal_line_labels_name_lines(tmp_path):
    piece = read_dxf(aama_half(tmp_path)).piece("HALF")
    assert piece.internal_line_names == ("FOLD", "")
    full = unfold_piece(piece, "FOLD").piece
    assert full.area == pytest.approx(2 * 0.1 * 0.2, rel=1e-9)
    assert full.outline[:, 0].min() == pytest.approx(-0.1)


def test_gerber_line_labels(ksons):
    names = _read(ksons / "WM SLIM TANK.DXF").piece("TANK_SR_BK").internal_line_names
    assert names == ("B", "NM", "NM", "NM")


def test_generic_dxf_line_on_a_fold_layer(tmp_path):
    doc = ezdxf.new("R2000")
    doc.units = 4
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (100, 0), (100, 200), (0, 200)], close=True)
    msp.add_line((0, 0), (0, 200), dxfattribs={"layer": "FOLD"})  # on the outline
    msp.add_line((50, 20), (50, 180))  # a mark on layer 0: unnamed
    path = tmp_path / "g.dxf"
    doc.saveas(path)
    (piece,) = read_dxf(path).pieces
    assert sorted(piece.internal_line_names) == ["", "FOLD"]
    assert unfold_piece(piece, "FOLD").piece.area == pytest.approx(0.04, rel=1e-9)


# --- projects and the command line ---------------------------------------------------------------------


def run(capsys, *args) -> tuple[int, str, str]:
    """`efabric ARGS` in this process: (exit status, stdout, stderr)."""
    code = cli_run([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_unfold_records_the_operation_and_replays(ksons, tmp_path, capsys):
    tank = ksons / "WM SLIM TANK.DXF"
    seam_file = tmp_path / "tank.seam"
    seam_file.write_text("seam side TANK_SR_BK 1 7 +1 TANK_SR_FR 1 6 +1\n"
                         "seam shoulder TANK_SR_BK 22 23 +1 TANK_SR_FR 16 15 -1\n")
    d = tmp_path / "tank"
    code, _, err = run(capsys, "pattern", "import", tank, "-o", d, "--seams", seam_file, "--spacing", "0.03")
    assert code == 0, err
    before = load_project(d)
    code, out, err = run(capsys, "pattern", "unfold", d, "TANK_SR_BK", "TANK_SR_FR", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["unfolded"] == ["TANK_SR_BK", "TANK_SR_FR"]
    assert data["twin_seams"] == ["side-mirrored", "shoulder-mirrored"]
    after = load_project(d)
    for p in before.pattern.pieces:
        assert after.pattern.piece(p.name).area == pytest.approx(2 * p.area, rel=1e-9)
    ops = after.config.operations
    assert [(o.op, o.piece, o.line) for o in ops] == [("unfold", "TANK_SR_BK", "mirror"),
                                                       ("unfold", "TANK_SR_FR", "mirror")]
    for old, new in zip(before.seams, after.seams, strict=False):
        assert np.array_equal(range_points(before.pattern.piece(old.a.piece), old.a),
                              range_points(after.pattern.piece(new.a.piece), new.a))
        points = range_points(before.pattern.piece(old.b.piece), old.b)
        if old.a.direction == old.b.direction:  # written the same way round: the front's image
            points = reflect(points, *np.asarray(before.pattern.piece(old.b.piece).mirror_line))
        assert np.allclose(points, range_points(after.pattern.piece(new.b.piece), new.b), atol=1e-9)
    assert not [p for p in check_seams(after.pattern, after.seams) if p.kind != "length"]
    # replay the record on the project as imported: the same pieces and seams
    pattern, seams = replay_operations(before.pattern, before.seams, ops)
    for p in after.pattern.pieces:
        assert np.array_equal(pattern.piece(p.name).outline, p.outline)
        assert pattern.piece(p.name).corners == p.corners
    assert seams == after.seams
    code, out, err = run(capsys, "mesh", d, "--json")
    assert code == 0, err
    assert all(r["boundary_preserved"] for r in json.loads(out)["pieces"])
    # a second unfold: one line, exit 2, nothing changed
    text = (d / "garment.toml").read_text()
    code, _, err = run(capsys, "pattern", "unfold", d, "TANK_SR_BK")
    assert code == 2
    assert err.count("\n") == 1 and "TANK_SR_BK: the mirror line is not on the outline's boundary" in err
    assert (d / "garment.toml").read_text() == text


def test_cli_import_unfold(ksons, tmp_path, capsys):
    d = tmp_path / "tee"
    code, out, err = run(capsys, "pattern", "import", ksons / "MEN CLASSIC TEE.DXF", "-o", d, "--unfold",
                         "--spacing", "0.03", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["unfolded"] == ["REGULAR TEEFR", "REGULAR TEEBK"]
    areas = {p["name"]: p["area_m2"] for p in data["pieces"]}
    half = _read(ksons / "MEN CLASSIC TEE.DXF")
    project = load_project(d)
    for p in half.pieces:
        factor = 2 if p.name in data["unfolded"] else 1
        assert areas[p.name] == pytest.approx(factor * p.area, rel=5e-3)  # regularised: chords of the curves
    for name in data["unfolded"]:  # regularised after unfolding: still symmetric, vertex for vertex
        outline = project.pattern.piece(name).outline
        a, b = np.asarray(half.piece(name).mirror_line)
        assert nearest(reflect(outline, a, b), outline).max() < 1e-9
        assert is_simple(outline)
    ops = project.config.operations
    assert [(o.op, o.together) for o in ops] == [("unfold", ["REGULAR TEEBK"]), ("unfold", ["REGULAR TEEFR"])]


def test_cli_unfold_about_a_named_line_read_from_the_source(tmp_path, capsys, monkeypatch):
    aama_half(tmp_path)
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "pattern", "import", "half.dxf", "-o", "p")
    assert code == 0, err
    code, out, err = run(capsys, "pattern", "unfold", "p", "HALF", "--line", "FOLD", "--json")
    assert code == 0, err
    assert json.loads(out)["pieces"][0]["area_m2"] == pytest.approx(0.04, rel=1e-9)
    (op,) = load_project("p").config.operations
    assert op.line == "FOLD" and sorted(op.fold) == [(0.0, 0.0), (0.0, 0.2)]
    code, _, err = run(capsys, "pattern", "unfold", "p", "HALF", "--line", "NOPE")
    assert code == 2 and "HALF: piece has no internal line named 'NOPE'" in err
    code, _, err = run(capsys, "pattern", "import", "half.dxf", "-o", "q", "--unfold-line", "FOLD", "--json")
    assert code == 0, err
    assert load_project("q").pattern.piece("HALF").area == pytest.approx(0.04, rel=1e-9)
