"""Hypothesis strategy shared by the pattern reader/writer property tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st


@st.composite
def star_polygons(draw, r_min: float, r_max: float, max_offset: float = 0.0, min_edge: float = 0.0):
    """Counter-clockwise star-shaped polygons: sorted angles, radii in [r_min, r_max], shifted by up
    to `max_offset`, scaled up where an edge is shorter than `min_edge` (may still self-touch)."""
    n = draw(st.integers(3, 40))
    gaps = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n)))
    # every angular gap below pi keeps the origin inside: otherwise three points can be clockwise
    # or collinear, which is not a star around it
    assume(gaps.max() / gaps.sum() < 0.45)
    angles = np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    radii = np.array(draw(st.lists(st.floats(r_min, r_max), min_size=n, max_size=n)))
    pts = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    shortest = np.hypot(*(pts - np.roll(pts, 1, axis=0)).T).min()
    if shortest < min_edge:
        pts *= min_edge / shortest
    offset = draw(st.tuples(st.floats(-max_offset, max_offset), st.floats(-max_offset, max_offset)))
    return pts + np.array(offset)
