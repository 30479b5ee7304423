"""AAMA / ASTM D6673 import: every real CAD export in ../shared, AAMA-vs-ASTM parity, graded
sizes, and synthetic files for chaining, turn points, texts and bad input."""

from __future__ import annotations

import functools
import warnings

import ezdxf
import numpy as np
import pytest

from efabric.errors import PatternError
from efabric.patterns.dxf import list_sizes, read_dxf
from efabric.patterns.pieces import polygon_area
from efabric.patterns.validate import segment_crossings

# file -> (pieces, sizes, sample size, units)
REAL = {
    "clo-box.dxf": (1, 1, "M", "inch"),
    "clo-pattern.dxf": (9, 1, "M", "mm"),
    "WM SLIM TANK.DXF": (2, 14, "36", "inch"),
    "MEN CLASSIC TEE.DXF": (7, 15, "50", "inch"),
    "GMH1006F18_AAMA.DXF": (6, 15, "50", "mm"),
    "GMH1006F18_ASTM.DXF": (6, 15, "50", "mm"),
}


@pytest.fixture
def ksons(real_data):
    return real_data / "ksons-astm-parser"


@functools.cache
def cached(path, size=None):
    """read_dxf once per file and size: the large real files take a second each to parse."""
    return read_dxf(path, size=size)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_file_pieces(ksons, name):
    n_pieces, n_sizes, sample, units = REAL[name]
    path = ksons / name
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every real piece has a grain line
        pattern = cached(path)
    assert len(pattern.pieces) == n_pieces
    assert len(list_sizes(path)) == n_sizes
    assert pattern.units == units
    for p in pattern.pieces:
        assert p.size == sample
        assert polygon_area(p.outline) > 0  # closed, counter-clockwise
        assert not segment_crossings(p.outline)
        assert p.area > 1e-4
        assert p.grain_line is not None
        assert np.allclose(np.hypot(*p.grain), 1.0)
        assert len(p.corners) >= 3 and max(p.corners) < len(p.outline)


def test_gerber_graded_nest_areas_grow_with_size(ksons):
    path = ksons / "WM SLIM TANK.DXF"
    sizes = list_sizes(path)
    assert sizes == [str(s) for s in range(26, 54, 2)]
    areas = np.array([[p.area for p in read_dxf(path, size=s).pieces] for s in sizes])
    assert np.all(np.diff(areas, axis=0) > 0)


def test_non_sample_sizes_inherit_piece_texts(ksons):
    small = read_dxf(ksons / "WM SLIM TANK.DXF", size="26").piece("TANK_SR_BK")
    assert (small.size, small.category, small.annotation, small.quantity) == ("26", "BACK", "1X FABRIC", 1)


def test_unknown_size_lists_the_sizes(ksons):
    with pytest.raises(PatternError, match=r"WM SLIM TANK\.DXF: no size '99' \(sizes: 26, 28"):
        read_dxf(ksons / "WM SLIM TANK.DXF", size="99")


def test_aama_and_astm_exports_give_the_same_pieces(ksons):
    for size in (None, "42", "70"):
        aama = cached(ksons / "GMH1006F18_AAMA.DXF", size)
        astm = cached(ksons / "GMH1006F18_ASTM.DXF", size)
        assert aama.names() == astm.names()
        for a, b in zip(aama.pieces, astm.pieces, strict=True):
            assert b.area == pytest.approx(a.area, rel=1e-3)
            assert b.perimeter == pytest.approx(a.perimeter, rel=1e-3)
            assert b.grain == pytest.approx(a.grain, abs=1e-9)
            assert (b.quantity, b.category) == (a.quantity, a.category)


def test_astm_quantity_pairs_are_summed(ksons):
    # ASTM writes `Quantity: 1,1` (as drawn, mirrored) where AAMA writes `Quantity: 2`
    assert cached(ksons / "GMH1006F18_ASTM.DXF").piece("GMH1006FSL").quantity == 2
    assert cached(ksons / "GMH1006F18_AAMA.DXF").piece("GMH1006FSL").quantity == 2


def test_english_units_are_inches(ksons):
    inch = read_dxf(ksons / "clo-box.dxf").pieces[0]
    mm = read_dxf(ksons / "clo-box.dxf", units="mm").pieces[0]
    assert inch.area == pytest.approx(mm.area * 25.4**2, rel=1e-12)
    # CLO wrote `UNITS: ENGLISH` but drew a 118 x 79 mm box: only the override gives sensible sizes
    assert mm.area == pytest.approx(0.1181 * 0.0788, rel=0.01)


def test_mirror_lines_drill_holes_and_internal_lines(ksons):
    tee = cached(ksons / "MEN CLASSIC TEE.DXF")
    back = tee.piece("REGULAR TEEBK")
    assert back.mirror_line is not None and len(back.drill_holes) == 1
    assert len(back.internal_lines) > 0 and len(back.notches) > 0
    # the mirror (fold) line lies on the outline: its end points are outline vertices
    d = np.hypot(*(back.outline[:, None, :] - back.mirror_line[None]).transpose(2, 0, 1)).min(axis=0)
    assert np.all(d < 1e-6)


def test_gerber_slit_spikes_become_notches(ksons):
    front = cached(ksons / "GMH1006F18_AAMA.DXF").piece("GMH1006FFR")
    # the boundary runs 10 mm into the piece and back at (718.2994, 209.197) mm: a slit notch
    slit = np.array([0.7182994, 0.209197])
    assert np.hypot(*(front.outline - slit).T).min() < 1e-9
    assert np.hypot(*(front.notches - slit).T).min() < 1e-9
    assert not np.any(np.hypot(*(front.outline - [0.7282993, 0.209197]).T) < 1e-6)


# --- synthetic AAMA files ------------------------------------------------------------------------------


def aama_doc(units: str = "METRIC", sample: str = "M"):
    doc = ezdxf.new("R12")
    msp = doc.modelspace()
    for k, t in enumerate(["Style Name: test", f"Sample Size: {sample}", f"Units: {units}"]):
        msp.add_text(t, dxfattribs={"layer": "1", "insert": (0, -10 * k)})
    return doc


def aama_block(doc, name: str, size: str, parts, *, grain=((50, 20), (50, 80)), texts=()):
    block = doc.blocks.new(f"{name}_{size}")
    for part in parts:
        block.add_polyline2d(part, dxfattribs={"layer": "1"})
    if grain is not None:
        block.add_line(*grain, dxfattribs={"layer": "7"})
    for t in (f"Piece Name: {name}", f"Size: {size}", *texts):
        block.add_text(t, dxfattribs={"layer": "1"})
    doc.modelspace().add_blockref(block.name, (0, 0))
    return block


SQUARE_SPLIT = [  # a 100 mm square as four open polylines; the third is drawn backwards
    [(0, 0), (50, 0), (100, 0)],
    [(100, 0), (100, 100)],
    [(0, 100), (50, 110), (100, 100)],
    [(0, 100), (0, 0)],
]


def test_split_boundary_is_chained_and_junctions_are_corners(tmp_path):
    doc = aama_doc()
    block = aama_block(
        doc, "front", "M", SQUARE_SPLIT, texts=["Quantity: 2", "Category: FRONT", "Annotation: x"]
    )
    block.add_point((50, 0), dxfattribs={"layer": "2"})  # a turn point inside the first polyline
    block.add_point((50, 0, 4), dxfattribs={"layer": "4"})
    block.add_point((30, 30), dxfattribs={"layer": "13"})
    block.add_line((10, 10), (90, 10), dxfattribs={"layer": "8"})
    block.add_polyline2d([(40, 40), (60, 40), (60, 60), (40, 60)], close=True, dxfattribs={"layer": "11"})
    path = tmp_path / "split.dxf"
    doc.saveas(path)
    p = read_dxf(path).piece("front")
    assert len(p.outline) == 6 and polygon_area(p.outline) > 0
    assert p.area == pytest.approx(0.1 * 0.1 + 0.5 * 0.1 * 0.01 - 0.02 * 0.02, rel=1e-12)
    corner_xy = {tuple(np.round(p.outline[i] * 1e3, 6)) for i in p.corners}
    assert corner_xy == {(0.0, 0.0), (50.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)}
    assert p.notches.tolist() == [[0.05, 0.0]] and p.drill_holes.tolist() == [[0.03, 0.03]]
    assert len(p.holes) == 1 and len(p.internal_lines) == 1
    assert (p.quantity, p.category, p.annotation, p.size) == (2, "FRONT", "x", "M")
    assert p.grain == pytest.approx((0.0, 1.0))


def test_default_size_is_the_sample_size(tmp_path):
    doc = aama_doc(sample="L")
    for size, s in (("S", 50), ("L", 100), ("XL", 120)):
        aama_block(doc, "back", size, [[(0, 0), (s, 0), (s, s), (0, s), (0, 0)]])
    path = tmp_path / "sizes.dxf"
    doc.saveas(path)
    assert list_sizes(path) == ["S", "L", "XL"]
    assert read_dxf(path).pieces[0].area == pytest.approx(0.01)
    assert read_dxf(path, size="S").pieces[0].area == pytest.approx(0.0025)


def test_missing_grain_line_defaults_to_plus_y_with_a_warning(tmp_path):
    doc = aama_doc()
    aama_block(doc, "yoke", "M", SQUARE_SPLIT, grain=None)
    path = tmp_path / "nograin.dxf"
    doc.saveas(path)
    with pytest.warns(UserWarning, match="yoke.*no grain line"):
        p = read_dxf(path).pieces[0]
    assert p.grain == (0.0, 1.0) and p.grain_line is None


def test_english_units_text(tmp_path):
    doc = aama_doc(units="ENGLISH")
    aama_block(doc, "a", "M", SQUARE_SPLIT)
    path = tmp_path / "inch.dxf"
    doc.saveas(path)
    assert read_dxf(path).pieces[0].perimeter == pytest.approx((400 + 2 * (np.hypot(50, 10) - 50)) * 0.0254)


def test_boundary_gap_names_file_and_piece(tmp_path):
    doc = aama_doc()
    parts = [list(p) for p in SQUARE_SPLIT]
    parts[1] = [(100, 0), (100, 97)]  # 3 mm short of the next piece
    aama_block(doc, "sleeve", "M", parts)
    path = tmp_path / "gap.dxf"
    doc.saveas(path)
    with pytest.raises(
        PatternError, match=r"gap\.dxf: sleeve \(block sleeve_M\): boundary does not close: gap of 3"
    ):
        read_dxf(path)


def test_self_intersecting_piece_named(tmp_path):
    doc = aama_doc()
    aama_block(doc, "twisted", "M", [[(0, 0), (100, 100), (100, 0), (0, 100), (0, 0)]])
    path = tmp_path / "twist.dxf"
    doc.saveas(path)
    with pytest.raises(PatternError, match=r"twist\.dxf: twisted: outline intersects itself"):
        read_dxf(path)


def test_zero_area_piece_named(tmp_path):
    doc = aama_doc()
    aama_block(doc, "sliver", "M", [[(0, 0), (100, 0), (50, 0), (0, 0)]])
    path = tmp_path / "sliver.dxf"
    doc.saveas(path)
    with pytest.raises(PatternError, match=r"sliver\.dxf: sliver"):
        read_dxf(path)


def test_unknown_units_text(tmp_path):
    doc = aama_doc(units="CUBITS")
    aama_block(doc, "a", "M", SQUARE_SPLIT)
    path = tmp_path / "cubits.dxf"
    doc.saveas(path)
    with pytest.raises(PatternError, match=r"cubits\.dxf: unknown units 'CUBITS'.*--units"):
        read_dxf(path)
    assert read_dxf(path, units="mm").pieces


def test_duplicate_piece_in_one_size(tmp_path):
    doc = aama_doc()
    aama_block(doc, "a", "M", SQUARE_SPLIT)
    block = doc.blocks.new("a_copy")
    block.add_polyline2d([(0, 0), (10, 0), (10, 10)], close=True, dxfattribs={"layer": "1"})
    block.add_line((5, 1), (5, 8), dxfattribs={"layer": "7"})
    block.add_text("Piece Name: a", dxfattribs={"layer": "1"})
    block.add_text("Size: M", dxfattribs={"layer": "1"})
    path = tmp_path / "dup.dxf"
    doc.saveas(path)
    with pytest.raises(PatternError, match=r"dup\.dxf: a: two blocks of size 'M'"):
        read_dxf(path)


def test_truncated_real_file(ksons, tmp_path):
    data = (ksons / "clo-pattern.dxf").read_bytes()
    path = tmp_path / "clo-cut.dxf"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(PatternError, match=r"clo-cut\.dxf"):
        read_dxf(path)
