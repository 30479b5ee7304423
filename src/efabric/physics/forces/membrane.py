"""Orthotropic plane-stress membrane from the paper's strain rosette (E-Fabric section 3.1).

Each triangle is three strain gauges along its rest edges, at angles (c_k, s_k) to the warp.
The Green edge strains eps_k = (l_k^2 - L_k^2) / (2 L_k^2) equal c^2 E11 + s^2 E22 + c s gamma
for the affine triangle, so the rest-time inverse of that 3x3 rosette matrix gives the exact
Green strain (E11, E22, gamma12). The energy per triangle is W = A0 psi(E11, E22, gamma):
- linear material: psi = 1/2 e^T Q e (orthotropic St. Venant-Kirchhoff, Q the plane-stress matrix);
- with curves: the fibre strains eps_i = sqrt(1 + 2 E_ii) - 1 (exact stretch of the warp and weft
  threads) enter psi = [Phi1(eps1) + Phi2(eps2)] / Delta + Q12 eps1 eps2 + Phi_g(gamma), with Phi
  the integral of each curve (linear axes use Phi = E eps^2 / 2; the shear curve is mirrored to
  negative gamma, Phi_g(gamma) = Phi_g(|gamma|)). With nu12 = 0 a uniaxial strip
  reproduces the curve exactly as nominal stress (N/m) against engineering strain.
Forces are -dW/dx: along each edge, tension t_k d_k (the paper's "stress times edge length").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.forces.base import ForceResult
from efabric.physics.material import Material, PiecewiseLinearCurve
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern

_EDGE_A = np.array([0, 1, 2])
_EDGE_B = np.array([1, 2, 0])
_MIN_STRETCH = 1e-6


def rosette_matrices(rest_tri_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest squared edge lengths (m, 3) and inverse rosette matrices (m, 3, 3).

    Row k of the rosette matrix is (c_k^2, s_k^2, c_k s_k) for edge k = (0,1), (1,2), (2,0).
    """
    d = rest_tri_uv[:, _EDGE_B] - rest_tri_uv[:, _EDGE_A]
    l2 = np.einsum("mki,mki->mk", d, d)
    c = d[..., 0] / np.sqrt(l2)
    s = d[..., 1] / np.sqrt(l2)
    rosette = np.stack([c * c, s * s, c * s], axis=-1)
    return l2, np.linalg.inv(rosette)


def _curve_table(materials: tuple[Material, ...]) -> tuple[np.ndarray, ...]:
    """Padded curve arrays per material and axis (warp, weft, shear): x, y, Phi(x_i), count."""
    curves = [[m.curve_warp, m.curve_weft, m.curve_shear] for m in materials]
    k = max([len(c.x) for row in curves for c in row if c is not None], default=2)
    cx = np.zeros((len(materials), 3, k))
    cy = np.zeros_like(cx)
    cphi = np.zeros_like(cx)
    cn = np.zeros((len(materials), 3), dtype=np.int64)
    for i, row in enumerate(curves):
        for a, curve in enumerate(row):
            if curve is None:
                continue
            x, y = curve.arrays()
            n = len(x)
            cx[i, a, :n], cy[i, a, :n], cn[i, a] = x, y, n
            cphi[i, a, 1:n] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))
            cphi[i, a, :n] -= _integral(x, y, cphi[i, a, :n], 0.0)
    return cx, cy, cphi, cn


def _integral(x: np.ndarray, y: np.ndarray, phi: np.ndarray, at: float) -> float:
    return _curve_eval(x, y, phi, len(x), at)[2]


@njit(cache=True)
def _curve_eval(xs, ys, phi, n, x):
    """(y, dy/dx, integral) of a piecewise-linear curve at x, extrapolating the end segments."""
    i = 0
    while i < n - 2 and x >= xs[i + 1]:
        i += 1
    k = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    dx = x - xs[i]
    return ys[i] + k * dx, k, phi[i] + ys[i] * dx + 0.5 * k * dx * dx


@njit(cache=True)
def _axis_law(mat, axis, e, modulus, cx, cy, cphi, cn):
    """Stress, tangent and energy of one axis: its curve if given, else the linear modulus."""
    n = cn[mat, axis]
    if n == 0:
        return modulus * e, modulus, 0.5 * modulus * e * e
    return _curve_eval(cx[mat, axis], cy[mat, axis], cphi[mat, axis], n, e)


@njit(cache=True)
def _density(e, mat, q, delta, moduli, curved, cx, cy, cphi, cn, s, h):
    """Energy density psi (J/m^2); writes its gradient s and Hessian h in (E11, E22, gamma)."""
    if not curved[mat]:
        for i in range(3):
            s[i] = q[mat, i, 0] * e[0] + q[mat, i, 1] * e[1] + q[mat, i, 2] * e[2]
            for j in range(3):
                h[i, j] = q[mat, i, j]
        return 0.5 * (s[0] * e[0] + s[1] * e[1] + s[2] * e[2])
    q12 = q[mat, 0, 1]
    dl = delta[mat]
    lam1 = np.sqrt(max(1.0 + 2.0 * e[0], _MIN_STRETCH))
    lam2 = np.sqrt(max(1.0 + 2.0 * e[1], _MIN_STRETCH))
    f1, k1, p1 = _axis_law(mat, 0, lam1 - 1.0, moduli[mat, 0], cx, cy, cphi, cn)
    f2, k2, p2 = _axis_law(mat, 1, lam2 - 1.0, moduli[mat, 1], cx, cy, cphi, cn)
    # an orthotropic fabric's shear response is odd in gamma: the curve (given for gamma >= 0) is mirrored
    fg, kg, pg = _axis_law(mat, 2, abs(e[2]), moduli[mat, 2], cx, cy, cphi, cn)
    if e[2] < 0.0:
        fg = -fg
    n1 = f1 / dl + q12 * (lam2 - 1.0)
    n2 = f2 / dl + q12 * (lam1 - 1.0)
    s[0] = n1 / lam1
    s[1] = n2 / lam2
    s[2] = fg
    h[:] = 0.0
    h[0, 0] = k1 / (dl * lam1 * lam1) - n1 / lam1**3
    h[1, 1] = k2 / (dl * lam2 * lam2) - n2 / lam2**3
    h[0, 1] = h[1, 0] = q12 / (lam1 * lam2)
    h[2, 2] = kg
    return (p1 + p2) / dl + q12 * (lam1 - 1.0) * (lam2 - 1.0) + pg


@njit(cache=True)
def _matvec(a, x, out, transpose):
    for i in range(3):
        out[i] = 0.0
        for j in range(3):
            out[i] += (a[j, i] if transpose else a[i, j]) * x[j]


@njit(cache=True)
def _clamp_psd(h):
    """Clamp negative eigenvalues of a curve-law Hessian to zero, in place.

    Its (E11, E22) block is 2x2 and gamma is uncoupled, so the projection is closed-form:
    with eigenvalues l- < 0 <= l+, the PSD part is l+ (h - l- I) / (l+ - l-).
    """
    h[2, 2] = max(h[2, 2], 0.0)
    a, b, c = h[0, 0], h[0, 1], h[1, 1]
    mid = 0.5 * (a + c)
    rad = np.sqrt(0.25 * (a - c) ** 2 + b * b)
    lo, hi = mid - rad, mid + rad
    if lo >= 0.0:
        return
    if hi <= 0.0:
        h[0, 0] = h[0, 1] = h[1, 0] = h[1, 1] = 0.0
        return
    f = hi / (hi - lo)
    h[0, 0] = f * (a - lo)
    h[1, 1] = f * (c - lo)
    h[0, 1] = h[1, 0] = f * b


@njit(cache=True)
def membrane_elements(x, tris, l2, rinv, area, tri_mat, q, delta, moduli, curved, cx, cy, cphi, cn,
                      want_hessian, project):
    """Per triangle: energy (m,), vertex gradients dW/dx (m, 3, 3), Hessian blocks (m, 9, 9)."""
    m = tris.shape[0]
    energy = np.zeros(m)
    grad = np.zeros((m, 3, 3))
    hess = np.zeros((m if want_hessian else 0, 9, 9))
    ea = (0, 1, 2)
    eb = (1, 2, 0)
    d = np.zeros((3, 3))
    eps = np.zeros(3)
    e = np.zeros(3)
    s = np.zeros(3)
    w = np.zeros(3)
    tens = np.zeros(3)
    h = np.zeros((3, 3))
    g = np.zeros((3, 3))
    hd = np.zeros((9, 9))
    for t in range(m):
        for k in range(3):
            for c in range(3):
                d[k, c] = x[tris[t, eb[k]], c] - x[tris[t, ea[k]], c]
            eps[k] = (d[k, 0] ** 2 + d[k, 1] ** 2 + d[k, 2] ** 2 - l2[t, k]) / (2.0 * l2[t, k])
        _matvec(rinv[t], eps, e, False)
        energy[t] = area[t] * _density(e, tri_mat[t], q, delta, moduli, curved, cx, cy, cphi, cn, s, h)
        _matvec(rinv[t], s, w, True)
        for k in range(3):
            tens[k] = area[t] * w[k] / l2[t, k]
            for c in range(3):
                grad[t, eb[k], c] += tens[k] * d[k, c]
                grad[t, ea[k], c] -= tens[k] * d[k, c]
        if not want_hessian:
            continue
        if project:
            if curved[tri_mat[t]]:  # the linear law's Q is positive definite already
                _clamp_psd(h)
            for k in range(3):
                tens[k] = max(tens[k], 0.0)
        for k in range(3):  # g = R^-T h R^-1: the constitutive tangent in edge-strain space
            for j in range(3):
                acc = 0.0
                for a in range(3):
                    for b in range(3):
                        acc += rinv[t, a, k] * h[a, b] * rinv[t, b, j]
                g[k, j] = acc
        for k in range(3):  # edge-space tangent: M_kj d_k d_j^T + delta_kj t_k I
            for j in range(3):
                mkj = area[t] * g[k, j] / (l2[t, k] * l2[t, j])
                for a in range(3):
                    for b in range(3):
                        hd[3 * k + a, 3 * j + b] = mkj * d[k, a] * d[j, b]
            for a in range(3):
                hd[3 * k + a, 3 * k + a] += tens[k]
        # Vertex p ends edge p - 1 and starts edge p (edges (0,1), (1,2), (2,0)).
        for u in range(3):
            um = (u + 2) % 3
            for w2 in range(3):
                wm = (w2 + 2) % 3
                for a in range(3):
                    for b in range(3):
                        hess[t, 3 * u + a, 3 * w2 + b] = (
                            hd[3 * um + a, 3 * wm + b] - hd[3 * um + a, 3 * w2 + b]
                            - hd[3 * u + a, 3 * wm + b] + hd[3 * u + a, 3 * w2 + b])
    return energy, grad, hess


@njit(cache=True)
def _damping_forces(v, tris, beta, hess):
    """Stiffness-proportional damping f = -beta K v gathered to the vertices (n, 3)."""
    out = np.zeros_like(v)
    for t in range(tris.shape[0]):
        if beta[t] == 0.0:
            continue
        for i in range(9):
            acc = 0.0
            for j in range(9):
                acc += hess[t, i, j] * v[tris[t, j // 3], j % 3]
            out[tris[t, i // 3], i % 3] -= beta[t] * acc
    return out


@njit(cache=True)
def _gather(tris, per_tri, n):
    out = np.zeros((n, 3))
    for t in range(tris.shape[0]):
        for i in range(3):
            for c in range(3):
                out[tris[t, i], c] += per_tri[t, i, c]
    return out


def _moduli(material: Material) -> np.ndarray:
    return np.array([material.stretch_warp, material.stretch_weft, material.shear])


def _curved(material: Material) -> bool:
    return any(isinstance(c, PiecewiseLinearCurve)
               for c in (material.curve_warp, material.curve_weft, material.curve_shear))


class MembraneForce:
    """Strain-rosette membrane with analytic Jacobian and strain-rate damping (ForceTerm).

    `projected=True` returns a positive semi-definite tangent instead of the exact one (the
    constitutive Hessian clamped to PSD per triangle and compressive edge tensions dropped),
    for robust implicit steps. Damping f = -beta K v always uses the projected stiffness.
    """

    def __init__(self, model: ClothModel, *, projected: bool = False):
        self.model = model
        self.projected = projected
        self.tris = np.ascontiguousarray(model.triangles, dtype=np.int64)
        self.l2, self.rinv = rosette_matrices(model.rest_tri_uv)
        self.area = model.rest_areas()
        self.tri_mat = np.ascontiguousarray(model.tri_material, dtype=np.int64)
        mats = model.materials
        self.q = np.array([m.plane_stress_matrix() for m in mats])
        self.delta = np.array([1.0 - m.poisson_warp_weft * m.poisson_weft_warp for m in mats])
        self.moduli = np.array([_moduli(m) for m in mats])
        self.curved = np.array([_curved(m) for m in mats])
        self.curves = _curve_table(mats)
        self.beta = np.array([m.damping_strain for m in mats])[self.tri_mat]
        self.pattern = BlockPattern(self.tris, model.n_vertices)

    def elements(self, x: np.ndarray, want_hessian: bool, project: bool):
        """Per-triangle energies, gradients (m, 3, 3) and Hessian blocks (m, 9, 9)."""
        return membrane_elements(np.ascontiguousarray(x, dtype=float), self.tris, self.l2, self.rinv,
                                 self.area, self.tri_mat, self.q, self.delta, self.moduli,
                                 self.curved, *self.curves, want_hessian, project)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        n = self.model.n_vertices
        damped = bool(np.any(self.beta > 0))
        energy, grad, hess = self.elements(x, jacobian, self.projected)
        result = ForceResult(-_gather(self.tris, grad, n), energy=float(energy.sum()))
        if jacobian:
            result.dfdx = -self.pattern.assemble(hess)
        if damped:
            hp = hess if (jacobian and self.projected) else self.elements(x, True, True)[2]
            result.forces += _damping_forces(np.ascontiguousarray(v, dtype=float), self.tris,
                                             self.beta, hp)
            if jacobian:
                result.dfdv = -self.pattern.assemble(hp * self.beta[:, None, None])
        return result
