"""Piece operations: copy, mirror, delete, rename, with seams following."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import PatternError
from efabric.patterns.operations import copy_piece, delete_piece, mirror_piece, mirrored, rename_piece
from efabric.patterns.pieces import Pattern, Piece, polygon_area
from efabric.patterns.seams import BoundaryRange, Seam, range_points

# An asymmetric CCW pentagon, so a wrong reflection cannot coincide with the right one.
OUTLINE = np.array([[0.0, 0.0], [0.3, 0.0], [0.35, 0.2], [0.1, 0.3], [0.0, 0.15]])


def pattern() -> tuple[Pattern, list[Seam]]:
    a = Piece(
        "a",
        OUTLINE,
        grain=(0.0, 1.0),
        corners=(1, 3),
        belt_points=(2,),
        mirror_line=np.array([[0.0, 0.0], [0.0, 1.0]]),
        notches=np.array([[0.3, 0.0]]),
    )
    b = Piece("b", OUTLINE + 1.0)
    seams = [
        Seam(BoundaryRange("a", 1, 3), BoundaryRange("b", 1, 3), "s1"),
        Seam(BoundaryRange("b", 4, 0), BoundaryRange("b", 0, 1), "s2"),
    ]
    return Pattern([a, b]), seams


def test_mirror_about_mirror_line_negates_x_keeps_ccw_and_vertex_zero():
    p, _ = pattern()
    m = mirrored(p.piece("a"), "mirror")
    assert polygon_area(m.outline) > 0
    np.testing.assert_allclose(m.outline[0], [0.0, 0.0])
    # old vertex i is new vertex -i mod n, at the reflected position
    for i in range(5):
        np.testing.assert_allclose(m.outline[(-i) % 5], OUTLINE[i] * [-1, 1])
    assert m.corners == (2, 4) and m.belt_points == (3,)
    np.testing.assert_allclose(m.notches, [[-0.3, 0.0]])
    assert m.area == pytest.approx(p.piece("a").area, rel=1e-12)


def test_mirror_about_grain_through_centroid_and_grain_reflection():
    piece = Piece("g", OUTLINE, grain=(1.0, 1.0))
    m = mirrored(piece, "grain")
    np.testing.assert_allclose(m.grain, np.array([1.0, 1.0]) / np.sqrt(2), atol=1e-15)
    np.testing.assert_allclose(m.outline.mean(axis=0), OUTLINE.mean(axis=0), atol=1e-15)
    twice = mirrored(m, "grain")
    np.testing.assert_allclose(twice.outline, OUTLINE, atol=1e-15)
    across = mirrored(piece.with_(mirror_line=np.array([[0.0, 0.0], [1.0, 0.0]])), "mirror")
    np.testing.assert_allclose(across.grain, np.array([1.0, -1.0]) / np.sqrt(2), atol=1e-15)


def test_in_place_mirror_keeps_seams_on_the_same_physical_points():
    p, seams = pattern()
    before = range_points(p.piece("a"), seams[0].a)
    new_p, new_seams = mirror_piece(p, seams, "a", "mirror")
    after = range_points(new_p.piece("a"), new_seams[0].a)
    np.testing.assert_allclose(after, before * [-1, 1])
    assert new_seams[0].a.direction == -1
    assert new_seams[1] == seams[1]


def test_mirror_copy_adds_a_piece_and_mirror_without_line_fails():
    p, seams = pattern()
    new_p, new_seams = mirror_piece(p, seams, "a", "mirror", new_name="a_left")
    assert new_p.names() == ["a", "b", "a_left"] and new_seams == seams
    with pytest.raises(PatternError, match="no mirror line"):
        mirror_piece(p, seams, "b", "mirror")
    with pytest.raises(PatternError, match="use 'grain'"):
        mirror_piece(p, seams, "b", "sideways")


def test_copy_delete_rename():
    p, seams = pattern()
    c = copy_piece(p, "a", "a2")
    np.testing.assert_array_equal(c.piece("a2").outline, OUTLINE)
    with pytest.raises(PatternError, match="exists already"):
        copy_piece(c, "a", "a2")
    d, d_seams = delete_piece(p, seams, "a")
    assert d.names() == ["b"] and [s.name for s in d_seams] == ["s2"]
    r, r_seams = rename_piece(p, seams, "b", "back")
    assert r.names() == ["a", "back"]
    assert {r_seams[0].b.piece, r_seams[1].a.piece, r_seams[1].b.piece} == {"back"}
    with pytest.raises(PatternError, match="exists already"):
        rename_piece(p, seams, "b", "a")
    with pytest.raises(PatternError, match="no piece named"):
        delete_piece(p, seams, "zz")
    assert p.names() == ["a", "b"], "operations must not change their input"
