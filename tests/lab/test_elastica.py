"""The elliptic-integral elastica against an independent shooting solution and published values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from efabric.lab.elastica import elastica_curve, tip_loaded_elastica


def shooting(lam: float) -> tuple[float, float]:
    """theta'' = -lambda cos theta, theta(0) = 0, theta'(1) = 0; returns (dx/L, dy/L)."""

    def rhs(s, y):
        return [y[1], -lam * np.cos(y[0]), np.cos(y[0]), np.sin(y[0])]

    def end(kappa0):
        return solve_ivp(rhs, (0, 1), [0, kappa0, 0, 0], rtol=1e-12, atol=1e-13).y[:, -1]

    kappa0 = brentq(lambda k: end(k)[1], 0.0, lam + 1.0, xtol=1e-14)
    y = end(kappa0)
    return 1.0 - y[2], y[3]


@pytest.mark.parametrize("lam", [0.5, 2.0, 7.0, 12.0])
def test_elliptic_solution_matches_shooting(lam):
    dx, dy, _ = tip_loaded_elastica(lam)
    ref = shooting(lam)
    assert dx == pytest.approx(ref[0], abs=1e-9)
    assert dy == pytest.approx(ref[1], abs=1e-9)


def test_published_values_and_small_load_limits():
    # Mattiasson (1981) Table 1 as (w/L, u/L), physics-validation.md section 1.2
    table = {1.0: (0.30172, 0.05643), 2.0: (0.49346, 0.16064), 5.0: (0.71379, 0.38763),
             10.0: (0.81061, 0.55500)}
    for lam, (w, u) in table.items():
        dx, dy, _ = tip_loaded_elastica(lam)
        assert (round(dy, 5), round(dx, 5)) == (w, u)
    dx, dy, slope = tip_loaded_elastica(1e-3)  # linear theory: v = lambda/3, u = lambda^2/15
    assert dy == pytest.approx(1e-3 / 3, rel=1e-5)
    assert dx == pytest.approx(1e-6 / 15, rel=1e-5)
    assert slope == pytest.approx(0.5e-3, rel=1e-5)


def test_curve_ends_at_the_tip_and_has_unit_length():
    x, v = elastica_curve(5.0, 2001)
    dx, dy, _ = tip_loaded_elastica(5.0)
    assert x[-1] == pytest.approx(1 - dx, abs=1e-12)
    assert v[-1] == pytest.approx(dy, abs=1e-12)
    assert np.sum(np.hypot(np.diff(x), np.diff(v))) == pytest.approx(1.0, abs=1e-6)
