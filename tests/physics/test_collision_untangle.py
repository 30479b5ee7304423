"""Intersection contour minimisation (physics/collision/untangle.py) on two sheets that cross."""

import numpy as np

from efabric.physics.collision.checks import intersecting_triangle_pairs
from efabric.physics.collision.untangle import untangle
from efabric.physics.grid import rectangle_mesh


def _two_sheets(dip: float):
    """Two 20 cm sheets 2 mm apart (z = 0 and z = 2 mm), 1 cm cells; the upper one's vertices
    within 3 cm of the centre pushed down by `dip` m (a dent through the lower sheet when > 2 mm)."""
    uv, tris = rectangle_mesh(0.2, 0.2, 20, 20)
    n = len(uv)
    lower = np.column_stack([uv, np.zeros(n)])
    upper = np.column_stack([uv, np.full(n, 2e-3)])
    dent = np.linalg.norm(uv - 0.1, axis=1) < 0.03
    upper[dent, 2] -= dip
    return np.vstack([lower, upper]), np.vstack([tris, tris + n]), np.concatenate([np.zeros(n, bool), dent])


def test_a_dent_through_the_other_sheet_is_pulled_out():
    x, tris, dent = _two_sheets(5e-3)
    assert len(intersecting_triangle_pairs(x, tris)) > 10
    d = untangle(x, tris, np.ones(len(x), dtype=bool))
    assert len(intersecting_triangle_pairs(x + d, tris)) == 0
    # only cloth next to the contour moves, by at most 50 steps of 1 mm
    moved = np.linalg.norm(d, axis=1) > 0
    assert moved.any() and np.linalg.norm(d, axis=1).max() <= 0.05 + 1e-12
    centre = np.array([0.1, 0.1])
    far = np.linalg.norm(x[:, :2] - centre, axis=1) > 0.06
    assert not moved[far].any()


def test_only_movable_vertices_move():
    x, tris, dent = _two_sheets(5e-3)
    movable = np.zeros(len(x), dtype=bool)
    movable[len(x) // 2:] = True  # the upper sheet alone
    d = untangle(x, tris, movable)
    assert np.all(d[~movable] == 0.0)
    assert len(intersecting_triangle_pairs(x + d, tris)) == 0
    assert d[movable][:, 2].max() > 0  # the dent is lifted back up


def test_nothing_moves_where_nothing_crosses():
    x, tris, _ = _two_sheets(1e-3)  # dented, but still 1 mm above the lower sheet
    assert len(intersecting_triangle_pairs(x, tris)) == 0
    assert np.all(untangle(x, tris, np.ones(len(x), dtype=bool)) == 0.0)


def test_a_triangle_through_a_neighbour_sharing_one_vertex_is_pulled_out():
    # two triangles sharing vertex 0, the second's far edge through the first: only the
    # neighbour-aware count sees such a pair (a hem folded through itself, docs/dressing.md)
    x = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.02, 0.0], [0.006, 0.006, -0.004],
                  [0.006, 0.006, 0.004]])
    tris = np.array([[0, 1, 2], [0, 3, 4]])
    assert len(intersecting_triangle_pairs(x, tris)) == 0
    assert len(intersecting_triangle_pairs(x, tris, neighbours=True)) == 1
    d = untangle(x, tris, np.ones(len(x), dtype=bool), step=2e-4)
    assert len(intersecting_triangle_pairs(x + d, tris, neighbours=True)) == 0
    assert 0 < np.linalg.norm(d, axis=1).max() <= 50 * 2e-4 + 1e-12
