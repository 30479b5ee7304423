"""Parametric sample garments: closed valid pieces, sewable seams, measurements respected."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import PatternError
from efabric.patterns.pieces import polygon_area
from efabric.patterns.samples import Measurements, dress, skirt
from efabric.patterns.seams import range_length
from efabric.patterns.validate import check_outline


def width_at(outline: np.ndarray, y: float) -> float:
    """Width of a piece's horizontal section at height y (outline crossings)."""
    a, b = outline, np.roll(outline, -1, axis=0)
    cross = (a[:, 1] - y) * (b[:, 1] - y) <= 0
    cross &= a[:, 1] != b[:, 1]
    t = (y - a[cross, 1]) / (b[cross, 1] - a[cross, 1])
    xs = a[cross, 0] + t * (b[cross, 0] - a[cross, 0])
    return float(xs.max() - xs.min())


@pytest.mark.parametrize("draft", [skirt, dress])
def test_pieces_and_seams_are_sewable(draft):
    pattern, seams = draft()
    for p in pattern.pieces:
        check_outline(p.name, p.outline)
        assert polygon_area(p.outline) > 0
        assert p.grain == (0.0, 1.0)
        assert all(0 <= i < len(p.outline) for i in p.belt_points)
    used: dict[str, set[int]] = {}
    for s in seams:
        a, b = pattern.piece(s.a.piece), pattern.piece(s.b.piece)
        ia, ib = s.a.indices(len(a.outline)), s.b.indices(len(b.outline))
        assert len(ia) == len(ib) >= 2
        assert abs(range_length(a, s.a) - range_length(b, s.b)) < 1e-3
        # ends are corners, so corner-preserving regularisation keeps the ranges mappable
        assert {s.a.start, s.a.end} <= set(a.corners) and {s.b.start, s.b.end} <= set(b.corners)
        for piece, idx in ((s.a.piece, ia), (s.b.piece, ib)):
            inner = set(idx[1:-1])
            assert not inner & used.setdefault(piece, set()), f"{s.name} overlaps another seam"
            used[piece] |= inner


def test_drafting_is_deterministic():
    (p1, s1), (p2, s2) = skirt(), skirt()
    assert s1 == s2
    for a, b in zip(p1.pieces, p2.pieces, strict=True):
        assert np.array_equal(a.outline, b.outline) and a.corners == b.corners


def test_skirt_follows_the_measurements():
    m = Measurements(waist=0.74, hip=1.02, flare=0.0)
    pattern, seams = skirt(m)
    by_name = {s.name: s for s in seams}
    waist = sum(
        range_length(pattern.piece(s.b.piece), s.b) for s in (by_name["waist_front"], by_name["waist_back"])
    )
    assert waist == pytest.approx(m.waist + m.ease_waist, abs=1e-12)
    hip_y = m.skirt_length - m.waist_to_hip
    hip = sum(width_at(pattern.piece(n).outline, hip_y) for n in ("skirt_front", "skirt_back"))
    assert hip == pytest.approx(m.hip + m.ease_hip, abs=1e-12)
    # flare 0: a straight skirt, as wide at the hem as at the hip
    front = pattern.piece("skirt_front").outline
    assert width_at(front, 1e-9) == pytest.approx(width_at(front, hip_y), abs=1e-9)
    band = pattern.piece("waistband")
    assert band.area == pytest.approx((m.waist + m.ease_waist) * m.waistband_height, rel=1e-12)
    assert np.allclose(band.outline[list(band.belt_points), 1], m.waistband_height)


def test_a_line_flare_widens_the_hem():
    straight, _ = skirt(Measurements(flare=0.0))
    a_line, _ = skirt(Measurements(flare=0.08))
    w0 = width_at(straight.piece("skirt_front").outline, 1e-9)
    w1 = width_at(a_line.piece("skirt_front").outline, 1e-9)
    assert w1 - w0 == pytest.approx(0.16, abs=1e-9)


def test_dress_follows_the_measurements():
    m = Measurements()
    pattern, _ = dress(m)
    front, back = pattern.piece("dress_front"), pattern.piece("dress_back")
    y_under = m.dress_length - m.armhole_depth
    y_hip = m.dress_length - m.shoulder_to_waist - m.waist_to_hip
    bust = width_at(front.outline, y_under - 1e-9) + width_at(back.outline, y_under - 1e-9)
    assert bust == pytest.approx(m.bust + m.ease_bust, abs=1e-6)
    # the hip line falls between vertices: each of the four side chords there cuts off up to 0.25 mm
    hip = width_at(front.outline, y_hip) + width_at(back.outline, y_hip)
    assert m.hip + m.ease_hip - 1e-3 <= hip <= m.hip + m.ease_hip
    assert front.outline[:, 1].max() == pytest.approx(m.dress_length)
    for piece, depth in ((front, m.front_neck_depth), (back, m.back_neck_depth)):
        neckline = piece.outline[
            (np.abs(piece.outline[:, 0]) < m.neck_width / 2) & (piece.outline[:, 1] > y_under)
        ]
        lowest = neckline[:, 1].min()  # the centre of the neckline, to within the chords' sagitta
        assert m.dress_length - depth <= lowest <= m.dress_length - depth + 1e-3
        waist = piece.outline[list(piece.belt_points)]
        assert np.allclose(waist[:, 1], m.dress_length - m.shoulder_to_waist)


def test_bad_measurements():
    with pytest.raises(PatternError, match="waist: must be a finite non-negative length"):
        skirt(Measurements(waist=-0.1))
    with pytest.raises(PatternError, match="hip"):
        skirt(Measurements(hip=0.5, waist=0.9))


@pytest.mark.parametrize("draft", [skirt, dress])
@pytest.mark.parametrize("spacing", [0.01, 0.035])
def test_seams_survive_regularisation(draft, spacing):
    # the pipeline regularises with seam ends kept: the seams must still be clean afterwards
    from efabric.patterns.regularise import regularise_pattern
    from efabric.patterns.seams import check_seams

    pattern, seams = draft()
    reg, reg_seams = regularise_pattern(pattern, seams, spacing=spacing)
    assert check_seams(reg, reg_seams, length_tolerance=1e-3) == []
    for before, after in zip(seams, reg_seams, strict=True):
        for r0, r1 in ((before.a, after.a), (before.b, after.b)):
            p0, p1 = pattern.piece(r0.piece), reg.piece(r1.piece)
            assert np.allclose(p1.outline[r1.start], p0.outline[r0.start], atol=1e-12)
            assert np.allclose(p1.outline[r1.end], p0.outline[r0.end], atol=1e-12)
            assert range_length(p1, r1) == pytest.approx(range_length(p0, r0), abs=2e-3)
