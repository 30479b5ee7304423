"""AAMA DXF writer: exact round trips through read_dxf, reproducible bytes, bundled samples current."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from polygon_strategies import star_polygons

from efabric.errors import PatternError
from efabric.patterns.dxf import read_dxf
from efabric.patterns.dxf_write import write_aama_dxf
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.samples import dress, skirt
from efabric.patterns.validate import segment_crossings

GARMENTS = Path(__file__).resolve().parents[2] / "src" / "efabric" / "data" / "garments"


def assert_same_piece(a: Piece, b: Piece, tol: float = 1e-9) -> None:
    assert a.name == b.name
    np.testing.assert_allclose(b.outline, a.outline, rtol=0, atol=tol)
    assert len(a.holes) == len(b.holes)
    for ha, hb in zip(a.holes, b.holes, strict=True):
        np.testing.assert_allclose(hb, ha, rtol=0, atol=tol)
    np.testing.assert_allclose(b.notches.reshape(-1, 2), a.notches.reshape(-1, 2), rtol=0, atol=tol)
    np.testing.assert_allclose(b.drill_holes.reshape(-1, 2), a.drill_holes.reshape(-1, 2), rtol=0, atol=tol)
    assert len(a.internal_lines) == len(b.internal_lines)
    for la, lb in zip(a.internal_lines, b.internal_lines, strict=True):
        np.testing.assert_allclose(lb, la, rtol=0, atol=tol)
    assert (a.mirror_line is None) == (b.mirror_line is None)
    if a.mirror_line is not None:
        np.testing.assert_allclose(b.mirror_line, a.mirror_line, rtol=0, atol=tol)
    np.testing.assert_allclose(b.grain, a.grain, rtol=0, atol=1e-12)
    assert b.corners == a.corners
    assert (b.quantity, b.size, b.category, b.annotation) == (a.quantity, a.size, a.category, a.annotation)


def full_piece() -> Piece:
    t = np.linspace(0, 2 * np.pi, 37)[:-1]
    outline = np.column_stack([0.31 * np.cos(t) + 0.123456789, 0.2 * np.sin(t) - 0.987654321])
    hole = np.column_stack([0.05 * np.cos(t) + 0.12, 0.04 * np.sin(t) - 0.98])
    return Piece(
        name="FRONT PANEL_1",
        outline=outline,
        holes=(hole,),
        grain=(math.cos(0.3), math.sin(0.3)),
        notches=outline[[3, 20]],
        drill_holes=np.array([[0.2, -0.95]]),
        internal_lines=(
            np.array([[0.0, -1.0], [0.1, -1.05], [0.2, -1.0]]),
            np.array([[0.0, -0.9], [0.05, -0.9], [0.05, -0.85], [0.0, -0.9]]),  # a closed mark
        ),
        mirror_line=outline[[0, 18]],
        corners=(0, 9, 18, 27),
        quantity=2,
        size="38",
        category="FRONT",
        annotation="2X SHELL",
    )


def test_round_trip_of_every_field(tmp_path):
    pattern = Pattern([full_piece(), Piece("yoke", np.array([[0, 0], [0.2, 0], [0.1, 0.1]]), size="38")])
    path = write_aama_dxf(pattern, tmp_path / "out" / "p.dxf")
    back = read_dxf(path)
    assert back.units == "mm" and back.names() == pattern.names()
    for a, b in zip(pattern.pieces, back.pieces, strict=True):
        assert_same_piece(a, b)


def test_grain_line_is_kept_when_it_matches_the_grain(tmp_path):
    piece = Piece("p", np.array([[0, 0], [1, 0], [1, 1]]), grain_line=np.array([[0.5, 0.2], [0.5, 0.7]]))
    back = read_dxf(write_aama_dxf(Pattern([piece]), tmp_path / "g.dxf")).pieces[0]
    np.testing.assert_allclose(back.grain_line, piece.grain_line, atol=1e-12)


def test_same_pattern_gives_the_same_bytes(tmp_path):
    pattern = Pattern([full_piece()])
    a = write_aama_dxf(pattern, tmp_path / "a.dxf").read_bytes()
    b = write_aama_dxf(pattern, tmp_path / "b.dxf", style="a").read_bytes()
    assert a == b


@pytest.mark.parametrize("draft", [skirt, dress])
def test_samples_round_trip(tmp_path, draft):
    pattern, _ = draft()
    back = read_dxf(write_aama_dxf(pattern, tmp_path / "s.dxf"))
    for a, b in zip(pattern.pieces, back.pieces, strict=True):
        assert_same_piece(a, b)


@pytest.mark.parametrize(("name", "draft"), [("skirt", skirt), ("dress", dress)])
def test_bundled_garments_match_the_drafting_code(name, draft):
    # regenerate with examples/make_sample_garments.py when this fails
    pattern, _ = draft()
    bundled = read_dxf(GARMENTS / f"{name}.dxf")
    assert bundled.names() == pattern.names()
    for a, b in zip(pattern.pieces, bundled.pieces, strict=True):
        assert_same_piece(a, b)


def test_bad_patterns_write_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(PatternError, match="no pieces"):
        write_aama_dxf(Pattern([]), out / "empty.dxf")
    tri = np.array([[0, 0], [1, 0], [0, 1]])
    with pytest.raises(PatternError, match="several sizes"):
        write_aama_dxf(Pattern([Piece("a", tri, size="S"), Piece("b", tri, size="M")]), out / "mixed.dxf")
    with pytest.raises(PatternError, match="one non-blank line"):
        write_aama_dxf(Pattern([Piece("a\nb", tri)]), out / "nl.dxf")
    assert not out.exists() or not any(out.iterdir())


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(outline=star_polygons(0.05, 1.0, max_offset=5.0, min_edge=1e-3), grain=st.floats(-math.pi, math.pi))
def test_random_pieces_round_trip(tmp_path, outline, grain):
    if segment_crossings(outline):
        return
    piece = Piece("p", outline, grain=(math.cos(grain), math.sin(grain)), corners=(0, len(outline) - 1))
    back = read_dxf(write_aama_dxf(Pattern([piece]), tmp_path / "r.dxf")).pieces[0]
    assert_same_piece(piece, back)


def test_any_piece_name_survives(tmp_path):
    # DXF forbids <>/\":;?*|=` in block names and compares them ignoring case; the names live in the texts
    names = ["a/b", "*x", "x<y", "front left", "ünï", "a:b", "a_b", "A/B", 'q"\\r']
    tri = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])
    pattern = Pattern([Piece(n, tri * (k + 1)) for k, n in enumerate(names)])
    back = read_dxf(write_aama_dxf(pattern, tmp_path / "names.dxf"))
    assert back.names() == names
    assert [p.area for p in back.pieces] == pytest.approx([p.area for p in pattern.pieces], rel=1e-12)
