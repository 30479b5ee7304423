"""Generic DXF import: entities built with ezdxf against analytic areas; units; bad input; real
plain-R12 files (JBlockCreator)."""

from __future__ import annotations

import math

import ezdxf
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from polygon_strategies import star_polygons

from efabric.errors import PatternError
from efabric.patterns.dxf import list_sizes, read_dxf
from efabric.patterns.pieces import polygon_area
from efabric.patterns.validate import segment_crossings

TOL = 0.5e-3  # default chord tolerance, m


def _doc(insunits: int = 4):
    doc = ezdxf.new("R2000")
    doc.units = insunits
    return doc


def _save(doc, tmp_path, name="t.dxf"):
    path = tmp_path / name
    doc.saveas(path)
    return path


def test_circle_area_within_chord_tolerance(tmp_path):
    doc = _doc()
    r = 100.0  # mm
    doc.modelspace().add_circle((30.0, -20.0), r)
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    rm = r * 1e-3
    exact = math.pi * rm**2
    # an inscribed polygon with sagitta <= TOL loses at most perimeter * TOL of area
    assert exact - 2 * math.pi * rm * TOL <= piece.area <= exact
    radii = np.hypot(*(piece.outline - [0.03, -0.02]).T)
    assert np.allclose(radii, rm, atol=1e-12)
    assert polygon_area(piece.outline) > 0


def test_finer_tolerance_converges_to_pi_r_squared(tmp_path):
    doc = _doc()
    doc.modelspace().add_circle((0, 0), 50.0)
    path = _save(doc, tmp_path)
    coarse = read_dxf(path, chord_tolerance=1e-3).pieces[0]
    fine = read_dxf(path, chord_tolerance=1e-6).pieces[0]
    exact = math.pi * 0.05**2
    assert abs(fine.area - exact) < abs(coarse.area - exact)
    assert abs(fine.area - exact) / exact < 1e-4


def test_bulge_polyline_half_disk(tmp_path):
    # square 200 x 200 mm whose top edge is replaced by an outward semicircle (bulge = 1 from right to left)
    doc = _doc()
    doc.modelspace().add_lwpolyline(
        [(0, 0, 0), (200, 0, 0), (200, 200, 1.0), (0, 200, 0)], format="xyb", close=True
    )
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    exact = 0.2 * 0.2 + 0.5 * math.pi * 0.1**2
    assert exact - math.pi * 0.1 * TOL <= piece.area <= exact
    assert piece.outline[:, 1].max() == pytest.approx(0.3, abs=TOL)


def test_clockwise_bulge_cuts_a_half_disk(tmp_path):
    # the same square with bulge -1 on the top edge: the semicircle bites into the piece
    doc = _doc()
    doc.modelspace().add_lwpolyline(
        [(0, 0, 0), (200, 0, 0), (200, 200, -1.0), (0, 200, 0)], format="xyb", close=True
    )
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    exact = 0.2 * 0.2 - 0.5 * math.pi * 0.1**2
    assert exact <= piece.area <= exact + math.pi * 0.1 * TOL
    assert piece.outline[:, 1].min() == 0.0 and piece.outline[:, 1].max() == pytest.approx(0.2)


def test_line_arc_chain_in_any_order_and_direction(tmp_path):
    # stadium: two 300 mm lines and two 50 mm radius half circles, drawn shuffled, one line reversed
    doc = _doc()
    msp = doc.modelspace()
    msp.add_arc((300, 50), 50, -90, 90)
    msp.add_line((0, 100), (300, 100))  # reversed w.r.t. a CCW walk
    msp.add_arc((0, 50), 50, 90, 270)
    msp.add_line((0, 0), (300, 0))
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    exact = 0.3 * 0.1 + math.pi * 0.05**2
    assert exact - 2 * math.pi * 0.05 * TOL <= piece.area <= exact + 1e-12
    assert not segment_crossings(piece.outline)


def test_ellipse_area(tmp_path):
    doc = _doc()
    doc.modelspace().add_ellipse((0, 0), major_axis=(120, 0), ratio=0.5)
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    exact = math.pi * 0.12 * 0.06
    assert exact - 2 * math.pi * 0.12 * TOL <= piece.area <= exact


def test_spline_parabola_segment(tmp_path):
    # a clamped quadratic B-spline = quadratic Bezier (0,0) (100,200) (200,0) mm, closed by a line:
    # area between the parabola and its chord = 2/3 of the control triangle (Archimedes)
    doc = _doc()
    msp = doc.modelspace()
    msp.add_open_spline([(0, 0), (100, 200), (200, 0)], degree=2)
    msp.add_line((200, 0), (0, 0))
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    exact = 2 / 3 * 0.5 * 0.2 * 0.2
    assert exact - 0.5 * TOL <= piece.area <= exact


def test_nested_contours_become_holes_and_islands_pieces(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (400, 0), (400, 300), (0, 300)], close=True)
    msp.add_lwpolyline([(100, 100), (300, 100), (300, 200), (100, 200)], close=True)  # hole
    msp.add_circle((200, 150), 20)  # island inside the hole
    msp.add_lwpolyline([(500, 0), (600, 0), (600, 100)], close=True)  # separate piece
    pattern = read_dxf(_save(doc, tmp_path, "nest.dxf"))
    by_area = sorted(pattern.pieces, key=lambda p: -p.area)
    assert len(pattern.pieces) == 3
    big = max(pattern.pieces, key=lambda p: len(p.holes))
    assert len(big.holes) == 1
    assert big.area == pytest.approx(0.4 * 0.3 - 0.2 * 0.1, rel=1e-12)
    assert {p.name for p in pattern.pieces} == {"nest_1", "nest_2", "nest_3"}
    disk = math.pi * 0.02**2
    assert disk - 2 * math.pi * 0.02 * TOL <= by_area[-1].area <= disk


@pytest.mark.parametrize(("code", "scale"), [(1, 0.0254), (2, 0.3048), (4, 1e-3), (5, 1e-2), (6, 1.0)])
def test_insunits(tmp_path, code, scale):
    doc = _doc(code)
    doc.modelspace().add_lwpolyline([(0, 0), (2, 0), (2, 1), (0, 1)], close=True)
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    assert piece.area == pytest.approx(2 * scale**2, rel=1e-12)


def test_units_argument_overrides_and_unset_units_fail(tmp_path):
    doc = _doc(0)
    doc.modelspace().add_lwpolyline([(0, 0), (2, 0), (2, 1), (0, 1)], close=True)
    path = _save(doc, tmp_path)
    with pytest.raises(PatternError, match=r"t\.dxf.*--units"):
        read_dxf(path)
    assert read_dxf(path, units="cm").pieces[0].area == pytest.approx(2e-4, rel=1e-12)
    with pytest.raises(PatternError, match="unknown units 'furlong'"):
        read_dxf(path, units="furlong")


def test_generic_file_has_no_sizes(tmp_path):
    doc = _doc()
    doc.modelspace().add_circle((0, 0), 10)
    assert list_sizes(_save(doc, tmp_path)) == []


# --- bad input ---------------------------------------------------------------------------------------


def test_gap_above_tolerance_names_file_and_entity(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    msp.add_line((0, 0), (100, 0))
    msp.add_line((100, 0), (100, 100))
    last = msp.add_line((100, 100), (5, 0))  # misses the start by 5 mm
    with pytest.raises(PatternError) as err:
        read_dxf(_save(doc, tmp_path, "gap.dxf"))
    msg = str(err.value)
    assert "gap.dxf" in msg and "does not close" in msg and "5 mm" in msg
    assert f"#{last.dxf.handle}" in msg


def test_gap_below_tolerance_is_closed(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    msp.add_line((0, 0), (100, 0))
    msp.add_line((100, 0.0001), (100, 100))
    msp.add_line((100, 100), (0, 0.0002))
    assert len(read_dxf(_save(doc, tmp_path)).pieces) == 1


def test_self_intersecting_outline(tmp_path):
    doc = _doc()
    doc.modelspace().add_lwpolyline([(0, 0), (100, 100), (100, 0), (0, 100)], close=True)
    with pytest.raises(PatternError, match=r"bow\.dxf: bow: outline intersects itself"):
        read_dxf(_save(doc, tmp_path, "bow.dxf"))


def test_zero_area_outline(tmp_path):
    doc = _doc()
    doc.modelspace().add_lwpolyline([(0, 0), (100, 0), (200, 0), (50, 0)], close=True)
    with pytest.raises(PatternError, match=r"flat\.dxf: flat: zero-area"):
        read_dxf(_save(doc, tmp_path, "flat.dxf"))


def test_not_a_dxf(tmp_path):
    path = tmp_path / "notes.dxf"
    path.write_text("hello, this is not a drawing\n")
    with pytest.raises(PatternError, match=r"notes\.dxf: not a readable DXF"):
        read_dxf(path)


def test_missing_file(tmp_path):
    with pytest.raises(PatternError, match="no such file"):
        read_dxf(tmp_path / "absent.dxf")


def test_truncated_file(tmp_path):
    doc = _doc()
    doc.modelspace().add_circle((0, 0), 10)
    full = _save(doc, tmp_path).read_bytes()
    for cut in (len(full) // 3, len(full) // 2, len(full) - 40):
        path = tmp_path / f"cut{cut}.dxf"
        path.write_bytes(full[:cut])
        with pytest.raises(PatternError, match=f"cut{cut}.dxf"):
            read_dxf(path)


def test_no_curves(tmp_path):
    doc = _doc()
    doc.modelspace().add_text("just a label")
    with pytest.raises(PatternError, match="no curves"):
        read_dxf(_save(doc, tmp_path))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pts=star_polygons(20.0, 200.0, min_edge=1.0), reverse=st.booleans())
def test_random_polygons_keep_their_area(tmp_path, pts, reverse):
    if segment_crossings(pts):
        return
    doc = _doc()
    doc.modelspace().add_lwpolyline([tuple(p) for p in (pts[::-1] if reverse else pts)], close=True)
    piece = read_dxf(_save(doc, tmp_path, "poly.dxf")).pieces[0]
    assert piece.area == pytest.approx(abs(polygon_area(pts)) * 1e-6, rel=1e-9)
    assert polygon_area(piece.outline) > 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=2000))
def test_random_bytes_raise_pattern_error_only(tmp_path, data):
    path = tmp_path / "junk.dxf"
    path.write_bytes(data)
    with pytest.raises(PatternError, match=r"junk\.dxf"):
        read_dxf(path, units="mm")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0), flip=st.integers(0, 10**6))
def test_damaged_real_looking_dxf_raises_pattern_error_only(tmp_path, cut, flip):
    doc = _doc()
    doc.modelspace().add_lwpolyline([(0, 0), (100, 0, 0, 0, 0.5), (100, 100), (0, 100)], close=True)
    full = bytearray(_save(doc, tmp_path, "ok.dxf").read_bytes())
    full[flip % len(full)] = (full[flip % len(full)] + 17) % 256
    path = tmp_path / "damaged.dxf"
    path.write_bytes(bytes(full[: max(1, int(cut * len(full)))]))
    try:
        read_dxf(path)
    except PatternError as exc:
        assert "damaged.dxf" in str(exc)


# --- real plain R12 files --------------------------------------------------------------------------

JBLOCK = [
    "Skirt_Back_Block",
    "Skirt_Front_Block",
    "Trousers_Back_Block",
    "Trousers_Front_Block",
    "Bodice_Main_Block",
]


@pytest.mark.parametrize("name", JBLOCK)
def test_jblockcreator_blocks(real_data, name):
    path = real_data / "jblockcreator" / f"{name}.dxf"
    with pytest.raises(PatternError, match="--units"):
        read_dxf(path)
    pattern = read_dxf(path, units="cm")
    assert [p.name for p in pattern.pieces] == [name]
    piece = pattern.pieces[0]
    assert polygon_area(piece.outline) > 0 and not segment_crossings(piece.outline)
    assert 0.1 < piece.area < 0.4  # a skirt, trouser or bodice block, m^2
    assert piece.grain == (0.0, 1.0)


def test_block_references_are_expanded(tmp_path):
    doc = _doc()
    block = doc.blocks.new("PANEL")
    block.add_lwpolyline([(0, 0), (100, 0), (100, 50), (0, 50)], close=True)
    doc.modelspace().add_blockref("PANEL", (1000, 0), dxfattribs={"xscale": 2, "yscale": 2, "rotation": 90})
    piece = read_dxf(_save(doc, tmp_path)).pieces[0]
    assert piece.area == pytest.approx(0.2 * 0.1, rel=1e-12)
    assert piece.outline[:, 0].min() == pytest.approx(0.9) and piece.outline[:, 1].max() == pytest.approx(0.2)


def test_open_marks_inside_a_piece_become_internal_lines(tmp_path):
    # a grain arrow and a two-line dart drawn inside a piece are marks, not open boundaries
    doc = _doc()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (300, 0), (300, 400), (0, 400)], close=True)
    msp.add_line((150, 100), (150, 300))  # grain line
    msp.add_line((100, 400 - 1), (120, 300))  # dart leg, drawn from the tip's far end
    msp.add_line((140, 399), (120, 300))
    pattern = read_dxf(_save(doc, tmp_path, "marks.dxf"))
    (piece,) = pattern.pieces
    assert piece.area == pytest.approx(0.12)
    lines = sorted(piece.internal_lines, key=len)
    assert [len(line) for line in lines] == [2, 3]  # the two dart legs are chained at the tip
    assert np.allclose(lines[1][1], [0.12, 0.3])


def test_a_single_text_inside_a_piece_names_it(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (300, 0), (300, 400), (0, 400)], close=True)
    msp.add_text("SLEEVE  LEFT", dxfattribs={"insert": (100, 200)})
    msp.add_lwpolyline([(500, 0), (700, 0), (700, 100), (500, 100)], close=True)
    msp.add_mtext("CUFF", dxfattribs={"insert": (550, 50)})
    msp.add_lwpolyline([(800, 0), (900, 0), (900, 100), (800, 100)], close=True)
    msp.add_text("A", dxfattribs={"insert": (820, 50)})
    msp.add_text("B", dxfattribs={"insert": (850, 50)})  # two labels: no name taken
    msp.add_text("title block", dxfattribs={"insert": (2000, 2000)})  # outside every piece
    pattern = read_dxf(_save(doc, tmp_path, "labels.dxf"))
    assert pattern.names() == ["SLEEVE LEFT", "CUFF", "labels_3"]
