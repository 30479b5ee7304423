"""KES-FB1 shear: a 20 cm x 5 cm specimen sheared to +-8 deg under a 10 gf/cm clamp tension.

G is the slope of shear force per unit length against shear angle between 0.5 and 5 deg, in
gf/cm/deg (physics-validation.md 3.2). The lower clamp is fixed; the upper clamp moves sideways
by 5 cm tan(phi) and carries the tension as nodal forces, free to move along the gauge. The
force includes the tension's share T tan(phi) (a membrane in simple shear under tension has
F_s = (G12 h + T/lambda) tan(phi)); shear_modulus_N_m subtracts it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from efabric.lab import conversions as cv
from efabric.lab.fast import end_loads
from efabric.lab.figures import save_figure
from efabric.lab.rig import equilibrium, figure_axes, reaction
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.loads import PointLoads
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import ClothModel, build_cloth_model

CLAMP_LENGTH = 0.20  # m
GAUGE = 0.05  # m
TENSION = cv.gf_per_cm_to_n_per_m(10.0)  # N/m
MAX_ANGLE_DEG = 8.0
SLOPE_RANGE_DEG = (0.5, 5.0)


@dataclass
class ShearResult:
    """KES-FB1 shear figures and the force (N/m) against angle (deg) curve."""

    angle_deg: float
    G_kes_gf_cm_deg: float
    shear_modulus_N_m: float
    shear_angle_deg: np.ndarray = field(repr=False)
    shear_force_N_m: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"angle_deg": self.angle_deg, "G_kes_gf_cm_deg": self.G_kes_gf_cm_deg,
                "G_N_m_per_rad": cv.kes_shear_to_si(self.G_kes_gf_cm_deg),
                "shear_modulus_N_m": self.shear_modulus_N_m, "tension_N_m": TENSION,
                "shear_angle_deg": self.shear_angle_deg.tolist(),
                "shear_force_N_m": self.shear_force_N_m.tolist()}

    def plot(self, path: str) -> None:
        fig, ax = figure_axes((5, 4))
        ax.plot(self.shear_angle_deg, cv.n_per_m_to_gf_per_cm(1.0) * self.shear_force_N_m, "o-", ms=3)
        ax.set_xlabel("shear angle (deg)")
        ax.set_ylabel("shear force (gf/cm)")
        ax.set_title(f"KES-FB1 shear: G = {self.G_kes_gf_cm_deg:.3f} gf/cm/deg")
        ax.grid(alpha=0.3)
        save_figure(fig, path)


@dataclass
class ShearSpecimen:
    """The KES-FB1 specimen in its clamps: model, clamp vertices, in-plane constraints, tension."""

    p2: np.ndarray
    model: ClothModel
    lower: np.ndarray
    upper: np.ndarray
    constraints: VertexConstraints
    tension: list

    def sheared(self, x: np.ndarray, phi_deg: float) -> np.ndarray:
        """x with the upper clamp moved sideways to shear angle phi."""
        x = x.copy()
        x[self.upper, 0] = self.p2[self.upper, 0] + GAUGE * np.tan(np.radians(phi_deg))
        return x

    def flat(self) -> np.ndarray:
        """The unsheared flat positions (n, 3)."""
        return np.column_stack([self.p2, np.zeros(len(self.p2))])


def shear_specimen(material: Material, angle_deg: float = 0.0, nx: int = 16, ny: int = 4) -> ShearSpecimen:
    """The 20 x 5 cm specimen, warp at angle_deg from the gauge direction, held in plane."""
    p2, tris = rectangle_mesh(CLAMP_LENGTH, GAUGE, nx, ny)
    a = np.radians(90.0 - angle_deg)
    model = build_cloth_model(p2, tris, material, warp=(np.cos(a), np.sin(a)))
    n = model.n_vertices
    lower = np.flatnonzero(p2[:, 1] < 1e-12)
    upper = np.flatnonzero(p2[:, 1] > GAUGE * (1 - 1e-12))
    c = VertexConstraints.free(n)
    c.slide(np.arange(n), np.tile([0.0, 0.0, 1.0], (n, 1)))
    c.fix(lower)
    c.slide(upper, np.tile([1.0, 0.0, 0.0], (len(upper), 1)))
    f = np.zeros((len(upper), 3))
    f[:, 1] = end_loads(p2[:, ::-1], upper, TENSION)
    return ShearSpecimen(p2, model, lower, upper, c, [PointLoads(upper, f)])


def shear_test(material: Material, angle_deg: float = 0.0, *, nx: int = 16, ny: int = 4, steps: int = 16
               ) -> ShearResult:
    """Shear sweep 0 -> 8 deg (`steps` steps); angle_deg is the warp's angle from the gauge direction.

    The response of this elastic model is odd in the angle, so the -8 deg half is its mirror.
    """
    spec = shear_specimen(material, angle_deg, nx, ny)
    terms = [MembraneForce(spec.model)]
    x = spec.flat()
    angles = np.linspace(0.0, MAX_ANGLE_DEG, steps + 1)
    forces = []
    for phi in angles:
        x = equilibrium(spec.model, terms, spec.sheared(x, phi), spec.constraints, loads=spec.tension,
                        force_scale=TENSION * CLAMP_LENGTH, what=f"KES-FB1 shear at {phi:.2f} deg")
        forces.append(float(reaction(terms, x, spec.upper)[0]) / CLAMP_LENGTH)
    forces = np.array(forces)
    lo, hi = SLOPE_RANGE_DEG
    sel = (angles >= lo - 1e-9) & (angles <= hi + 1e-9)
    slope_deg = float(np.polyfit(angles[sel], forces[sel], 1)[0])  # N/m per degree
    # F_s = (G + T / lambda) tan(phi): subtract the tension's share per radian of tan(phi).
    tan_slope = float(np.polyfit(np.tan(np.radians(angles[sel])), forces[sel], 1)[0])
    return ShearResult(angle_deg, cv.n_per_m_to_gf_per_cm(slope_deg), tan_slope - TENSION, angles, forces)
