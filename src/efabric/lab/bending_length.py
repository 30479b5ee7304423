"""ASTM D1388 option A / FAST-2 cantilever bending length, and the exact heavy-elastica reference.

A 25 mm strip is pushed over a platform edge until its tip reaches the line 41.5 deg below the
horizontal through the edge; overhang O gives the bending length c = O/2 and the flexural
rigidity B = w c^3 (physics-validation.md section 3.1). The rig clamps the strip horizontally at
the edge, hangs the overhang under gravity to static equilibrium and finds O by a secant search.

Everything is per unit width. By default the simulated strip is narrow (cells sixteen times
longer than wide: a wider one resists the anticlastic curvature of a soft-bias strip by stretching)
and held as the direction law assumes (docs/bending.md): its sections kept from
twisting, its clamp holding the middle of the root section only, so that it curves
anticlastically; width_m = 0.025 runs the full strip, clamped in full and free to twist, which
bends nearly cylindrically.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from efabric.errors import SolverDivergence
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.figures import save_figure
from efabric.lab.rig import (
    boundary_edges_on,
    equilibrium,
    figure_axes,
    fixed_constraints,
    lift,
    section_clamp,
    section_hold,
    specimen_forces,
)
from efabric.lab.specimens import strip_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model

ASTM_CHORD_DEG = 41.5
STRIP_WIDTH = 0.025  # m, the standard strip
NARROW_ASPECT = 16  # cell length over cell width of the narrow strip


def _shoot(load: float):
    """Solution of theta' = m, m' = -Lambda (1 - s) cos(theta), theta(0) = 0, m(1) = 0 (dense)."""
    def rhs(s, y):
        theta, m, _, _ = y
        return [m, -load * (1.0 - s) * np.cos(theta), np.cos(theta), np.sin(theta)]

    def shoot(m0):
        return solve_ivp(rhs, (0.0, 1.0), [0.0, m0, 0.0, 0.0], rtol=1e-11, atol=1e-13, dense_output=True)

    m0 = brentq(lambda m0: shoot(m0).y[1, -1], 0.0, load, xtol=1e-14)
    return shoot(m0)


def heavy_elastica(load: float) -> dict[str, float]:
    """Inextensible cantilever under its own weight, Lambda = w L^3 / B, clamped horizontally.

    Shooting on theta' = m, m' = -Lambda (1 - s) cos(theta), theta(0) = 0, m(1) = 0; returns
    chord angle, tip slope (deg) and tip position x/L, y/L (y downwards).
    """
    theta, _, x, y = _shoot(load).y[:, -1]
    return {"chord_deg": float(np.degrees(np.arctan2(y, x))), "tip_slope_deg": float(np.degrees(theta)),
            "x_tip": float(x), "y_tip": float(y)}


def elastica_shape(load: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heavy-elastica centre line x/L, y/L (y downwards) at arc lengths s/L in [0, 1]."""
    _, _, x, y = _shoot(load).sol(np.asarray(s, dtype=float))
    return x, y


def heavy_elastica_overhang(curvature: Callable[[np.ndarray], np.ndarray], weight: float, guess: float,
                            chord_deg: float = ASTM_CHORD_DEG) -> float:
    """Overhang O (m) at which an inextensible strip of weight `weight` (N/m^2) and moment law
    k = curvature(M) (1/m at M N, M >= 0) hangs clamped horizontally with its chord at chord_deg.

    The rig-independent reference for any moment law: shooting on theta' = k(M),
    M' = -w (O - s) cos(theta), theta(0) = 0, M(O) = 0, then a root search on O from `guess`.
    """
    def tip(o: float) -> tuple[float, float]:
        load = weight * o * o  # moments in units of w O^2, arc length in units of O

        def rhs(s, y):
            return [o * float(curvature(load * max(y[1], 0.0))), -(1.0 - s) * np.cos(y[0]),
                    np.cos(y[0]), np.sin(y[0])]

        def shoot(m0: float):
            return solve_ivp(rhs, (0.0, 1.0), [0.0, m0, 0.0, 0.0], method="DOP853", rtol=1e-10,
                             atol=1e-12).y[:, -1]

        m0 = brentq(lambda m0: shoot(m0)[1], 0.0, 0.5, xtol=1e-12)
        _, _, x, y = shoot(m0)
        return x, y

    def gap(log_o: float) -> float:
        x, y = tip(float(np.exp(log_o)))
        return float(np.degrees(np.arctan2(y, x))) - chord_deg

    lo, hi = np.log(guess) - 0.5, np.log(guess) + 0.5
    while gap(lo) > 0:
        lo -= 0.5
    while gap(hi) < 0:
        hi += 0.5
    return float(np.exp(brentq(gap, lo, hi, xtol=1e-9)))


def elastica_load_for_chord(chord_deg: float = ASTM_CHORD_DEG) -> float:
    """Lambda = w L^3 / B at which the heavy elastica's chord makes chord_deg (8.0042 at 41.5)."""
    return brentq(lambda lam: heavy_elastica(lam)["chord_deg"] - chord_deg, 0.5, 20.0, xtol=1e-10)


@dataclass
class BendingLengthResult:
    """Figures of one ASTM D1388 strip (SI) and the final hanging shape."""

    angle_deg: float
    overhang_m: float
    bending_length_m: float
    flexural_rigidity_N_m: float
    chord_deg: float
    solves: int
    positions: np.ndarray = field(repr=False)

    def figures(self) -> dict[str, float]:
        return {"angle_deg": self.angle_deg, "overhang_m": self.overhang_m,
                "bending_length_m": self.bending_length_m,
                "flexural_rigidity_N_m": self.flexural_rigidity_N_m, "chord_deg": self.chord_deg,
                "solves": self.solves}

    def plot(self, path: str) -> None:
        """Side view of the hanging strip with the 41.5 deg line."""
        fig, ax = figure_axes((5, 4))
        x = self.positions
        ax.plot(x[:, 0] * 100, x[:, 2] * 100, ".", ms=2, label="strip (simulated)")
        o = self.overhang_m * 100
        t = np.radians(ASTM_CHORD_DEG)
        ax.plot([0, o * np.cos(t)], [0, -o * np.sin(t)], "r--", label="41.5 deg line")
        ax.plot([-5, 0], [0, 0], "k-", lw=3, label="platform")
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("z (cm)")
        ax.set_title(f"ASTM D1388: c = {self.bending_length_m * 100:.3f} cm at {self.angle_deg:g} deg")
        ax.legend(fontsize=7)
        save_figure(fig, path)


def _hang(material: Material, p2: np.ndarray, tris: np.ndarray, angle_deg: float, load_guess: float,
          narrow: bool) -> tuple[float, np.ndarray]:
    """Chord angle (deg) and shape of the strip p2 (x from 0 to the overhang) hanging from a clamp;
    a narrow strip is held (rig.section_hold, rig.section_clamp), a wide one clamped in full.

    Newton starts from the heavy elastica of load_guess = w O^3 / B bent onto the strip
    without stretching (a flat start stalls: its tangent has no membrane-bending coupling).
    """
    from efabric.physics.forces.loads import Gravity

    overhang = float(p2[:, 0].max())
    a = np.radians(angle_deg)
    model = build_cloth_model(p2, tris, material, warp=(np.cos(a), np.sin(a)))
    x0 = lift(p2)
    root = np.flatnonzero(p2[:, 0] < 1e-9 * overhang)
    tip = np.flatnonzero(p2[:, 0] > overhang * (1 - 1e-9))
    terms = specimen_forces(model, boundary_edges_on(model, root), x0)
    clamp = fixed_constraints(len(x0), root)
    if narrow:
        terms.append(section_hold(model, p2))
        clamp = section_clamp(len(x0), [root], p2)
    gx, gy = elastica_shape(load_guess, p2[:, 0] / overhang)
    guess = np.column_stack([gx * overhang, p2[:, 1], -gy * overhang])
    weight = STANDARD_GRAVITY * model.mass.sum()
    x = equilibrium(model, terms, guess, clamp,
                    loads=[Gravity(model, (0.0, 0.0, -STANDARD_GRAVITY))], force_scale=weight,
                    what=f"bending length, overhang {overhang:.4f} m")
    t = x[tip].mean(axis=0)
    return float(np.degrees(np.arctan2(-t[2], t[0]))), x


def bending_length_test(material: Material, angle_deg: float = 0.0, *, nx: int = 20, ny: int = 2,
                        width_m: float | None = None, rotation_deg: float = 0.0,
                        chord_deg: float = ASTM_CHORD_DEG, tol_deg: float = 0.005, max_solves: int = 12
                        ) -> BendingLengthResult:
    """Simulated ASTM D1388 on a strip cut at angle_deg from the warp (nx x ny cells on the overhang).

    The overhang is found by a secant search in log O on the chord angle; the first guess is
    twice the material's nominal bending length in that direction. rotation_deg rotates the
    mesh lattice inside the strip (a mesh-orientation check; needs width_m).
    """
    w = material.areal_density * STANDARD_GRAVITY
    b = float(material.bending_rigidity(np.radians(angle_deg)))
    logs, chords = [], []
    log_o = np.log(2.0 * np.cbrt(b / w))
    # One mesh for the whole search, stretched along x to each overhang: chord(O) stays smooth.
    o_ref = float(np.exp(log_o))
    p_ref, tris = strip_mesh(o_ref, width_m or o_ref / nx / NARROW_ASPECT * ny, nx, ny, rotation_deg)
    for solve in range(1, max_solves + 1):
        o = float(np.exp(log_o))
        chord, x = _hang(material, p_ref * [o / o_ref, 1.0], tris, angle_deg, min(w * o**3 / b, 20.0),
                         width_m is None)
        logs.append(log_o)
        chords.append(chord)
        if abs(chord - chord_deg) < tol_deg:
            c = 0.5 * o
            return BendingLengthResult(angle_deg, o, c, w * c**3, chord, solve, x)
        if len(logs) == 1:
            # Small deflection: chord ~ O^3, so a 1/3-power step is a good second point.
            log_o = log_o + np.log(chord_deg / max(chord, 1e-3)) / 3.0 * 0.9
        else:
            slope = (chords[-1] - chords[-2]) / (logs[-1] - logs[-2])
            log_o = logs[-1] + (chord_deg - chords[-1]) / slope
    raise SolverDivergence(f"bending length: chord did not reach {chord_deg} deg in {max_solves} solves")
