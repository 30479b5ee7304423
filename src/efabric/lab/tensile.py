"""Uniaxial tensile rig (KES-FB1 / Instron): a strip cut at an angle to the warp, pulled by clamps.

KES-FB1 (physics-validation.md 3.2): 5 cm gauge length x 20 cm wide strip, clamped rigidly at both
ends, loaded to F_m = 500 gf/cm = 490.3 N/m; EMT = 100 eps_m, WT = integral of F d eps,
LT = WT / (F_m eps_m / 2), RT = 100 WT'/WT (WT' recovered on unloading). The narrow-strip option
lets the clamps slide sideways, so the strip is in uniaxial stress and its modulus is the off-axis
E(theta) of section 2.1. Stress is the clamp force per unit rest width (N/m) against engineering
strain; the strip stays in its plane (bending plays no part).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from efabric.errors import SolverDivergence
from efabric.lab import conversions as cv
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers.static import solve_static

KES_MAX_FORCE = cv.gf_per_cm_to_n_per_m(500.0)  # F_m, N/m
PROBE_STRAIN = 1e-5  # strain at which the initial modulus is measured


def off_axis_modulus(material: Material, angle_deg: float) -> float:
    """1/E(t) = cos^4/E1 + (1/G12 - 2 nu12/E1) sin^2 cos^2 + sin^4/E2, N/m (section 2.1)."""
    t = np.radians(angle_deg)
    c2, s2 = np.cos(t) ** 2, np.sin(t) ** 2
    e1, e2, g, nu = material.stretch_warp, material.stretch_weft, material.shear, material.poisson_warp_weft
    return 1.0 / (c2 * c2 / e1 + (1.0 / g - 2.0 * nu / e1) * s2 * c2 + s2 * s2 / e2)


@dataclass
class TensileResult:
    """Loading curve (strain, stress N/m), initial modulus N/m and, when loaded to F_m, KES values."""

    angle_deg: float
    strain: np.ndarray
    stress: np.ndarray
    modulus: float
    narrow: bool
    max_force: float | None = None
    unload_strain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    unload_stress: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def kes(self) -> dict[str, float]:
        """EMT (%), LT, WT (J/m^2 and gf cm/cm^2), RT (%) of a test loaded to max_force."""
        if self.max_force is None:
            return {}
        eps_m = float(self.strain[-1])
        wt = float(np.trapezoid(self.stress, self.strain))
        recovered = float(np.trapezoid(self.unload_stress[::-1], self.unload_strain[::-1]))
        return {
            "EMT_percent": 100.0 * eps_m,
            "LT": wt / (0.5 * self.max_force * eps_m),
            "WT_J_per_m2": wt,
            "WT_gf_cm_per_cm2": cv.si_energy_to_kes(wt),
            "RT_percent": 100.0 * recovered / wt,
        }

    def figures(self) -> dict:
        """The --json figures of `efabric lab tensile`."""
        return {"angle_deg": self.angle_deg, "strip": "narrow" if self.narrow else "kes",
                "strain": self.strain.tolist(), "stress_N_per_m": self.stress.tolist(),
                "modulus_N_per_m": self.modulus, **self.kes()}


class TensileRig:
    """A gauge_length x width strip (x along the pull) whose warp makes angle_deg with the pull."""

    def __init__(self, material: Material, angle_deg: float = 0.0, *, narrow: bool = False,
                 gauge_length: float = 0.05, width: float | None = None,
                 cells: tuple[int, int] | None = None):
        self.angle_deg = angle_deg
        self.narrow = narrow
        self.length = gauge_length
        self.width = (0.01 if narrow else 0.20) if width is None else width
        nx, ny = cells if cells is not None else ((6, 2) if narrow else (6, 12))
        rest, tris = rectangle_mesh(self.length, self.width, nx, ny)
        t = np.radians(angle_deg)
        self.model = build_cloth_model(rest, tris, material, warp=(np.cos(t), np.sin(t)))
        self.rest = np.column_stack([rest, np.zeros(len(rest))])
        self.left = np.flatnonzero(np.isclose(rest[:, 0], 0.0))
        self.right = np.flatnonzero(np.isclose(rest[:, 0], self.length))
        self.forces = [MembraneForce(self.model)]
        self.constraints = self._constraints()
        self._x = self.rest.copy()
        self._strain = 0.0

    def _constraints(self) -> VertexConstraints:
        n = self.model.n_vertices
        c = VertexConstraints.free(n)
        c.slide(np.arange(n), np.tile([0.0, 0.0, 1.0], (n, 1)))  # plane problem
        clamps = np.concatenate([self.left, self.right])
        if self.narrow:  # clamps hold the pull direction only; one vertex removes the rigid slide
            c.slide(clamps, np.tile([1.0, 0.0, 0.0], (len(clamps), 1)))
            c.fix(self.left[:1])
        else:
            c.fix(clamps)
        return c

    def stress_at(self, strain: float) -> float:
        """Clamp force per unit rest width (N/m) at an engineering strain of the gauge length."""
        if self._strain > 0:  # predict from the last solution, displacements scaled
            x0 = self.rest + (self._x - self.rest) * (strain / self._strain)
        else:
            x0 = self.rest * [1.0 + strain, 1.0, 1.0]
        x0[self.right, 0] = self.length * (1.0 + strain)
        res = solve_static(self.model, self.forces, x0, constraints=self.constraints, max_iter=60)
        if not res.converged:
            raise SolverDivergence(f"tensile rig: no equilibrium at strain {strain:.4g} "
                                   f"(residual {res.residual:.3g} N)")
        self._x, self._strain = res.x, strain
        f = self.forces[0].evaluate(res.x, np.zeros_like(res.x), 0.0).forces
        return float(-f[self.right, 0].sum() / self.width)

    def run(self, *, max_strain: float | None = None, max_force: float | None = KES_MAX_FORCE,
            steps: int = 20) -> TensileResult:
        """Initial modulus, then the loading curve to max_strain, or to max_force and back again."""
        modulus = self.stress_at(PROBE_STRAIN) / PROBE_STRAIN
        if max_strain is None:
            eps_m = self._strain_at_force(max_force, modulus)
        else:
            eps_m, max_force = max_strain, None
        strain = np.linspace(0.0, eps_m, steps + 1)
        self._x, self._strain = self.rest.copy(), 0.0
        stress = np.array([0.0] + [self.stress_at(e) for e in strain[1:]])
        result = TensileResult(self.angle_deg, strain, stress, modulus, self.narrow, max_force)
        if max_force is not None:
            back = strain[::-1]
            result.unload_strain = back
            result.unload_stress = np.array([self.stress_at(e) if e > 0 else 0.0 for e in back])
        return result

    def _strain_at_force(self, force: float, modulus: float) -> float:
        hi = force / modulus
        while self.stress_at(hi) < force:
            hi *= 2.0
            if hi > 10.0:
                raise SolverDivergence(f"tensile rig: {force:.4g} N/m not reached below 1000 % strain")
        return brentq(lambda e: self.stress_at(e) - force, 0.0, hi, xtol=1e-12, rtol=1e-10)


def tensile_test(material: Material, angle_deg: float = 0.0, *, max_strain: float | None = None,
                 max_force: float = KES_MAX_FORCE, narrow: bool = False, steps: int = 20) -> TensileResult:
    """Run the tensile rig: displacement-controlled to max_strain, or to max_force (KES) and back."""
    rig = TensileRig(material, angle_deg, narrow=narrow)
    return rig.run(max_strain=max_strain, max_force=max_force, steps=steps)
