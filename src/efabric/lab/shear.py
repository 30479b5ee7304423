"""KES-FB1 shear: a 20 cm x 5 cm specimen sheared to +-8 deg under a 10 gf/cm clamp tension.

G is the slope of shear force per unit length against shear angle between 0.5 and 5 deg, in
gf/cm/deg (physics-validation.md 3.2). The lower clamp is fixed; the upper clamp moves sideways
by 5 cm tan(phi) and carries the tension as nodal forces, free to move along the gauge. The
force includes the tension's share T tan(phi) (a membrane in simple shear under tension has
F_s = (G12 h + T/lambda) tan(phi)); shear_modulus_N_m subtracts it. A material with shear
friction (physics/forces/hysteresis.py) runs the full KES cycle and reports 2HG and 2HG5.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from efabric.lab import conversions as cv
from efabric.lab.fast import end_loads
from efabric.lab.figures import save_figure
from efabric.lab.rig import equilibrium, figure_axes, reaction
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.hysteresis import ShearFrictionForce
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
    """KES-FB1 figures, the first loading curve 0 -> 8 deg and, with friction, the full loop.

    Forces are per unit clamp length (N/m) against the shear angle (deg); 2HG and 2HG5 are the
    loop widths at 0.5 and 5 deg (zero for a material without shear friction, whose response is
    odd in the angle: the loop is not run).
    """

    angle_deg: float
    G_kes_gf_cm_deg: float
    shear_modulus_N_m: float
    shear_angle_deg: np.ndarray = field(repr=False)
    shear_force_N_m: np.ndarray = field(repr=False)
    two_hg_gf_cm: float = 0.0
    two_hg5_gf_cm: float = 0.0
    loop_angle_deg: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    loop_force_N_m: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def figures(self) -> dict:
        return {"angle_deg": self.angle_deg, "G_kes_gf_cm_deg": self.G_kes_gf_cm_deg,
                "G_N_m_per_rad": cv.kes_shear_to_si(self.G_kes_gf_cm_deg),
                "shear_modulus_N_m": self.shear_modulus_N_m, "tension_N_m": TENSION,
                "2HG_gf_cm": self.two_hg_gf_cm, "2HG5_gf_cm": self.two_hg5_gf_cm,
                "shear_angle_deg": self.shear_angle_deg.tolist(),
                "shear_force_N_m": self.shear_force_N_m.tolist(),
                "loop_angle_deg": self.loop_angle_deg.tolist(),
                "loop_force_N_m": self.loop_force_N_m.tolist()}

    def plot(self, path: str) -> None:
        fig, ax = figure_axes((5, 4))
        gf = cv.n_per_m_to_gf_per_cm(1.0)
        if len(self.loop_angle_deg):
            ax.plot(self.loop_angle_deg, gf * self.loop_force_N_m, "o-", ms=2,
                    label="0 -> +8 -> -8 -> +8 deg")
            ax.legend()
        else:
            ax.plot(self.shear_angle_deg, gf * self.shear_force_N_m, "o-", ms=3)
        ax.set_xlabel("shear angle (deg)")
        ax.set_ylabel("shear force (gf/cm)")
        ax.set_title(f"KES-FB1 shear: G = {self.G_kes_gf_cm_deg:.3f} gf/cm/deg\n"
                     f"2HG = {self.two_hg_gf_cm:.2f}, 2HG5 = {self.two_hg5_gf_cm:.2f} gf/cm", fontsize=10)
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


def _slopes(angles: np.ndarray, forces: np.ndarray) -> tuple[float, float]:
    """Slope (N/m per deg) over 0.5..5 deg (either sign), and the slope against tan(phi), N/m."""
    lo, hi = SLOPE_RANGE_DEG
    sel = (np.abs(angles) >= lo - 1e-9) & (np.abs(angles) <= hi + 1e-9)
    per_deg = float(np.polyfit(angles[sel], forces[sel], 1)[0])
    per_tan = float(np.polyfit(np.tan(np.radians(angles[sel])), forces[sel], 1)[0])
    return per_deg, per_tan


def width_at(up_angle: np.ndarray, up_force: np.ndarray, down_angle: np.ndarray, down_force: np.ndarray,
             phi: float) -> float:
    """Loop width (N/m) at +-phi: rising minus falling branch, averaged over the two signs."""
    def on(a, f, p):
        order = np.argsort(a)
        return float(np.interp(p, a[order], f[order]))

    return 0.5 * sum(on(up_angle, up_force, p) - on(down_angle, down_force, p) for p in (phi, -phi))


def _sweep(spec: ShearSpecimen, terms: list, friction: ShearFrictionForce | None, path: np.ndarray
           ) -> np.ndarray:
    """Clamp force per unit length (N/m) along the angle path (deg), committing friction slip."""
    x = spec.flat()
    forces = []
    for phi in path:
        x = equilibrium(spec.model, terms, spec.sheared(x, phi), spec.constraints, loads=spec.tension,
                        force_scale=TENSION * CLAMP_LENGTH, what=f"KES-FB1 shear at {phi:.2f} deg")
        forces.append(float(reaction(terms, x, spec.upper)[0]) / CLAMP_LENGTH)
        if friction is not None:
            friction.slip = friction.committed(x)
    return np.array(forces)


def shear_forces(material: Material, angles_deg: np.ndarray, angle_deg: float = 0.0) -> np.ndarray:
    """Shear force per unit length (N/m) on first loading to the increasing angles (deg)."""
    spec = shear_specimen(material, angle_deg)
    friction = ShearFrictionForce(spec.model) if material.has_shear_friction else None
    terms = [MembraneForce(spec.model)] + ([] if friction is None else [friction])
    return _sweep(spec, terms, friction, np.asarray(angles_deg, dtype=float))


def shear_test(material: Material, angle_deg: float = 0.0, *, nx: int = 16, ny: int = 4, steps: int = 16
               ) -> ShearResult:
    """Shear sweep 0 -> 8 deg in `steps` steps; angle_deg is the warp's angle from the gauge direction.

    Without shear friction the response is odd in the angle, so G comes from that sweep. With it
    the rig goes on +8 -> -8 -> +8 deg (the KES cycle), committing the friction slip after each
    step; G is then the mean slope of the two branches over 0.5..5 deg, and 2HG, 2HG5 the widths.
    """
    spec = shear_specimen(material, angle_deg, nx, ny)
    membrane = MembraneForce(spec.model)
    friction = ShearFrictionForce(spec.model) if material.has_shear_friction else None
    terms = [membrane] if friction is None else [membrane, friction]
    half = np.linspace(0.0, MAX_ANGLE_DEG, steps + 1)
    path = half if friction is None else np.concatenate(
        [half, np.linspace(MAX_ANGLE_DEG, -MAX_ANGLE_DEG, 2 * steps + 1)[1:],
         np.linspace(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, 2 * steps + 1)[1:]])
    forces = _sweep(spec, terms, friction, path)
    first = slice(0, steps + 1)
    if friction is None:
        per_deg, per_tan = _slopes(path, forces)
        return ShearResult(angle_deg, cv.n_per_m_to_gf_per_cm(per_deg), per_tan - TENSION, path, forces)
    down = slice(steps, 3 * steps + 1)
    up = slice(3 * steps, 5 * steps + 1)
    slopes = [_slopes(path[b], forces[b]) for b in (down, up)]
    per_deg, per_tan = np.mean(slopes, axis=0)
    two_hg, two_hg5 = (cv.n_per_m_to_gf_per_cm(width_at(path[up], forces[up], path[down], forces[down], p))
                       for p in (0.5, 5.0))
    # F_s = (G + T / lambda) tan(phi) on each branch: subtract the tension's share.
    return ShearResult(angle_deg, cv.n_per_m_to_gf_per_cm(float(per_deg)), float(per_tan) - TENSION,
                       path[first], forces[first], two_hg, two_hg5, path, forces)
