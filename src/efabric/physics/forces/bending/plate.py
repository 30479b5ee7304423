"""Orthotropic Kirchhoff plate law W(k) of one material, fitted to its bending direction law."""

from __future__ import annotations

import numpy as np

from efabric.errors import MaterialError
from efabric.physics.material import TWIST_CAP, Material, PiecewiseLinearCurve, bending_stiffness


class _Law:
    """One component's moment law: a curve (odd in the curvature) or a constant rigidity."""

    def __init__(self, rigidity: float, curve: PiecewiseLinearCurve | None):
        self.rigidity = rigidity
        self.curve = curve

    def evaluate(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Energy density W(k) (N/m), moment W' (N) and tangent W'' (N*m)."""
        if self.curve is None:
            return 0.5 * self.rigidity * k * k, self.rigidity * k, np.full_like(k, self.rigidity)
        a = np.abs(k)
        m = self.curve.value(a)
        return _curve_integral(self.curve, a), np.sign(k) * m, self.curve.slope(a)


def _curve_integral(curve: PiecewiseLinearCurve, a: np.ndarray) -> np.ndarray:
    """int_0^a y dx of a piecewise-linear curve through (0, 0) (trapezoids are exact)."""
    xs, ys = curve.arrays()
    knots = np.concatenate([[0.0], xs[xs > 0]])
    values = curve.value(knots)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(knots) * (values[1:] + values[:-1]))])
    i = np.clip(np.searchsorted(knots, a, side="right") - 1, 0, len(knots) - 1)
    return cum[i] + 0.5 * (a - knots[i]) * (values[i] + curve.value(a))


def _inverse(law: _Law, moment: np.ndarray) -> np.ndarray:
    """Curvature at which a law reaches the given moments (>= 0; linear beyond its points)."""
    return moment / law.rigidity if law.curve is None else law.curve.inverse(moment)


class PlateLaw:
    """Moment law of one material: W = W_1(k_11) + W_2(k_22) + D12 k_11 k_22 + W_12(k_12)."""

    def __init__(self, warp: _Law, weft: _Law, twist: _Law, coupling: float = 0.0):
        self.components = (warp, weft, twist)
        self.coupling = coupling

    def stiffness(self) -> np.ndarray:
        """The small-curvature D (3x3, N*m) on (k_11, k_22, k_12)."""
        d = np.diag([law.rigidity for law in self.components])
        d[0, 1] = d[1, 0] = self.coupling
        return d

    def evaluate(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Energy density (k,) N/m, moments dW/dk (k, 3) N and tangents (k, 3, 3) N*m."""
        w = self.coupling * kappa[:, 0] * kappa[:, 1]
        moment = self.coupling * kappa[:, [1, 0, 2]] * np.array([1.0, 1.0, 0.0])
        tangent = np.zeros((len(kappa), 3, 3))
        tangent[:, 0, 1] = tangent[:, 1, 0] = self.coupling
        for c, law in enumerate(self.components):
            a, b, d = law.evaluate(kappa[:, c])
            w += a
            moment[:, c] += b
            tangent[:, c, c] = d
        return w, moment, tangent


def _sum_inverse(first: _Law, second: _Law, moment: np.ndarray) -> np.ndarray:
    """Curvature u >= 0 at which the two laws' moments add up to the given moments."""
    knots = [0.0, 1.0] + [x for law in (first, second) if law.curve is not None for x in law.curve.x]
    u = np.unique(np.abs(knots))
    total = first.evaluate(u)[1] + second.evaluate(u)[1]
    return PiecewiseLinearCurve(tuple(u), tuple(total)).inverse(moment)


def plate_law(material: Material) -> PlateLaw:
    """The orthotropic plate whose held strips follow the direction law (`bending_stiffness`;
    curves and the twist curve in docs/bending.md)."""
    b1, b2, b45 = material.bending_warp, material.bending_weft, material.bending_bias
    d = bending_stiffness(b1, b2, b45)
    curves = (material.moment_warp, material.moment_weft, material.moment_bias)
    if all(curve is None for curve in curves):
        return PlateLaw(_Law(d[0, 0], None), _Law(d[1, 1], None), _Law(d[2, 2], None), d[0, 1])
    if d[0, 1] != 0.0:
        raise MaterialError("moment curves need a bias the plate holds without a bending Poisson ratio: "
                            f"1/bending_bias - 1/(bending_warp + bending_weft) above 1/({TWIST_CAP:g} "
                            "bending_bias)",
                            item=material.name)
    warp = _Law(b1, material.moment_warp)
    weft = _Law(b2, material.moment_weft)
    twist = _Law(d[2, 2], None)
    # A held 45 deg strip under M has k_11 = k_22 = u with M_11 + M_22 = M, and k_12 = v with
    # dW/dk_12 = M: the twist curve is v(M) = k_bias(M) - u(M), kept linear where it would not increase.
    bias = _Law(b45, material.moment_bias)
    knots = [warp.evaluate(np.asarray(law.curve.x))[1] + weft.evaluate(np.asarray(law.curve.x))[1]
             for law in (warp, weft) if law.curve is not None]
    if material.moment_bias is not None:
        knots.append(np.asarray(material.moment_bias.y))
    m = np.unique(np.concatenate([[0.0], *knots]))
    m = np.concatenate([m[m >= 0], [2.0 * m.max() + 1.0]])
    gamma = _inverse(bias, m) - _sum_inverse(warp, weft, m)
    if np.all(np.diff(gamma) > 0):
        twist = _Law(twist.rigidity, PiecewiseLinearCurve(tuple(gamma), tuple(m)))
    return PlateLaw(warp, weft, twist)
