"""Outline checks: the sweep-based crossing finder against a brute-force reference, and the errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import PatternError
from efabric.patterns.validate import check_outline, segment_crossings


def _orient(p, q, r) -> int:
    v = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return (v > 0) - (v < 0)


def _on_segment(p, q, r) -> bool:
    return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])


def brute_force(pts: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Every non-adjacent edge pair that shares a point (textbook test, exact on integers)."""
    n = len(pts)
    out = []
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            a, b, c, d = pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]
            o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
            hit = o1 != o2 and o3 != o4
            hit |= (o1 == 0 and _on_segment(a, b, c)) or (o2 == 0 and _on_segment(a, b, d))
            hit |= (o3 == 0 and _on_segment(c, d, a)) or (o4 == 0 and _on_segment(c, d, b))
            if hit:
                out.append((i, j))
    return out


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=3, max_size=14))
def test_crossings_match_brute_force(pts):
    # a small integer grid gives many touching, collinear and repeated-point cases
    assert segment_crossings(np.array(pts, dtype=float)) == brute_force(pts)


def test_large_outline_is_checked_quickly_and_correctly():
    t = np.linspace(0, 2 * np.pi, 50_000, endpoint=False)
    circle = np.column_stack([np.cos(t), np.sin(t)])
    assert segment_crossings(circle) == []
    bent = circle.copy()
    bent[10] = [-1.5, 0.0]  # one spike through the far side
    assert len(segment_crossings(bent)) > 0


@pytest.mark.parametrize(
    ("outline", "problem"),
    [
        ([[0, 0], [1, 0]], "outline needs at least 3 points"),
        ([[0, 0], [1, 0], [np.nan, 1]], "outline has non-finite"),
        ([[0, 0], [1, 1], [2, 2], [3, 3]], "zero-area outline \\(all points on a line"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "outline intersects itself: edge 0"),
    ],
)
def test_errors_name_file_and_piece(outline, problem):
    with pytest.raises(PatternError, match=rf"^cut\.dxf: front: {problem}"):
        check_outline("front", np.array(outline, dtype=float), "cut.dxf")
