"""Buckling rigs: a strip under end compression, and a sheared specimen wrinkling.

Linear (eigenvalue) buckling of the flat pre-buckled state: the out-of-plane tangent stiffness
K(P) = K0 - P G (G from the tangent at a small pre-load P0) becomes singular at the critical
load, P_cr = 1 / max eig(G, K0). Euler: clamped-free pi^2 B / (4 L^2), clamped-clamped
4 pi^2 B / L^2 per unit width (physics-validation.md section 6.3). The post-buckled shape is
a static solve at a load above P_cr, started from the buckling mode. Shear buckling sweeps the
KES-FB1 shear angle and reports the first angle where the out-of-plane tangent loses
definiteness, with the mode (the wrinkle pattern) and its wrinkle count.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.special import ellipk

from efabric.errors import ConfigError
from efabric.lab.fast import end_loads
from efabric.lab.figures import save_figure
from efabric.lab.rig import (
    boundary_edges_on,
    equilibrium,
    figure_axes,
    fixed_constraints,
    lift,
    specimen_forces,
)
from efabric.lab.shear import CLAMP_LENGTH, MAX_ANGLE_DEG, TENSION, shear_specimen
from efabric.lab.specimens import strip_mesh
from efabric.physics.forces.base import sum_forces
from efabric.physics.forces.loads import PointLoads
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model

CASES = {"clamped-free": 0.25, "clamped-clamped": 4.0}  # P_cr = factor * pi^2 B / L^2


def euler_load(bending: float, length: float, case: str) -> float:
    """Euler critical load per unit width, N/m."""
    return CASES[case] * np.pi**2 * bending / length**2


def elastica_load_ratio(tip_rotation_deg: float) -> float:
    """Clamped-free elastica: P / P_cr = (2 K(k) / pi)^2 with k = sin(alpha / 2) (alpha: tip rotation)."""
    k = np.sin(np.radians(tip_rotation_deg) / 2)
    return float((2 * ellipk(k * k) / np.pi) ** 2)


def out_of_plane_stiffness(terms, x: np.ndarray, free_z: np.ndarray) -> np.ndarray:
    """Dense z-z block of K = -df/dx on the vertices free_z."""
    k = -sum_forces(terms, x, np.zeros_like(x), 0.0, jacobian=True).dfdx
    idx = 3 * free_z + 2
    return k[idx][:, idx].toarray()


@dataclass
class BucklingResult:
    """Critical load per unit width (N/m), Euler's value, and the post-buckled shape."""

    case: str
    angle_deg: float
    length_m: float
    critical_load_N_m: float
    euler_load_N_m: float
    post_load_N_m: float
    tip_rotation_deg: float | None
    mode: np.ndarray = field(repr=False)
    post_buckled: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"case": self.case, "angle_deg": self.angle_deg, "length_m": self.length_m,
                "critical_load_N_m": self.critical_load_N_m, "euler_load_N_m": self.euler_load_N_m,
                "ratio_to_euler": self.critical_load_N_m / self.euler_load_N_m,
                "post_load_N_m": self.post_load_N_m, "tip_rotation_deg": self.tip_rotation_deg}

    def plot(self, path: str) -> None:
        fig, ax = figure_axes((6, 3))
        x = self.post_buckled
        ax.plot(x[:, 0] * 100, x[:, 2] * 100, ".", ms=3)
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("z (cm)")
        ax.set_title(f"{self.case}: P_cr = {self.critical_load_N_m:.4g} N/m "
                     f"(Euler {self.euler_load_N_m:.4g}); shape at {self.post_load_N_m:.3g} N/m")
        save_figure(fig, path)


def compression_buckling(material: Material, case: str = "clamped-free", angle_deg: float = 0.0, *,
                         length: float = 0.05, nx: int = 20, ny: int = 2, post_factor: float = 1.2
                         ) -> BucklingResult:
    """Critical end load of a strip cut at angle_deg from the warp, and its shape at post_factor P_cr."""
    if case not in CASES:
        raise ConfigError(f"unknown buckling case (choose {', '.join(CASES)})", item=case)
    width = length / nx / 4 * ny
    p2, tris = strip_mesh(length, width, nx, ny)
    a = np.radians(angle_deg)
    model = build_cloth_model(p2, tris, material, warp=(np.cos(a), np.sin(a)))
    n = model.n_vertices
    x0 = lift(p2)
    root = np.flatnonzero(p2[:, 0] < 1e-12)
    tip = np.flatnonzero(p2[:, 0] > length * (1 - 1e-12))
    clamped = root if case == "clamped-free" else np.concatenate([root, tip])
    terms = specimen_forces(model, boundary_edges_on(model, clamped), x0)
    push = np.zeros((len(tip), 3))
    push[:, 0] = -end_loads(p2, tip, 1.0)  # nodal forces per N/m of line load
    b = float(material.bending_rigidity(a))
    p_euler = euler_load(b, length, case)
    # Pre-buckled, in-plane state under a small load P0.
    p0 = 1e-3 * p_euler
    plane = fixed_constraints(n, root)
    plane.slide(np.arange(n), np.tile([0.0, 0.0, 1.0], (n, 1)))
    plane.fix(root[:1])
    xp = equilibrium(model, terms, x0, plane, loads=[PointLoads(tip, p0 * push)], force_scale=p0 * width,
                     what=f"buckling pre-load ({case})")
    free_z = np.setdiff1d(np.arange(n), clamped)
    k0 = out_of_plane_stiffness(terms, x0, free_z)
    g = (k0 - out_of_plane_stiffness(terms + [PointLoads(tip, p0 * push)], xp, free_z)) / p0
    mu, vec = sla.eigh(0.5 * (g + g.T), 0.5 * (k0 + k0.T))
    p_cr = 1.0 / mu[-1]
    mode = np.zeros(n)
    mode[free_z] = vec[:, -1] / np.abs(vec[:, -1]).max()
    # Post-buckled equilibrium: start from the mode, load above P_cr.
    p_post = post_factor * p_cr
    cons = fixed_constraints(n, root)
    if case == "clamped-clamped":
        cons.slide(tip, np.tile([0.0, 0.0, 1.0], (len(tip), 1)))
    x_start = x0.copy()
    x_start[:, 2] += 0.3 * length * mode  # well off the straight (unstable) branch
    post = equilibrium(model, terms, x_start, cons, loads=[PointLoads(tip, p_post * push)],
                       force_scale=p_post * width, what=f"post-buckling ({case})")
    before_tip = np.flatnonzero(np.isclose(p2[:, 0], length - length / nx))
    end = post[tip].mean(axis=0) - post[before_tip].mean(axis=0)
    rotation = float(np.degrees(np.arctan2(abs(end[2]), end[0]))) if case == "clamped-free" else None
    return BucklingResult(case, angle_deg, length, float(p_cr), p_euler, float(p_post), rotation, mode, post)


@dataclass
class ShearBucklingResult:
    """Onset shear angle of wrinkling (deg), the wrinkle mode and its wrinkle count."""

    onset_angle_deg: float | None
    wrinkles: int
    angles_deg: np.ndarray = field(repr=False)
    lowest_stiffness: np.ndarray = field(repr=False)
    positions: np.ndarray = field(repr=False)
    mode: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"onset_angle_deg": self.onset_angle_deg, "wrinkles": self.wrinkles,
                "tension_N_m": TENSION, "angles_deg": self.angles_deg.tolist(),
                "lowest_stiffness_N_m": self.lowest_stiffness.tolist()}

    def plot(self, path: str) -> None:
        """The wrinkle pattern: the buckling mode's out-of-plane amplitude over the specimen."""
        fig, ax = figure_axes((7, 2.6))
        p = self.positions
        sc = ax.tricontourf(p[:, 0] * 100, p[:, 1] * 100, self.mode, levels=21, cmap="RdBu")
        fig.colorbar(sc, ax=ax, label="mode amplitude")
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        onset = "none up to 8 deg" if self.onset_angle_deg is None else f"{self.onset_angle_deg:.2f} deg"
        ax.set_title(f"Shear buckling: onset {onset}, {self.wrinkles} wrinkles")
        save_figure(fig, path)


def shear_buckling(material: Material, angle_deg: float = 0.0, *, nx: int = 32, ny: int = 8, steps: int = 16
                   ) -> ShearBucklingResult:
    """KES-FB1 shear sweep with the out-of-plane tangent's lowest eigenvalue at each angle.

    Onset is where it first turns negative (linear interpolation between sweep angles); the
    wrinkles are the sign changes of that mode along the specimen's mid-line.
    """
    spec = shear_specimen(material, angle_deg, nx, ny)
    model = spec.model
    terms = specimen_forces(model)
    free_z = np.setdiff1d(np.arange(model.n_vertices), np.concatenate([spec.lower, spec.upper]))
    angles = np.linspace(0.0, MAX_ANGLE_DEG, steps + 1)
    x = spec.flat()
    lowest, modes, shapes = [], [], []
    for phi in angles:
        x = equilibrium(model, terms, spec.sheared(x, phi), spec.constraints, loads=spec.tension,
                        force_scale=TENSION * CLAMP_LENGTH, what=f"shear buckling at {phi:.2f} deg")
        k = out_of_plane_stiffness(terms + spec.tension, x, free_z)
        w, v = sla.eigh(0.5 * (k + k.T), subset_by_index=[0, 0])
        lowest.append(float(w[0]))
        modes.append(v[:, 0])
        shapes.append(x)
    lowest = np.array(lowest)
    neg = np.flatnonzero(lowest < 0)
    onset, pick = None, len(angles) - 1
    if len(neg):
        i = int(neg[0])
        pick = i
        frac = lowest[i - 1] / (lowest[i - 1] - lowest[i])
        onset = float(angles[i - 1] + (angles[i] - angles[i - 1]) * frac)
    mode = np.zeros(model.n_vertices)
    mode[free_z] = modes[pick] / np.abs(modes[pick]).max()
    rows = np.unique(spec.p2[:, 1])
    mid = np.flatnonzero(spec.p2[:, 1] == rows[len(rows) // 2])
    line = mode[mid[np.argsort(spec.p2[mid, 0])]]
    big = line[np.abs(line) > 0.2 * np.abs(line).max(initial=0.0)]
    wrinkles = int(np.count_nonzero(np.diff(np.sign(big)) != 0) + 1) if len(big) else 0
    return ShearBucklingResult(onset, wrinkles, angles, lowest, shapes[pick], mode)
