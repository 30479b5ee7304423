"""Seams: resampling to equal counts, the seam checks, belt points."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.seams import (
    BoundaryRange,
    Seam,
    check_seams,
    insert_points,
    range_length,
    range_points,
    resample_seam,
    set_belt_points,
)


def square(n_per_side: int, size: float = 1.0) -> np.ndarray:
    t = np.arange(n_per_side) / n_per_side
    sides = [
        np.column_stack([t, 0 * t]),
        np.column_stack([1 + 0 * t, t]),
        np.column_stack([1 - t, 1 + 0 * t]),
        np.column_stack([0 * t, 1 - t]),
    ]
    return np.vstack(sides) * size


def two_squares() -> Pattern:
    return Pattern([Piece("a", square(2)), Piece("b", square(5))])


def test_range_walks_both_directions_with_wrap():
    r = BoundaryRange("a", 6, 1, 1)
    assert r.indices(8) == [6, 7, 0, 1]
    assert BoundaryRange("a", 1, 6, -1).indices(8) == [1, 0, 7, 6]
    assert range_length(Piece("a", square(2)), r) == pytest.approx(1.5)


def test_insert_points_keeps_old_points_and_maps_indices():
    piece = Piece("a", square(1), corners=(2,), belt_points=(3,))
    new, mapping = insert_points(piece, np.array([1, 0, 2, 0]))
    assert list(mapping) == [0, 2, 3, 6]
    np.testing.assert_array_equal(new.outline[mapping], piece.outline)
    np.testing.assert_allclose(new.outline[1], [0.5, 0.0])
    np.testing.assert_allclose(new.outline[4:6], [[2 / 3, 1], [1 / 3, 1]])
    assert new.corners == (3,) and new.belt_points == (6,)


def test_resample_seam_equalises_counts_and_preserves_length_and_end_points():
    pattern = two_squares()
    # a: bottom side (3 vertices), b: its bottom side walked backwards (6 vertices)
    seams = [
        Seam(BoundaryRange("a", 0, 2), BoundaryRange("b", 5, 0, -1), "bottom"),
        Seam(BoundaryRange("a", 4, 6), BoundaryRange("b", 10, 15), "top"),
    ]
    assert [p.kind for p in check_seams(pattern, seams)] == ["count", "count"]
    ends = range_points(pattern.piece("a"), seams[1].a)[[0, -1]]
    new_pattern, new_seams = resample_seam(pattern, seams, 0)
    a = new_pattern.piece("a")
    assert len(a.outline) == 8 + 3
    assert len(new_seams[0].a.indices(11)) == 6
    assert range_length(a, new_seams[0].a) == pytest.approx(1.0)
    # the other seam on the same piece still covers the same points
    np.testing.assert_array_equal(range_points(a, new_seams[1].a)[[0, -1]], ends)
    assert [p.kind for p in check_seams(new_pattern, new_seams)] == ["count"]
    new_pattern, new_seams = resample_seam(new_pattern, new_seams, 1)
    assert check_seams(new_pattern, new_seams) == []


def test_single_vertex_range_cannot_be_resampled():
    seams = [Seam(BoundaryRange("a", 0, 0), BoundaryRange("b", 0, 2))]
    with pytest.raises(PatternError, match="one vertex"):
        resample_seam(two_squares(), seams, 0)


@pytest.mark.parametrize(
    ("seam", "kind"),
    [
        (Seam(BoundaryRange("x", 0, 2), BoundaryRange("b", 0, 2)), "missing"),
        (Seam(BoundaryRange("a", 0, 9), BoundaryRange("b", 0, 2)), "range"),
        (Seam(BoundaryRange("a", 0, 2, 0), BoundaryRange("b", 0, 2)), "direction"),
        (Seam(BoundaryRange("a", 0, 2), BoundaryRange("b", 0, 5)), "count"),
        (Seam(BoundaryRange("a", 0, 2), BoundaryRange("b", 0, 2)), "length"),
        (Seam(BoundaryRange("a", 0, 2), BoundaryRange("a", 3, 1, -1)), "overlap"),
    ],
)
def test_check_seams_finds_each_kind_of_problem(seam: Seam, kind: str):
    assert [p.kind for p in check_seams(two_squares(), [seam])] == [kind]


def test_ranges_meeting_at_one_vertex_do_not_overlap_and_tolerance_is_relative():
    seams = [
        Seam(BoundaryRange("a", 0, 2), BoundaryRange("b", 0, 2), "one"),
        Seam(BoundaryRange("a", 2, 4), BoundaryRange("b", 2, 4), "two"),
    ]
    problems = check_seams(two_squares(), seams, length_tolerance=0.7)
    assert problems == []
    assert {p.kind for p in check_seams(two_squares(), seams, length_tolerance=0.5)} == {"length"}


def test_belt_points_are_marked_and_checked():
    pattern = set_belt_points(two_squares(), "a", (3, 1, 3))
    assert pattern.piece("a").belt_points == (1, 3)
    with pytest.raises(PatternError, match="outside"):
        set_belt_points(pattern, "a", (8,))
    broken = Pattern([pattern.piece("a").with_(belt_points=(12,))])
    assert [p.kind for p in check_seams(broken, [])] == ["belt"]
