"""KES-FB2 pure bending: a 1 cm specimen bent between two chucks to curvature -2.5..2.5 1/cm.

B is the slope of moment per unit width against curvature between 0.5 and 1.5 1/cm (and
-0.5..-1.5), physics-validation.md section 3.2. Each chuck clamps an end edge of the strip in
the plane tangent to the arc of the imposed curvature kappa (chuck rotation kappa * L); the
interior relaxes to static equilibrium, and the chuck torque per unit width is, by virtual
work, M = dE/d(kappa L) / width with E the equilibrium strain energy. Narrow strip held as in
bending_length: the chucks hold each end section's middle and keep it from twisting, while it
may curve anticlastically.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from efabric.errors import ConfigError
from efabric.lab.conversions import si_bending_to_kes
from efabric.lab.figures import save_figure
from efabric.lab.rig import boundary_edges_on, equilibrium, figure_axes, lift, section_clamp, section_hold
from efabric.lab.specimens import strip_mesh
from efabric.physics.forces.bending import BendingForce, mirror_points
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model

GAUGE = 0.01  # m between the chucks
KAPPA_MAX = 250.0  # 1/m (2.5 1/cm)
SLOPE_RANGE = (50.0, 150.0)  # 1/m (0.5..1.5 1/cm)


def arc(p2: np.ndarray, kappa: float, length: float = GAUGE) -> np.ndarray:
    """Flat strip points bent onto a cylinder of curvature kappa about y for 0 <= x <= length.

    Points beyond either end continue along the end tangents (where a chuck's plane lies).
    """
    s = np.clip(p2[:, 0], 0.0, length)
    beyond = p2[:, 0] - s
    th = kappa * s
    if abs(kappa) < 1e-12:
        on = np.column_stack([s, p2[:, 1], np.zeros(len(s))])
    else:
        on = np.column_stack([np.sin(th) / kappa, p2[:, 1], (1.0 - np.cos(th)) / kappa])
    tangent = np.column_stack([np.cos(th), np.zeros(len(s)), np.sin(th)])
    return on + beyond[:, None] * tangent


@dataclass
class PureBendingResult:
    """KES-FB2 figures: B (N*m and gf*cm^2/cm) and the M(kappa) curve (1/m, N per unit width)."""

    angle_deg: float
    bending_rigidity_N_m: float
    curvature: np.ndarray = field(repr=False)
    moment: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"angle_deg": self.angle_deg, "bending_rigidity_N_m": self.bending_rigidity_N_m,
                "B_kes_gf_cm2_per_cm": si_bending_to_kes(self.bending_rigidity_N_m),
                "moment_at_max_curvature_N": float(self.moment[np.argmax(self.curvature)]),
                "curvature_per_m": self.curvature.tolist(), "moment_N": self.moment.tolist()}

    def plot(self, path: str, reference: np.ndarray | None = None) -> None:
        """M(kappa) in KES units; `reference` is an optional measured (2, k) curve in SI."""
        fig, ax = figure_axes((5, 4))
        ax.plot(self.curvature / 100, self.moment / 9.80665e-3, "o-", ms=3, label="simulated")
        if reference is not None:
            ax.plot(reference[0] / 100, reference[1] / 9.80665e-3, "k--", label="measured")
        ax.set_xlabel("curvature (1/cm)")
        ax.set_ylabel("moment (gf cm/cm)")
        ax.set_title(f"KES-FB2 at {self.angle_deg:g} deg: B = "
                     f"{si_bending_to_kes(self.bending_rigidity_N_m):.4f} gf cm2/cm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        save_figure(fig, path)


def pure_bending_test(material: Material, angle_deg: float = 0.0, *, nx: int = 10, ny: int = 2,
                      steps: int = 10, curvatures: np.ndarray | None = None) -> PureBendingResult:
    """Sweep curvature 0 -> +-2.5 1/cm in `steps` steps each way (or the given curvatures, 1/m).

    B is the mean of the least-squares slopes over 0.5..1.5 and -0.5..-1.5 1/cm (each needs two
    or more curvatures in its range).
    """
    width = GAUGE / nx / 4 * ny
    p2, tris = strip_mesh(GAUGE, width, nx, ny)
    a = np.radians(angle_deg)
    model = build_cloth_model(p2, tris, material, warp=(np.cos(a), np.sin(a)))
    ends = np.flatnonzero((p2[:, 0] < 1e-12) | (p2[:, 0] > GAUGE * (1 - 1e-12)))
    edges = boundary_edges_on(model, ends)
    edges = edges[np.abs(p2[edges[:, 0], 0] - p2[edges[:, 1], 0]) < 1e-12]  # the two end edges
    flat_ghosts = mirror_points(model, edges, lift(p2))[:, :2]
    membrane = MembraneForce(model)
    hold = section_hold(model, p2)
    sections = [np.flatnonzero(p2[:, 0] < 1e-12), np.flatnonzero(p2[:, 0] > GAUGE * (1 - 1e-12))]

    def energy(kappa: float) -> float:
        bending = BendingForce(model, clamped_edges=edges, clamp_points=arc(flat_ghosts, kappa))
        terms = [membrane, bending, hold]
        th = kappa * np.clip(p2[:, 0], 0.0, GAUGE)  # each chuck's section moves along its normal
        normal = np.column_stack([-np.sin(th), np.zeros(len(th)), np.cos(th)])
        constraints = section_clamp(model.n_vertices, sections, p2, normal)
        x = equilibrium(model, terms, arc(p2, kappa), constraints,
                        what=f"pure bending, kappa {kappa:.1f} 1/m")
        v = np.zeros_like(x)
        return sum(t.evaluate(x, v, 0.0).energy for t in terms)

    sweep = np.linspace(0.0, KAPPA_MAX, steps + 1)
    kappas = np.concatenate([-sweep[:0:-1], sweep]) if curvatures is None \
        else np.sort(np.asarray(curvatures, dtype=float))
    lo, hi = SLOPE_RANGE
    ranges = [(sign * kappas >= lo - 1e-9) & (sign * kappas <= hi + 1e-9) for sign in (1.0, -1.0)]
    ranges = [sel for sel in ranges if np.count_nonzero(sel) >= 2]
    if not ranges:
        raise ConfigError("pure bending needs two curvatures within 0.5..1.5 1/cm", item="curvatures")
    dk = 1e-3 * KAPPA_MAX
    moments = np.array([(energy(k + dk) - energy(k - dk)) / (2 * dk * GAUGE * width) for k in kappas])
    slope = np.mean([np.polyfit(kappas[sel], moments[sel], 1)[0] for sel in ranges])
    return PureBendingResult(angle_deg, float(slope), kappas, moments)
