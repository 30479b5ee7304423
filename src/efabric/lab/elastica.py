"""Analytic tip-loaded elastica (inextensible Euler-Bernoulli cantilever, dead tip load).

lambda = P L^2 / EI. With k^2 = (1 + sin theta0)/2 and sin phi1 = 1/(k sqrt 2):
sqrt(lambda) = K(k) - F(phi1, k); along the beam (phi1 <= phi <= pi/2)
s/L = (F(phi) - F(phi1))/sqrt(lambda), x/L = 2k (cos phi1 - cos phi)/sqrt(lambda),
v/L = (F(phi) - F(phi1) - 2 (E(phi) - E(phi1)))/sqrt(lambda)
(Bisshopp & Drucker 1945; physics-validation.md section 1.1).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc


def _modulus(lam: float) -> float:
    """k solving sqrt(lambda) = K(k) - F(phi1, k) (scipy takes the parameter m = k^2)."""

    def gap(k: float) -> float:
        return ellipk(k * k) - ellipkinc(np.arcsin(1.0 / (k * np.sqrt(2.0))), k * k) - np.sqrt(lam)

    return brentq(gap, 1.0 / np.sqrt(2.0) + 1e-15, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)


def tip_loaded_elastica(lam: float) -> tuple[float, float, float]:
    """(dx/L, dy/L, tip slope rad): axial shortening and deflection of the tip at load lambda."""
    if lam < 0:
        raise ValueError("lambda must not be negative")
    if lam == 0:
        return 0.0, 0.0, 0.0
    k = _modulus(lam)
    m = k * k
    phi1 = np.arcsin(1.0 / (k * np.sqrt(2.0)))
    dy = 1.0 - 2.0 / np.sqrt(lam) * (ellipe(m) - ellipeinc(phi1, m))
    dx = 1.0 - np.sqrt(2.0 * (2.0 * m - 1.0) / lam)
    return float(dx), float(dy), float(np.arcsin(2.0 * m - 1.0))


def elastica_curve(lam: float, points: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """(x/L, v/L) along the deflected beam from the clamp to the tip, v in the load direction."""
    s = np.linspace(0.0, 1.0, points)
    if lam == 0:
        return s, np.zeros_like(s)
    k = _modulus(lam)
    m = k * k
    phi1 = np.arcsin(1.0 / (k * np.sqrt(2.0)))
    root = np.sqrt(lam)
    phi = np.linspace(phi1, 0.5 * np.pi, points)
    f = ellipkinc(phi, m) - ellipkinc(phi1, m)
    e = ellipeinc(phi, m) - ellipeinc(phi1, m)
    return 2.0 * k * (np.cos(phi1) - np.cos(phi)) / root, (f - 2.0 * e) / root
