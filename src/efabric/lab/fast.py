"""FAST-3 extension meter: E5, E20, E100 (warp, weft), bias EB5, shear rigidity 123/EB5, formability.

A 50 mm x 100 mm-gauge strip under 5, 20 and 100 gf/cm, in plane (physics-validation.md 3.3).
The fixed jaw holds the strip's end against the pull only, so the strip is free to narrow and
to shear as a uniaxially loaded strip does; the moving end carries the line load as nodal forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.lab import conversions as cv
from efabric.lab.rig import equilibrium
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.loads import PointLoads
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model

GAUGE = 0.10  # m
WIDTH = 0.05  # m
LOADS_GF_CM = (5.0, 20.0, 100.0)


def end_loads(p2: np.ndarray, end: np.ndarray, line_load: float) -> np.ndarray:
    """Consistent nodal forces (k,) N of a uniform line load N/m along the end edge (x fixed)."""
    y = p2[end, 1]
    order = np.argsort(y)
    seg = np.diff(y[order])
    share = np.zeros(len(end))
    share[order[:-1]] += 0.5 * seg
    share[order[1:]] += 0.5 * seg
    return line_load * share


def extension(material: Material, angle_deg: float, line_loads: np.ndarray, *, nx: int = 8, ny: int = 4
              ) -> np.ndarray:
    """Engineering strain (-) of a strip cut at angle_deg from the warp under each line load (N/m)."""
    p2, tris = rectangle_mesh(GAUGE, WIDTH, nx, ny)
    a = np.radians(angle_deg)
    model = build_cloth_model(p2, tris, material, warp=(np.cos(a), np.sin(a)))
    n = model.n_vertices
    fixed_end = np.flatnonzero(p2[:, 0] < 1e-12)
    pulled = np.flatnonzero(p2[:, 0] > GAUGE * (1 - 1e-12))
    c = VertexConstraints.free(n)
    c.slide(np.arange(n), np.tile([0.0, 0.0, 1.0], (n, 1)))  # in plane
    c.slide(fixed_end, np.tile([1.0, 0.0, 0.0], (len(fixed_end), 1)))
    c.fix(fixed_end[:1])  # no rigid sliding across
    x0 = np.column_stack([p2, np.zeros(n)])
    terms = [MembraneForce(model)]
    strains = []
    x = x0
    for t in line_loads:
        f = np.zeros((len(pulled), 3))
        f[:, 0] = end_loads(p2, pulled, t)
        x = equilibrium(model, terms, x, c, loads=[PointLoads(pulled, f)], load_steps=2,
                        force_scale=t * WIDTH, what=f"FAST-3 extension at {t:.3g} N/m, {angle_deg:g} deg")
        strains.append((x[pulled, 0].mean() - GAUGE) / GAUGE)
    return np.array(strains)


@dataclass
class FastResult:
    """FAST-3 figures (extensions in %, shear rigidity N/m, formability mm^2)."""

    E5_warp: float
    E20_warp: float
    E100_warp: float
    E5_weft: float
    E20_weft: float
    E100_weft: float
    EB5: float
    shear_rigidity_N_m: float
    formability_warp_mm2: float
    formability_weft_mm2: float

    def figures(self) -> dict[str, float]:
        return dict(self.__dict__)


def fast_test(material: Material, bending_warp: float | None = None, bending_weft: float | None = None
              ) -> FastResult:
    """FAST-3 on warp, weft and bias strips; formability with FAST-2 rigidities (default: the material's)."""
    t = np.array([cv.gf_per_cm_to_n_per_m(v) for v in LOADS_GF_CM])
    warp = 100 * extension(material, 0.0, t)
    weft = 100 * extension(material, 90.0, t)
    eb5 = 100 * float(extension(material, 45.0, t[:1])[0])
    bw = material.bending_warp if bending_warp is None else bending_warp
    bf = material.bending_weft if bending_weft is None else bending_weft
    return FastResult(*warp, *weft, eb5, cv.fast_shear_rigidity(eb5),
                      cv.fast_formability(bw, warp[1], warp[0]), cv.fast_formability(bf, weft[1], weft[0]))
