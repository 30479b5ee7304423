"""Orthotropic Kirchhoff plate law W(k) of one material, fitted to its bending direction law."""

from __future__ import annotations

import numpy as np

from efabric.errors import MaterialError
from efabric.physics.material import Material, PiecewiseLinearCurve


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
    if law.curve is None:
        return moment / law.rigidity
    xs, ys = law.curve.arrays()
    if np.any(np.diff(ys) <= 0):
        raise MaterialError("moment-curvature curves must increase")
    end = (xs[-1] - xs[-2]) / (ys[-1] - ys[-2])
    return np.where(moment > ys[-1], xs[-1] + (moment - ys[-1]) * end, np.interp(moment, ys, xs))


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


def plate_law(material: Material) -> PlateLaw:
    """The orthotropic plate whose free strips follow the direction law (physics-validation.md 2.2a;
    compliance, bending Poisson ratio and twist curve in docs/bending.md)."""
    b1, b2, b45 = material.bending_warp, material.bending_weft, material.bending_bias
    c = 4.0 / b45 - 1.0 / b1 - 1.0 / b2
    eps = 0.1 / np.sqrt(b1 * b2)
    curves = (material.moment_warp, material.moment_weft, material.moment_bias)
    if c < eps:  # bias above twice the harmonic mean: 1/B_t = eps, a bending Poisson ratio carries the rest
        d12 = 0.5 * (c - eps)
        compliance = np.array([[1.0 / b1, d12, 0.0], [d12, 1.0 / b2, 0.0], [0.0, 0.0, 0.25 * eps]])
        if d12 * d12 >= 1.0 / (b1 * b2):
            raise MaterialError("bending_bias is too high for an orthotropic plate with these warp and "
                                "weft rigidities", item=material.name)
        if any(curve is not None for curve in curves):
            raise MaterialError("moment curves need bending_bias below 4/(1/bending_warp + "
                                "1/bending_weft) (twice the harmonic mean)", item=material.name)
        d = np.linalg.inv(compliance)
        return PlateLaw(_Law(d[0, 0], None), _Law(d[1, 1], None), _Law(d[2, 2], None), d[0, 1])
    warp = _Law(b1, material.moment_warp)
    weft = _Law(b2, material.moment_weft)
    twist = _Law(4.0 / c, None)
    if all(curve is None for curve in curves):
        return PlateLaw(warp, weft, twist)
    # twist curve 2 k_12(m) = 2 k_bias(2m) - k_warp(m) - k_weft(m), kept linear where it would not increase
    bias = _Law(b45, material.moment_bias)
    knots = [np.asarray(curve.y) for curve in curves[:2] if curve is not None]
    if material.moment_bias is not None:
        knots.append(0.5 * np.asarray(material.moment_bias.y))
    m = np.unique(np.concatenate([[0.0], *knots]))
    m = np.concatenate([m[m >= 0], [2.0 * m.max() + 1.0]])
    gamma = 2.0 * _inverse(bias, 2.0 * m) - _inverse(warp, m) - _inverse(weft, m)
    if np.all(np.diff(gamma) > 0):
        twist = _Law(twist.rigidity, PiecewiseLinearCurve(tuple(0.5 * gamma), tuple(2.0 * m)))
    return PlateLaw(warp, weft, twist)
