"""Readers that refuse what they cannot honour (issue 20): GarmentCode specifications and DXF files
with bad types, NaN, overflow, recursion or absurd sizes give one PatternError naming the file and
the problem, never another exception, never silent acceptance, never runaway time or memory.

The fuzz tests mutate real inputs (the bundled skirt DXF, a GarmentCode specification) with a seeded
generator; every outcome must be a finite result or an EfabricError, each within a few seconds.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import random
import re
import sys
import time
import warnings
from pathlib import Path

import ezdxf
import numpy as np
import pytest

from efabric.errors import EfabricError, PatternError
from efabric.patterns.dxf import read_dxf
from efabric.patterns.garmentcode import load_garmentcode
from efabric.patterns.pipeline import bundled_garment_files
from efabric.patterns.regularise import regularise, regularise_pattern

SKIRT = bundled_garment_files("skirt")[0]
# EFABRIC_FUZZ_SCALE=10 runs ten times the cases (the campaign in docs/reliability.md)
SCALE = int(os.environ.get("EFABRIC_FUZZ_SCALE", "1"))
CASE_SECONDS = 5.0  # each fuzz case must finish within this
DXF_CASES = 160 * SCALE  # per source file
GARMENTCODE_CASES = 160 * SCALE  # per source specification


# --------------------------------------------------------------------------------------------------
# GarmentCode


def square_spec() -> dict:
    """A two-panel specification with straight, quadratic, cubic and circle edges and two stitches."""

    def panel(dz: float) -> dict:
        return {
            "vertices": [[0, 0], [40, 0], [40, 60], [0, 60]],
            "edges": [
                {"endpoints": [0, 1], "curvature": {"type": "quadratic", "params": [[0.5, 0.1]]}},
                {"endpoints": [1, 2]},
                {"endpoints": [2, 3], "curvature": {"type": "circle", "params": [50, False, True]}},
                {"endpoints": [3, 0], "curvature": {"type": "cubic", "params": [[0.3, 0.1], [0.7, -0.1]]}},
            ],
            "translation": [0, 100, dz],
            "rotation": [0, 0, 0],
        }

    return {
        "pattern": {
            "panels": {"front": panel(20), "back": panel(-20)},
            "stitches": [
                [{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}],
                [{"panel": "front", "edge": 3}, {"panel": "back", "edge": 1}],
            ],
        },
        "properties": {"units_in_meter": 100, "curvature_coords": "relative"},
    }


def write_spec(tmp_path: Path, spec, name: str = "spec.json") -> Path:
    path = tmp_path / name
    path.write_text(spec if isinstance(spec, str) else json.dumps(spec))
    return path


def refused(tmp_path: Path, spec, match: str) -> PatternError:
    path = write_spec(tmp_path, spec)
    with pytest.raises(PatternError, match=match) as info:
        load_garmentcode(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)
    return info.value


def edit(change) -> dict:
    spec = square_spec()
    change(spec)
    return spec


def front(spec) -> dict:
    return spec["pattern"]["panels"]["front"]


def test_the_square_spec_reads(tmp_path):
    spec = load_garmentcode(write_spec(tmp_path, square_spec()))
    assert [p.name for p in spec.pattern.pieces] == ["front", "back"]
    assert len(spec.seams) == 2


@pytest.mark.parametrize(
    "endpoints", [["0", 1], [0.0, 1], [False, True], [0, 1, 2], [0], None, [0, 9], [-1, 1]]
)
def test_endpoints_must_be_two_vertex_indices(tmp_path, endpoints):
    def change(s):
        front(s)["edges"][0]["endpoints"] = endpoints

    refused(tmp_path, edit(change), r"front: edge 0")


def test_self_and_duplicate_stitches(tmp_path):
    def self_stitch(s):
        s["pattern"]["stitches"].append([{"panel": "front", "edge": 0}, {"panel": "front", "edge": 0}])

    def duplicate(s):
        s["pattern"]["stitches"].append([{"panel": "back", "edge": 3}, {"panel": "front", "edge": 1}])

    refused(tmp_path, edit(self_stitch), r"stitch 2: edge 0 of panel 'front' is stitched to itself")
    refused(tmp_path, edit(duplicate), r"stitch 2: the same edges as stitch 0")


@pytest.mark.parametrize("side", [{"panel": "front", "edge": "1"}, {"panel": "front", "edge": 1.0},
                                  {"panel": "front", "edge": True}, {"panel": 3, "edge": 1}, [1, 2]])
def test_stitch_sides_are_checked(tmp_path, side):
    def change(s):
        s["pattern"]["stitches"][0][0] = side

    refused(tmp_path, edit(change), r"stitch 0: a stitch side")


@pytest.mark.parametrize("radius", [0, -3, 1e200, "5", True])
def test_circle_radius(tmp_path, radius):
    def change(s):
        front(s)["edges"][2]["curvature"]["params"][0] = radius

    refused(tmp_path, edit(change), r"front edge 2: (circle radius|a circle curvature)")


@pytest.mark.parametrize("params", [[[0.5, 1e200]], [[0.5]], [["a", 0]], [[0.5, 0.1], [0.5, 0.1]], "x"])
def test_control_points(tmp_path, params):
    def change(s):
        front(s)["edges"][0]["curvature"]["params"] = params

    refused(tmp_path, edit(change), r"front edge 0: (control point|a control point|unsupported curvature)")


@pytest.mark.parametrize(
    ("literal", "match"),
    [("NaN", "NaN is not a finite number"), ("Infinity", "Infinity is not a finite number"),
     ("-Infinity", "Infinity is not a finite number"), ("1e400", "not a finite number"),
     ("1" + "0" * 30, "out of range")],
)
@pytest.mark.parametrize("where", ["rotation", "translation", "vertex"])
def test_non_finite_numbers_anywhere(tmp_path, literal, match, where):
    text = json.dumps(square_spec())
    old = {"rotation": '"rotation": [0, 0, 0]', "translation": '"translation": [0, 100, 20]',
           "vertex": '"vertices": [[0, 0]'}[where]
    new = old[: old.rindex(", ") + 2] + literal + old[old.rindex("]"):]
    assert old in text
    refused(tmp_path, text.replace(old, new, 1), match)


def test_rotation_translation_types_and_ranges(tmp_path):
    for key, value, match in [("rotation", [0, 0], "three numbers"),
                              ("rotation", [0, 0, True], "three numbers"),
                              ("rotation", [1e300, 0, 0], "beyond"), ("translation", [1e300, 0, 0], "100 m"),
                              ("translation", "0 0 0", "three numbers")]:
        def change(s, key=key, value=value):
            front(s)[key] = value

        refused(tmp_path, edit(change), rf"front: .*{match}")


@pytest.mark.parametrize("units", [1e-300, 1e300, 0, -1, "100", True])
def test_units_in_meter(tmp_path, units):
    refused(tmp_path, edit(lambda s: s["properties"].__setitem__("units_in_meter", units)), "units_in_meter")


def test_empty_panel_name(tmp_path):
    def change(s):
        s["pattern"]["panels"][""] = s["pattern"]["panels"].pop("front")
        s["pattern"]["stitches"] = []

    refused(tmp_path, edit(change), "empty name")


@pytest.mark.parametrize("depth", [100, 5000, 100_000])
def test_deep_nesting(tmp_path, depth):
    text = json.dumps(square_spec())[:-1] + ', "extra": ' + "[" * depth + "]" * depth + "}"
    refused(tmp_path, text, "nested deeper than 64")


def test_size_limits(tmp_path):
    def many_vertices(s):
        front(s)["vertices"] += [[1, 1]] * 20_000

    refused(tmp_path, edit(many_vertices), "20004 vertices, more than 10000")
    many = edit(lambda s: None)
    many["pattern"]["panels"] = {f"p{k}": front(square_spec()) for k in range(1001)}
    many["pattern"]["stitches"] = []
    refused(tmp_path, many, "1001 panels")
    refused(tmp_path, edit(lambda s: front(s)["vertices"].__setitem__(2, [4e4, 60])), "m across")


def test_sampling_estimate_refuses_before_allocating(tmp_path):
    path = write_spec(tmp_path, square_spec())
    t0 = time.perf_counter()
    with pytest.raises(PatternError, match=r"would make \d+ outline points, more than 200000"):
        load_garmentcode(path, chord_tolerance=1e-15)
    assert time.perf_counter() - t0 < 5
    for tol in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(PatternError, match="chord tolerance"):
            load_garmentcode(path, chord_tolerance=tol)


def test_zero_length_edge(tmp_path):
    refused(tmp_path, edit(lambda s: front(s)["vertices"].__setitem__(1, [0, 0])), "zero length")


# --------------------------------------------------------------------------------------------------
# DXF


def new_doc():
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4  # mm
    return doc


def square(layout, side: float = 100.0, **kw) -> None:
    layout.add_lwpolyline([(0, 0), (side, 0), (side, side), (0, side)], close=True, **kw)


def read_doc(tmp_path: Path, doc, name: str = "p.dxf", **options):
    path = tmp_path / name
    doc.saveas(path)
    return read_dxf(path, **options)


def dxf_refused(tmp_path: Path, doc, match: str, **options) -> PatternError:
    with pytest.raises(PatternError, match=match) as info:
        read_doc(tmp_path, doc, **options)
    assert str(tmp_path / "p.dxf") in str(info.value)
    assert "\n" not in str(info.value)
    return info.value


def test_dxf_huge_bulge_and_overflow(tmp_path):
    for bulge, match in [(1e300, "non-finite coordinate"), (1e6, "beyond 10000 m")]:
        doc = new_doc()
        doc.modelspace().add_lwpolyline([(0, 0, 0, 0, bulge), (100, 0), (100, 100)], format="xyseb",
                                        close=True)
        t0 = time.perf_counter()
        dxf_refused(tmp_path, doc, match)
        assert time.perf_counter() - t0 < 5
    doc = new_doc()
    doc.modelspace().add_lwpolyline([(0, 0), (1e300, 0), (1e300, 1e300)], close=True)
    dxf_refused(tmp_path, doc, "beyond 10000 m")


def test_dxf_arc_point_count_is_bounded(tmp_path):
    from efabric.patterns.dxf_common import MAX_CURVE_POINTS

    doc = new_doc()
    doc.modelspace().add_circle((0, 0), 5e6)  # 5 km: within the coordinate limit
    assert read_doc(tmp_path, doc).pieces  # about 7,000 chords within 0.5 mm
    match = rf"needs \d+ points at this chord tolerance, more than {MAX_CURVE_POINTS}"
    err = dxf_refused(tmp_path, doc, match, chord_tolerance=1e-9)
    assert "CIRCLE" in str(err)


def test_dxf_nan_and_negative_radius(tmp_path):
    doc = new_doc()
    doc.modelspace().add_lwpolyline([(0, 0), (math.nan, 0), (100, 100)], close=True)
    dxf_refused(tmp_path, doc, "non-finite coordinate")
    doc = new_doc()
    doc.modelspace().add_circle((0, 0), -5)
    dxf_refused(tmp_path, doc, "CIRCLE .*radius must be a positive number, got -5")
    doc = new_doc()
    square(doc.modelspace())
    doc.modelspace().add_line((10, 10), (math.nan, 20))
    dxf_refused(tmp_path, doc, "LINE .*non-finite coordinate")


def test_dxf_recursive_and_deep_blocks(tmp_path):
    doc = new_doc()
    block = doc.blocks.new("B")
    square(block)
    block.add_blockref("B", (1, 1))
    doc.modelspace().add_blockref("B", (0, 0))
    dxf_refused(tmp_path, doc, "recursive block reference: B -> B")
    doc = new_doc()
    a, b = doc.blocks.new("A"), doc.blocks.new("B")
    square(a)
    a.add_blockref("B", (0, 0))
    b.add_blockref("A", (0, 0))
    doc.modelspace().add_blockref("A", (0, 0))
    dxf_refused(tmp_path, doc, "recursive block reference: A -> B -> A")
    doc = new_doc()
    for k in range(20):
        blk = doc.blocks.new(f"L{k}")
        if k == 19:
            square(blk)
        else:
            blk.add_blockref(f"L{k + 1}", (0, 0))
    doc.modelspace().add_blockref("L0", (0, 0))
    dxf_refused(tmp_path, doc, "nested deeper than 16")


def test_dxf_block_expansion_is_bounded(tmp_path):
    doc = new_doc()
    for k in range(8):  # 10^8 squares if expanded
        blk = doc.blocks.new(f"L{k}")
        for j in range(10):
            if k == 7:
                square(blk, 1 + j)
            else:
                blk.add_blockref(f"L{k + 1}", (j * 200, 0))
    doc.modelspace().add_blockref("L0", (0, 0))
    t0 = time.perf_counter()
    dxf_refused(tmp_path, doc, "more than 50000 curves")
    assert time.perf_counter() - t0 < 5


def test_dxf_duplicate_outline_is_dropped_with_a_warning(tmp_path):
    doc = new_doc()
    square(doc.modelspace())
    square(doc.modelspace())
    with pytest.warns(UserWarning, match="contour 2 is drawn twice .* the copy is ignored"):
        pattern = read_doc(tmp_path, doc)
    (piece,) = pattern.pieces
    assert piece.holes == ()
    assert len(piece.outline) == 4


def test_dxf_holes_covering_the_piece_are_refused(tmp_path):
    doc = new_doc()
    square(doc.modelspace())
    doc.modelspace().add_lwpolyline([(0, 0), (100, 0), (100, 100), (0, 100)], close=True)  # same
    e = 1e-6
    doc.modelspace().add_lwpolyline([(e, e), (100 - e, e), (100 - e, 100 - 2 * e)], close=True)
    doc.modelspace().add_lwpolyline([(e, 2 * e), (100 - 2 * e, 100 - e), (e, 100 - e)], close=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dxf_refused(tmp_path, doc, "holes cover the whole piece")


def test_dxf_undecodable_bytes_are_escaped_in_logs_warnings_and_errors(tmp_path, caplog):
    """A byte that is not UTF-8 reaches ezdxf's log (and our warning) and an error message as an
    escape, never as a lone surrogate that a log handler, a terminal or a test runner cannot write."""
    doc = new_doc()
    square(doc.modelspace())
    doc.saveas(tmp_path / "good.dxf")
    data = (tmp_path / "good.dxf").read_bytes()
    assert b"0\nCLASS\n" in data and b"\n100\nAcDbEntity" in data
    (tmp_path / "entity.dxf").write_bytes(data.replace(b"0\nCLASS\n", b"0\n\xc3LASS\n", 1))
    with caplog.at_level(logging.WARNING, logger="ezdxf"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert read_dxf(tmp_path / "entity.dxf").pieces
    texts = [r.getMessage() for r in caplog.records] + [str(w.message) for w in caught]
    assert any("\\udcc3LASS" in t for t in texts)
    for t in texts:
        t.encode("utf-8")
    (tmp_path / "code.dxf").write_bytes(data.replace(b"\n100\nAcDbEntity", b"\n1\xc30\nAcDbEntity", 1))
    with pytest.raises(PatternError, match="not a readable DXF file") as info:
        read_dxf(tmp_path / "code.dxf")
    assert "\\udcc3" in str(info.value)
    str(info.value).encode("utf-8")


def test_dxf_crossing_contours_are_separate_pieces(tmp_path):
    """Two contours that cross are two pieces (neither is a hole of the other); a contour wholly
    inside the second is that one's hole. Judged by whole contours, not by one vertex of each."""
    doc = new_doc()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (100, 0), (100, 100), (0, 100)], close=True)
    msp.add_lwpolyline([(50, 50), (140, 50), (140, 140), (50, 140)], close=True)  # starts in the first
    msp.add_lwpolyline([(120, 120), (130, 120), (130, 130), (120, 130)], close=True)  # in the second only
    pieces = sorted(read_doc(tmp_path, doc, units="mm").pieces, key=lambda p: -p.area)
    assert [len(p.holes) for p in pieces] == [0, 1]
    assert [p.area for p in pieces] == pytest.approx([0.1**2, 0.09**2 - 0.01**2], rel=1e-12)


def test_dxf_zero_area_outline(tmp_path):
    doc = new_doc()
    doc.modelspace().add_lwpolyline([(0, 0), (100, 0), (200, 0)], close=True)
    dxf_refused(tmp_path, doc, "zero-area")


# --------------------------------------------------------------------------------------------------
# regularise settings and resource limits


def skirt():
    return read_dxf(SKIRT)


@pytest.mark.parametrize(
    ("settings", "match"),
    [({"corner_angle": math.nan, "spacing": 0.02}, "corner angle"),
     ({"corner_angle": -5.0, "spacing": 0.02}, "corner angle"),
     ({"spacing": math.nan}, "spacing"), ({"spacing": math.inf}, "spacing"), ({"spacing": -1.0}, "spacing"),
     ({"points_per_side": -1}, "points per side"), ({"points_per_side": 2.5}, "points per side"),
     ({"spacing": 0.02, "grading": math.nan}, "grading"),
     ({"spacing": 1e-7}, r"about \d\.\d+e\+07 boundary points, more than the limit of 200000"),
     ({"points_per_side": 100_000_000}, r"boundary points, more than the limit of 200000 \(use a larger"
                                        r" --spacing or fewer --points-per-side")],
)
def test_regularise_refuses_before_work(settings, match):
    pattern = skirt()
    t0 = time.perf_counter()
    with pytest.raises(PatternError, match=match):
        regularise_pattern(pattern, [], **settings)
    with pytest.raises(PatternError, match=match):
        regularise(pattern.pieces[0], **settings)
    assert time.perf_counter() - t0 < 2


def test_regularise_limit_can_be_raised():
    pattern = skirt()
    with pytest.raises(PatternError, match="limit of 1000"):
        regularise_pattern(pattern, [], spacing=0.002, max_points=1000)
    result, _ = regularise_pattern(pattern, [], spacing=0.002, max_points=10_000)
    assert sum(len(p.outline) for p in result.pieces) > 1000


def test_cli_import_refuses_points_per_side_and_leaves_no_temp_folder(tmp_path, capsys):
    from efabric.cli.main import main

    out = tmp_path / "proj"
    for options in (["--points-per-side", "100000000"], ["--spacing", "1e-7"], ["--corner-angle", "nan"]):
        old = sys.argv
        sys.argv = ["efabric", "pattern", "import", str(SKIRT), "-o", str(out), *options]
        try:
            with pytest.raises(SystemExit) as info:
                main()
        finally:
            sys.argv = old
        _, err = capsys.readouterr()
        assert info.value.code == 2, err
        assert len(err.strip().splitlines()) == 1, err
        assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------------
# fuzzing

WEIRD_NUMBERS = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-1", "0.0", "1e20", "-0", "x",
                 "", "1" * 40, "3.5", "99999999"]


def mutate_dxf_lines(lines: list[str], rng: random.Random) -> list[str]:
    """One to four random edits of a DXF's group-code/value lines."""
    lines = list(lines)
    for _ in range(rng.randint(1, 4)):
        if len(lines) < 2:
            break
        k = rng.randrange(len(lines))
        op = rng.random()
        if op < 0.45:  # a value line: weird number
            k = k | 1 if k | 1 < len(lines) else k
            lines[k] = rng.choice(WEIRD_NUMBERS)
        elif op < 0.6:
            del lines[k]
        elif op < 0.7:
            lines.insert(k, lines[rng.randrange(len(lines))])
        elif op < 0.8:  # a group code line: another code
            k = k & ~1
            lines[k] = str(rng.choice([0, 8, 10, 20, 40, 42, 50, 51, 70, 90, 2]))
        elif op < 0.9:  # a slice copied elsewhere (duplicated entities)
            a = rng.randrange(len(lines))
            lines[k:k] = lines[a:a + rng.randrange(2, 60)]
        else:
            lines = lines[: rng.randrange(len(lines))]  # truncated
    return lines


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        if len(b) < 2:
            break
        k = rng.randrange(len(b))
        op = rng.random()
        if op < 0.5:
            b[k] ^= 1 << rng.randrange(8)
        elif op < 0.75:
            b.insert(k, rng.randrange(256))
        else:
            del b[k]
    return bytes(b)


def check_pattern(pattern) -> None:
    for piece in pattern.pieces:
        assert np.all(np.isfinite(piece.outline))
        for h in piece.holes:
            assert np.all(np.isfinite(h))


def run_case(fn) -> str:
    """'ok' or 'refused'; any other exception fails the test; so does a case over CASE_SECONDS."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fn()
            outcome = "ok"
        except EfabricError as exc:
            assert str(exc).strip(), "an empty error message"
            outcome = "refused"
    elapsed = time.perf_counter() - t0
    assert elapsed < CASE_SECONDS, f"case took {elapsed:.1f} s"
    return outcome


NUMERIC_CODES = {"10", "20", "11", "21", "40", "41", "42", "50", "51", "70", "90"}
PARSEABLE = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-1", "-1e6", "1e6", "1e9", "0.0001",
             "360", "-360", "1e20", "3"]
INTEGERS = ["0", "1", "-1", "7", "99999", "2147483647", "128"]
CURVE_NAMES = ("LWPOLYLINE", "POLYLINE", "LINE", "ARC", "CIRCLE", "SPLINE")


def mutate_dxf_values(lines: list[str], rng: random.Random) -> list[str]:
    """One to three numbers of entities (coordinates, radii, bulges, angles, flags, counts) set to
    values that still parse, or a whole entity copied (a contour drawn twice)."""
    lines = list(lines)
    numeric = [k for k in range(0, len(lines) - 1, 2) if lines[k].strip() in NUMERIC_CODES]
    for _ in range(rng.randint(1, 3)):
        if rng.random() < 0.8 and numeric:
            k = rng.choice(numeric) + 1
            integer = lines[k - 1].strip() in ("70", "90")
            lines[k] = rng.choice(INTEGERS if integer else PARSEABLE)
        else:
            starts = [k for k in range(0, len(lines) - 1, 2) if lines[k].strip() == "0"
                      and lines[k + 1].strip() in CURVE_NAMES]
            if starts:
                a = rng.choice(starts)
                b = next((k for k in range(a + 2, len(lines) - 1, 2) if lines[k].strip() == "0"
                          and lines[k + 1].strip() not in ("VERTEX", "SEQEND")), len(lines))
                lines[b:b] = lines[a:b]
    return lines


def generic_dxf(path: Path) -> Path:
    """A generic CAD DXF: a polyline with bulges and a hole, LINE/ARC chains, a circle, an ellipse,
    a spline, a block reference and a text label. The same bytes on every run (R2000 writes a
    fixed list of classes; dates, GUIDs and ezdxf's stamp fixed), so the seeded mutations are too."""
    doc = ezdxf.new("R2000")
    doc.units = 4  # mm
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0, 0, 0, 0.3), (300, 0), (300, 400, 0, 0, -0.2), (0, 400)], format="xyseb",
                       close=True)
    msp.add_circle((150, 200), 30)
    msp.add_text("FRONT", dxfattribs={"insert": (100, 100)})
    msp.add_line((400, 0), (600, 0))
    msp.add_arc((600, 100), 100, -90, 90)
    msp.add_line((600, 200), (400, 200))
    msp.add_line((400, 200), (400, 0))
    msp.add_ellipse((900, 200), major_axis=(150, 0), ratio=0.5)
    msp.add_spline([(1200, 0), (1400, 100), (1300, 300), (1200, 0)])
    block = doc.blocks.new("PIECE")
    square(block, 80)
    msp.add_blockref("PIECE", (0, 600))
    fixed = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        doc.saveas(path)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = fixed
    # ezdxf's own stamp ("1.4.5 @ <when written>") is the one time left
    text = re.sub(r"^(\S+ @ )\S+$", r"\g<1>2000-01-01T00:00:00+00:00", path.read_text(), flags=re.M)
    path.write_text(text)
    return path


@pytest.mark.parametrize("source", ["skirt", "generic", "jblockcreator"])
def test_fuzz_dxf(tmp_path, request, source):
    """Seeded mutations of a DXF (the bundled AAMA skirt, a generic CAD file made here, a real
    jblockcreator export): a finite pattern (regularised too) or a PatternError."""
    if source == "skirt":
        original = SKIRT
    elif source == "generic":
        original = generic_dxf(tmp_path / "generic.dxf")
    else:
        original = request.getfixturevalue("real_data") / "jblockcreator" / "Skirt_Front_Block.dxf"
        if not original.is_file():
            pytest.skip(f"{original} is not present")
    assert read_dxf(original, units="mm").pieces
    lines = original.read_text(encoding="utf-8", errors="replace").splitlines()
    data = original.read_bytes()
    rng = random.Random(source)
    outcomes = {"ok": 0, "refused": 0}
    for case in range(DXF_CASES):
        path = tmp_path / f"case{case % 4}.dxf"
        if case % 4 == 3:
            path.write_bytes(mutate_bytes(data, rng))
        elif case % 4 == 0:
            path.write_text("\n".join(mutate_dxf_lines(lines, rng)) + "\n", encoding="utf-8")
        else:
            path.write_text("\n".join(mutate_dxf_values(lines, rng)) + "\n", encoding="utf-8")

        def read(path=path, case=case):
            pattern = read_dxf(path, units="mm")
            check_pattern(pattern)
            if case % 2 == 0:
                result, _ = regularise_pattern(pattern, [], spacing=0.02)
                check_pattern(result)

        try:
            outcomes[run_case(read)] += 1
        except AssertionError:
            raise
        except BaseException as exc:
            pytest.fail(f"case {case}: {type(exc).__name__}: {exc}")
    assert sum(outcomes.values()) == DXF_CASES
    assert outcomes["refused"] > 0 and outcomes["ok"] > 0


def mutate_tree(spec, rng: random.Random):
    """One to three random edits of a parsed specification: a leaf or container replaced by an odd
    value, a key deleted, a list item duplicated or deleted, a number scaled; or (one case in four)
    every number nudged by up to 20 % (plausible specifications that reach the geometry checks)."""
    spec = copy.deepcopy(spec)
    if rng.random() < 0.25:
        return nudge(spec, rng)
    odd = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0, -1, 0.0, True, False, None, "x", "",
           [], {}, [0, 1, 2], [0.5], 10**30, 2**31, -(2**31), [[0, 0]],
           {"type": "circle", "params": [0, 1, 1]},
           {"type": "quadratic", "params": [[0.5, 1e9]]}, {"type": "circle", "params": [1e-9, 0, 0]}]
    for _ in range(rng.randint(1, 3)):
        parents = []
        stack = [spec]
        while stack:
            node = stack.pop()
            items = list(node.items()) if isinstance(node, dict) else list(enumerate(node))
            for key, value in items:
                parents.append((node, key))
                if isinstance(value, dict | list):
                    stack.append(value)
        node, key = rng.choice(parents)
        op = rng.random()
        if op < 0.6:
            node[key] = copy.deepcopy(rng.choice(odd))
        elif op < 0.75:
            del node[key]
        elif op < 0.9 and isinstance(node, list):
            node.insert(key, copy.deepcopy(node[key]))
        elif isinstance(node[key], int | float) and not isinstance(node[key], bool):
            node[key] = node[key] * rng.choice([-1, 1e6, 1e-6, 1e12])
    return spec


def nudge(value, rng: random.Random):
    """`value` with every float scaled by a random factor in [0.8, 1.2] (integers kept: indices)."""
    if isinstance(value, dict):
        return {k: nudge(v, rng) for k, v in value.items()}
    if isinstance(value, list):
        return [nudge(v, rng) for v in value]
    if isinstance(value, float):
        return value * rng.uniform(0.8, 1.2)
    return value


@pytest.mark.parametrize("source", ["square", "dress_pencil"])
def test_fuzz_garmentcode(tmp_path, request, source):
    """Seeded tree and byte mutations of a specification: a finite result or a PatternError."""
    if source == "square":
        spec = square_spec()
    else:
        path = request.getfixturevalue("real_data") / "garmentcode" / "dress_pencil_specification.json"
        if not path.is_file():
            pytest.skip(f"{path} is not present")
        spec = json.loads(path.read_text())
    text = json.dumps(spec).encode()
    rng = random.Random(2020)
    outcomes = {"ok": 0, "refused": 0}
    for case in range(GARMENTCODE_CASES):
        path = tmp_path / "case.json"
        if case % 5 == 4:
            path.write_bytes(mutate_bytes(text, rng))
        else:
            path.write_text(json.dumps(mutate_tree(spec, rng), allow_nan=True))

        def read(path=path):
            gc = load_garmentcode(path)
            check_pattern(gc.pattern)
            for p in gc.placements.values():
                assert np.all(np.isfinite(p.matrix())) and np.all(np.isfinite(p.translation))

        try:
            outcomes[run_case(read)] += 1
        except AssertionError:
            raise
        except BaseException as exc:
            pytest.fail(f"case {case}: {type(exc).__name__}: {exc}")
    assert outcomes["refused"] > 0 and outcomes["ok"] > 0
