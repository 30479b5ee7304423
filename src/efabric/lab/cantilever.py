"""The Eischen tip-loaded cantilever rig and the pure-bending strip (physics-validation.md 1.3, 6.2).

A strip of N x 1 square cells (length L = 1, width L/N), E*A = 2 sqrt(3)e-3 N and
EI = 2 sqrt(3)e-9 N*m per unit width, clamped at x = 0 (both edge vertices fixed plus the
clamp hinge), loaded at the tip by P = lambda EI / L^2 per unit width in -z; static Newton
solve with load continuation.

The strip's material is isotropic in bending (B = EI in every direction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.lab.elastica import elastica_curve, tip_loaded_elastica
from efabric.lab.figures import save_figure
from efabric.lab.rig import specimen_forces
from efabric.physics.forces.base import ForceResult, ForceTerm
from efabric.physics.forces.loads import PointLoads
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import ClothModel, build_cloth_model
from efabric.physics.solvers.static import solve_static
from efabric.physics.sparse import BlockPattern

LENGTH = 1.0
EA = 2.0 * np.sqrt(3.0) * 1e-3  # N per unit width
EI = 2.0 * np.sqrt(3.0) * 1e-9  # N*m per unit width

EISCHEN = Material(name="eischen", areal_density=1.0, thickness=np.sqrt(12.0 * EI / EA),
                   stretch_warp=EA, stretch_weft=EA, shear=0.5 * EA, poisson_warp_weft=0.0,
                   bending_warp=EI, bending_weft=EI, bending_bias=EI,
                   source="Eischen benchmark, physics-validation.md section 1.3")


@dataclass
class Strip:
    """A clamped strip: model, flat positions (n, 3), its forces, tip and next-to-tip vertices."""

    model: ClothModel
    x0: np.ndarray
    forces: list[ForceTerm]
    tip: np.ndarray
    before_tip: np.ndarray
    width: float


def clamped_strip(elements: int, material: Material = EISCHEN) -> Strip:
    """N x 1 square cells along +x, the x = 0 edge clamped flat (fixed vertices + clamp hinge)."""
    if elements < 1:
        raise ValueError("the strip needs at least one element")
    width = LENGTH / elements
    verts, tris = rectangle_mesh(LENGTH, width, elements, 1, "right")
    fixed = np.zeros(len(verts), dtype=bool)
    fixed[[0, 1]] = True
    model = build_cloth_model(verts, tris, material, fixed=fixed)
    x0 = np.column_stack([verts, np.zeros(len(verts))])
    tip = np.array([2 * elements, 2 * elements + 1])
    return Strip(model, x0, specimen_forces(model, np.array([[0, 1]]), x0), tip, tip - 2, width)


@dataclass
class CantileverResult:
    """Tip displacements over L (dx: axial shortening, dy: deflection) and the elastica's."""

    lam: float
    elements: int
    dx_over_L: float
    dy_over_L: float
    reference_dx_over_L: float
    reference_dy_over_L: float
    x: np.ndarray  # (n, 3) equilibrium positions
    iterations: int

    def as_dict(self) -> dict:
        return {"lambda": self.lam, "elements": self.elements, "dx_over_L": self.dx_over_L,
                "dy_over_L": self.dy_over_L, "reference_dx_over_L": self.reference_dx_over_L,
                "reference_dy_over_L": self.reference_dy_over_L}


def _solve(strip: Strip, loads: list, load_steps: int) -> tuple[np.ndarray, int]:
    full = sum(term.evaluate(strip.x0, strip.x0, 0.0).forces for term in loads)
    result = solve_static(strip.model, strip.forces, strip.x0, loads=loads,
                          load_steps=load_steps, tol=1e-8, atol=1e-10 * np.abs(full).max(initial=1e-300))
    return result.x, result.iterations


def tip_loaded_cantilever(lam: float, elements: int = 16, load_steps: int | None = None) -> CantileverResult:
    """Static tip-loaded cantilever at load parameter lambda = P L^2/EI (Eischen set)."""
    if lam < 0:
        raise ValueError("lambda must not be negative")
    strip = clamped_strip(elements)
    load = lam * EI / LENGTH**2 * strip.width / len(strip.tip)
    loads = [PointLoads(strip.tip, np.array([0.0, 0.0, -load]))] if lam > 0 else []
    steps = max(1, int(np.ceil(2 * lam))) if load_steps is None else load_steps
    x, iterations = _solve(strip, loads, steps)
    tip = x[strip.tip].mean(axis=0)
    ref_dx, ref_dy, _ = tip_loaded_elastica(lam)
    return CantileverResult(lam, elements, float((LENGTH - tip[0]) / LENGTH), float(-tip[2] / LENGTH),
                            ref_dx, ref_dy, x, iterations)


class EndMoment:
    """A conservative end couple: energy -M phi with phi = atan2(d_z, d_x) of each tip segment d.

    Forces M grad(phi) on the tip vertices and the opposite on the ones before them (a follower
    couple of moment M per segment, N*m), exact Jacobian.
    """

    def __init__(self, n_vertices: int, tip: np.ndarray, before: np.ndarray, moment: np.ndarray):
        self.n = n_vertices
        self.pairs = np.column_stack([before, tip]).astype(np.int64)
        self.moment = np.broadcast_to(np.asarray(moment, dtype=float), (len(tip),))
        self.pattern = BlockPattern(self.pairs, n_vertices)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        d = x[self.pairs[:, 1]] - x[self.pairs[:, 0]]
        dx, dz = d[:, 0], d[:, 2]
        r2 = dx * dx + dz * dz
        m = self.moment
        grad = np.zeros_like(d)
        grad[:, 0], grad[:, 2] = -dz / r2, dx / r2
        forces = np.zeros((self.n, 3))
        np.add.at(forces, self.pairs[:, 1], m[:, None] * grad)
        np.add.at(forces, self.pairs[:, 0], -m[:, None] * grad)
        result = ForceResult(forces, energy=-float(np.sum(m * np.arctan2(dz, dx))))
        if jacobian:
            hess = np.zeros((len(d), 3, 3))
            hess[:, 0, 0], hess[:, 2, 2] = 2 * dx * dz / r2**2, -2 * dx * dz / r2**2
            hess[:, 0, 2] = hess[:, 2, 0] = (dz * dz - dx * dx) / r2**2
            mh = m[:, None, None] * hess
            blocks = np.zeros((len(d), 6, 6))
            blocks[:, :3, :3], blocks[:, 3:, 3:] = mh, mh
            blocks[:, :3, 3:], blocks[:, 3:, :3] = -mh, -mh
            result.dfdx = self.pattern.assemble(blocks)
        return result


def pure_bending(elements: int = 16, load_steps: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Tip position (x, z)/L under the end moment (pi/2) EI/L, and the quarter circle's (2/pi, 2/pi)."""
    strip = clamped_strip(elements)
    moment = 0.5 * np.pi * EI / LENGTH * strip.width / len(strip.tip)
    couple = EndMoment(strip.model.n_vertices, strip.tip, strip.before_tip, moment)
    x, _ = _solve(strip, [couple], load_steps)
    tip = x[strip.tip].mean(axis=0)
    return np.array([tip[0], tip[2]]) / LENGTH, np.full(2, 2.0 / np.pi)


def plot_cantilever(results: list[CantileverResult], path: str) -> None:
    """Simulated strip centre lines (dots) against the elastica (lines), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for r in results:
        xr, vr = elastica_curve(r.lam, 201)
        line, = ax.plot(xr, -vr, lw=1)
        centre = 0.5 * (r.x[0::2] + r.x[1::2])
        ax.plot(centre[:, 0], centre[:, 2], "o", ms=2.5, color=line.get_color(), label=f"lambda = {r.lam:g}")
    ax.set_aspect("equal")
    ax.set_xlabel("x / L")
    ax.set_ylabel("z / L")
    n = results[0].elements if results else 0
    ax.set_title(f"tip-loaded cantilever, {n} elements (dots) vs elastica (lines)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)
