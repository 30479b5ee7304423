"""Bezier evaluation and equal-arc-length resampling."""

from __future__ import annotations

import numpy as np

from efabric.patterns.polyline import arc_lengths, bezier, resample


def test_bezier_matches_de_casteljau():
    p = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0], [4.0, 0.0]])
    t = 0.3
    a, b, c = p[:-1] * (1 - t) + p[1:] * t
    d, e = a * (1 - t) + b * t, b * (1 - t) + c * t
    expected = d * (1 - t) + e * t
    pts = bezier(p, 11)  # t = 0, 0.1, ..., 1
    assert np.allclose(pts[3], expected) and np.allclose(pts[[0, -1]], p[[0, -1]])


def test_resample_gives_equal_steps_and_exact_ends():
    l_shape = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.1]])
    out = resample(l_shape, 8)
    steps = np.diff(arc_lengths(out))
    assert np.allclose(steps, 0.05) and np.array_equal(out[[0, -1]], l_shape[[0, -1]])
    assert np.allclose(out[6], [0.3, 0.0])  # the corner falls on a sample here
