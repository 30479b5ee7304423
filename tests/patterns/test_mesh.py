"""Triangle meshing of pieces: area, angle bound, boundary kept bit-for-bit, holes empty."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import PatternError
from efabric.patterns.mesh import mesh_piece, mesh_quality, triangle_angles, triangle_areas
from efabric.patterns.pieces import Piece
from efabric.patterns.regularise import regularise


def ellipse(n: int, a: float, b: float, c=(0.0, 0.0), ccw: bool = True) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    if not ccw:
        t = t[::-1]
    return np.column_stack([c[0] + a * np.cos(t), c[1] + b * np.sin(t)])


def point_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd ray casting, an independent inside test."""
    x, y = points[:, 0][:, None], points[:, 1][:, None]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = ((y0 > y) != (y1 > y)) & (x < x0 + (y - y0) * (x1 - x0) / (y1 - y0 + 1e-300))
    return crosses.sum(axis=1) % 2 == 1


def test_ellipse_with_hole_meets_all_quality_requirements():
    piece = Piece("e", ellipse(80, 0.3, 0.2), holes=(ellipse(24, 0.05, 0.04, (0.1, 0.0), ccw=False),))
    mesh = mesh_piece(piece, min_angle=28, edge_length=0.02)
    q = mesh_quality(mesh, piece, 28)
    assert q.boundary_preserved
    np.testing.assert_array_equal(mesh.vertices[: len(piece.outline)], piece.outline)
    assert q.area_relative_error < 1e-9
    assert q.min_angle_deg >= 28.0 and q.sharp_corner_triangles == 0 and q.below_bound_triangles == 0
    # the area bound holds wherever Triangle may refine: triangles away from the fixed boundary
    inner = (mesh.vertex_markers()[mesh.triangles] == 0).all(axis=1)
    assert inner.sum() > len(mesh.triangles) / 2
    assert triangle_areas(mesh.vertices, mesh.triangles)[inner].max() <= np.sqrt(3) / 4 * 0.02**2
    centroids = mesh.vertices[mesh.triangles].mean(axis=1)
    assert not point_in_polygon(centroids, piece.holes[0]).any()
    assert point_in_polygon(centroids, piece.outline).all()
    # every boundary segment is an edge of exactly one triangle: no Steiner point on the boundary
    segs, marks = mesh.segments()
    edges = np.sort(
        np.vstack([mesh.triangles[:, [0, 1]], mesh.triangles[:, [1, 2]], mesh.triangles[:, [2, 0]]]), 1
    )
    _, counts = np.unique(edges, axis=0, return_counts=True)
    edge_count = dict(zip(map(tuple, np.unique(edges, axis=0)), counts, strict=True))
    assert all(edge_count.get(tuple(sorted(s)), 0) == 1 for s in segs.tolist())
    assert set(marks.tolist()) == {1, 2}


def wedge(deg: float) -> Piece:
    tip = np.array([[0.0, 0.0], [0.5, 0.0], [0.5 * np.cos(np.radians(deg)), 0.5 * np.sin(np.radians(deg))]])
    return regularise(Piece("w", tip), spacing=0.02)[0]


def test_corner_sharper_than_bound_is_counted_and_excluded():
    piece = wedge(25.0)
    mesh = mesh_piece(piece, min_angle=28, edge_length=0.02)
    q = mesh_quality(mesh, piece, 28)
    angles = triangle_angles(mesh.vertices, mesh.triangles)
    assert q.sharp_corner_triangles == 1 and q.below_bound_triangles == 0
    assert angles.min() == pytest.approx(25.0) and q.min_angle_deg >= 28
    assert q.boundary_preserved and q.area_relative_error < 1e-9


def test_very_sharp_corner_leaves_bad_neighbours_and_they_are_reported():
    piece = wedge(10.0)
    q = mesh_quality(mesh_piece(piece, min_angle=28, edge_length=0.02), piece, 28)
    assert q.sharp_corner_triangles == 1
    assert q.below_bound_triangles > 0 and q.min_angle_deg < 28


@pytest.mark.parametrize("edge", [0.05, 0.004])
def test_small_area_bounds_reach_triangle(edge: float):
    # sqrt(3)/4 (4 mm)^2 = 6.9e-6 m^2: Python writes it with an exponent, which Triangle cannot parse
    piece = regularise(Piece("sq", np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]])), spacing=edge)[
        0
    ]
    mesh = mesh_piece(piece, edge_length=edge)
    bound = np.sqrt(3) / 4 * edge**2
    areas = triangle_areas(mesh.vertices, mesh.triangles)
    assert areas.max() <= 1.5 * bound
    assert len(mesh.triangles) >= 0.04 / bound


def test_belt_points_and_grain_are_carried():
    piece = Piece("b", ellipse(30, 0.2, 0.1), grain=(1.0, 0.0), belt_points=(3, 7))
    mesh = mesh_piece(piece, max_area=0.001)
    assert list(mesh.belt) == [3, 7] and mesh.grain == (1.0, 0.0)
    assert list(np.flatnonzero(mesh.vertex_markers() == 3)) == [3, 7]
    assert (mesh.vertex_markers()[30:] == 0).all()
    segs, marks = mesh.segments()
    assert segs[marks == 3].tolist() == [] and set(marks.tolist()) == {1}
    chain = mesh_piece(piece.with_(belt_points=(3, 4, 5)), max_area=0.001)
    segs, marks = chain.segments()
    assert segs[marks == 3].tolist() == [[3, 4], [4, 5]]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_area": 0.1, "edge_length": 0.1}, "not both"),
        ({"min_angle": 40}, "outside"),
        ({"edge_length": -1.0}, "edge length"),
        ({"max_area": 0.0}, "max area"),
    ],
)
def test_bad_settings(kwargs, match):
    with pytest.raises(PatternError, match=match):
        mesh_piece(Piece("e", ellipse(12, 1, 1)), **kwargs)


def test_self_intersecting_outline_is_refused_before_triangle():
    bow = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 2.0]])
    with pytest.raises(PatternError, match="intersects itself"):
        mesh_piece(Piece("bow", bow))


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(min_value=3, max_value=60),
    aspect=st.floats(min_value=0.2, max_value=1.0),
    scale=st.floats(min_value=0.05, max_value=2.0),
    seed=st.integers(0, 1000),
)
def test_property_random_star_polygons(n, aspect, scale, seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    gaps = np.diff(np.append(t, t[0] + 2 * np.pi))
    if len(np.unique(t)) < n or gaps.max() >= np.pi:
        return  # an angular gap of pi or more leaves the origin outside: not a star, may cross itself
    r = scale * rng.uniform(0.5, 1.0, n)
    outline = np.column_stack([r * np.cos(t), aspect * r * np.sin(t)])
    piece = Piece("s", outline)
    mesh = mesh_piece(piece, min_angle=25, max_area=piece.area / 50)
    q = mesh_quality(mesh, piece, 25)
    assert q.boundary_preserved
    assert q.area_relative_error < 1e-9
    assert (triangle_areas(mesh.vertices, mesh.triangles) > 0).all()


def test_min_angle_is_none_when_every_triangle_touches_a_sharp_corner():
    sliver = Piece("s", np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.1]]))
    q = mesh_quality(mesh_piece(sliver), sliver, 28)
    assert q.min_angle_deg is None and q.sharp_corner_triangles >= 1


def test_a_mesh_size_that_would_make_billions_of_triangles_is_refused_before_meshing():
    square = Piece("square", np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    for kw in ({"edge_length": 1e-5}, {"max_area": 1e-12}):  # 1e10 and 1e12 triangles: never started
        with pytest.raises(PatternError, match="would make about") as err:
            mesh_piece(square, **kw)
        assert err.value.item == "square"
    for bad in (float("nan"), float("inf"), -1.0):
        with pytest.raises(PatternError, match="finite and > 0"):
            mesh_piece(square, edge_length=bad)
