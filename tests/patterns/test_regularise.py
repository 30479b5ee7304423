"""Contour regularisation: sides split at sharp turns, points evenly spaced along each side."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.regularise import regularise, regularise_pattern, side_breaks, turning_angles
from efabric.patterns.seams import BoundaryRange, Seam, check_seams, range_points


def rectangle(w: float = 0.4, h: float = 0.2, per_side: int = 7) -> np.ndarray:
    """A CCW rectangle with irregularly spaced points on its sides."""
    rng = np.random.default_rng(1)
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)
    pts = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        t = np.sort(rng.uniform(0.05, 0.95, per_side))
        pts += [a] + [a + ti * (b - a) for ti in t]
    return np.array(pts)


def test_turning_angle_of_square_is_ninety_degrees_at_corners_zero_on_sides():
    loop = rectangle()
    angles = turning_angles(loop)
    assert np.allclose(angles[::8], 90.0)
    assert np.allclose(np.delete(angles, np.arange(0, 32, 8)), 0.0, atol=1e-9)
    assert list(side_breaks(loop, 30.0)) == [0, 8, 16, 24]


def test_points_per_side_spaces_each_side_evenly_and_keeps_corners_exactly():
    piece = Piece("r", rectangle())
    new, mapping = regularise(piece, points_per_side=3)
    assert mapping == {0: 0, 8: 4, 16: 8, 24: 12}
    assert len(new.outline) == 16
    np.testing.assert_array_equal(new.outline[[0, 4, 8, 12]], piece.outline[[0, 8, 16, 24]])
    seg = np.linalg.norm(np.diff(np.vstack([new.outline, new.outline[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(seg, np.repeat([0.1, 0.05, 0.1, 0.05], 4), rtol=1e-12)
    assert new.area == pytest.approx(piece.area, rel=1e-12)
    assert new.corners == (0, 4, 8, 12)


def test_spacing_rounds_segments_per_side_and_circle_without_corners_is_one_side():
    theta = np.sort(np.random.default_rng(2).uniform(0, 2 * np.pi, 200))
    circle = np.column_stack([np.cos(theta), np.sin(theta)]) * 0.1
    new, mapping = regularise(Piece("c", circle), spacing=0.01)
    perimeter = Piece("c", circle).perimeter
    assert len(new.outline) == round(perimeter / 0.01)
    assert list(mapping) == [0]
    np.testing.assert_array_equal(new.outline[0], circle[0])


def test_corners_and_belt_points_stay_vertices_and_are_remapped():
    piece = Piece("r", rectangle(), corners=(3,), belt_points=(5,))
    new, mapping = regularise(piece, points_per_side=2)
    assert 3 in mapping and 5 in mapping
    np.testing.assert_array_equal(new.outline[mapping[3]], piece.outline[3])
    np.testing.assert_array_equal(new.outline[mapping[5]], piece.outline[5])
    assert new.belt_points == (mapping[5],)


def test_holes_are_regularised_too():
    hole = rectangle(0.1, 0.1)[::-1] + 0.05
    new, _ = regularise(Piece("h", rectangle(), holes=(hole,)), points_per_side=1)
    assert len(new.holes[0]) == 8
    assert new.area == pytest.approx(0.4 * 0.2 - 0.01, rel=1e-12)


def test_bad_settings_are_pattern_errors():
    piece = Piece("r", rectangle())
    with pytest.raises(PatternError):
        regularise(piece)
    with pytest.raises(PatternError):
        regularise(piece, points_per_side=2, spacing=0.1)
    with pytest.raises(PatternError, match="outside"):
        regularise(piece.with_(corners=(99,)), points_per_side=2)


def test_regularise_pattern_keeps_seams_on_the_same_points_and_equal_counts():
    a = Piece("a", rectangle(0.4, 0.2))
    b = Piece("b", rectangle(0.4, 0.3, per_side=3))
    seams = [Seam(BoundaryRange("a", 2, 12), BoundaryRange("b", 4, 0, -1), "side")]
    before_a = range_points(a, seams[0].a)[[0, -1]]
    before_b = range_points(b, seams[0].b)[[0, -1]]
    pattern, new_seams = regularise_pattern(Pattern([a, b]), seams, spacing=0.03)
    s = new_seams[0]
    np.testing.assert_array_equal(range_points(pattern.piece("a"), s.a)[[0, -1]], before_a)
    np.testing.assert_array_equal(range_points(pattern.piece("b"), s.b)[[0, -1]], before_b)
    assert [p.kind for p in check_seams(pattern, new_seams, length_tolerance=1.0)] == []


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(min_value=0, max_value=6),
    scale=st.floats(min_value=0.01, max_value=10.0),
)
def test_property_area_kept_for_polygons_with_straight_sides(n: int, scale: float):
    piece = Piece("r", rectangle() * scale)
    new, _ = regularise(piece, points_per_side=n)
    assert new.area == pytest.approx(piece.area, rel=1e-9)
    assert len(new.outline) == 4 * (n + 1)


def test_grading_next_to_a_short_side_lets_the_mesh_meet_the_angle_bound():
    from efabric.patterns.mesh import mesh_piece, mesh_quality

    # a 2 mm side between two right-angle corners, then 10 mm spacing elsewhere
    outline = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.2], [0.002, 0.2], [0.0, 0.2], [0.0, 0.1]])
    piece = Piece("notch", outline, corners=(3,))
    flat, _ = regularise(piece, spacing=0.01, grading=None)
    graded, mapping = regularise(piece, spacing=0.01, grading=1.5)
    seg = np.linalg.norm(np.diff(np.vstack([graded.outline, graded.outline[:1]]), axis=0), axis=1)
    i = mapping[3]
    # growth away from the 2 mm side is gradual on both neighbours
    assert seg[i] == pytest.approx(0.002)
    assert seg[i - 1] < 0.004 and seg[i + 1] < 0.004
    assert np.all(seg[i - 4 : i] / seg[i - 3 : i + 1] < 1.8)
    assert graded.area == pytest.approx(piece.area, rel=1e-12)
    q_flat = mesh_quality(mesh_piece(flat, 28, edge_length=0.01), flat, 28)
    q_graded = mesh_quality(mesh_piece(graded, 28, edge_length=0.01), graded, 28)
    assert q_flat.below_bound_triangles > 0
    assert q_graded.below_bound_triangles == 0 and q_graded.min_angle_deg >= 28


def test_grading_leaves_even_sides_and_points_per_side_alone():
    piece = Piece("r", rectangle())
    a, _ = regularise(piece, spacing=0.05, grading=1.5)
    b, _ = regularise(piece, spacing=0.05, grading=None)
    np.testing.assert_array_equal(a.outline, b.outline)
    tiny = Piece("t", np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.001], [0.0, 0.001]]))
    c, _ = regularise(tiny, points_per_side=2, grading=1.5)
    assert len(c.outline) == 12


def distance_to_polyline(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Distance from each point to the closed polygon's boundary."""
    a, b = loop, np.roll(loop, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkj,kj->pk", points[:, None, :] - a, ab) / np.einsum("kj,kj->k", ab, ab), 0, 1)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(min_value=3, max_value=40),
    seed=st.integers(0, 10_000),
    spacing=st.floats(min_value=0.005, max_value=0.2),
    angle=st.floats(min_value=5.0, max_value=90.0),
)
def test_property_new_points_lie_on_the_old_outline_and_side_ends_are_exact(n, seed, spacing, angle):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    if np.min(np.diff(np.r_[t, t[0] + 2 * np.pi])) < 1e-3:
        return
    r = rng.uniform(0.2, 0.5, n)
    piece = Piece("star", np.column_stack([r * np.cos(t), r * np.sin(t)]))
    new, mapping = regularise(piece, corner_angle=angle, spacing=spacing)
    assert distance_to_polyline(new.outline, piece.outline).max() < 1e-12
    for old, i in mapping.items():
        np.testing.assert_array_equal(new.outline[i], piece.outline[old])
    assert list(mapping) == list(side_breaks(piece.outline, angle))


def test_notches_stay_vertices_at_a_vertex_or_inserted_on_an_edge():
    outline = rectangle(per_side=7)
    on_vertex = outline[3]
    on_edge = np.array([0.4, 0.0613])  # on the right side, between two input points
    piece = Piece("n", outline, notches=np.array([on_vertex, on_edge, [5.0, 5.0]]), corners=(16,))
    new, mapping = regularise(piece, spacing=0.05)
    for q in (on_vertex, on_edge):
        assert np.hypot(*(new.outline - q).T).min() == 0.0
    # old indices still map to the same points, the far-away notch is ignored
    assert 3 in mapping and 16 in mapping
    np.testing.assert_array_equal(new.outline[mapping[16]], outline[16])
    assert len(new.corners) == 4 + 2
