"""Mesh dependence of the bending element: a clamped plate under a uniform load, and rolled cylinders.

Plate: L = 1 m, width 0.25 m, clamped at x = 0, other edges free, isotropic B, no bending
Poisson ratio, uniform load q; the exact tip deflection is the beam's q L^4 / (8 B). Linear
solve on the bending stiffness at the flat state. Cylinders: the interior triangles' stored
energy over the plate energy of the rolled cylinder's curvature, at bending angles 0..90 deg.
Run: .venv/bin/python bench/bench_bending.py [--json]
"""

from __future__ import annotations

import json
import sys

import numpy as np
import scipy.sparse.linalg as spla
import triangle

from efabric.lab.specimens import strip_mesh
from efabric.physics.forces.bending import BendingForce, mirror_points, plate_law
from efabric.physics.grid import rectangle_mesh, roll_onto_cylinder
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model

MATERIAL = Material(name="iso", areal_density=0.2, thickness=5e-4, stretch_warp=1000.0, stretch_weft=1000.0,
                    shear=50.0, poisson_warp_weft=0.3, bending_warp=1.0, bending_weft=1.0, bending_bias=1.0)


def mesh(kind: str, length: float, width: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    ny = max(1, int(round(n * width / length)))
    if kind in ("right", "alternating"):
        return rectangle_mesh(length, width, n, ny, kind)
    if kind.startswith("rotated"):
        return strip_mesh(length, width, n, ny, float(kind.split("-")[1]))
    h = length / n
    box = np.array([[0, 0], [length, 0], [length, width], [0, width]], float)
    out = triangle.triangulate({"vertices": box, "segments": [[0, 1], [1, 2], [2, 3], [3, 0]]},
                               f"pq30a{0.5 * h * h:.10f}Q")
    return out["vertices"], out["triangles"]


def plate_tip_ratio(p: np.ndarray, t: np.ndarray) -> float:
    model = build_cloth_model(p, t, MATERIAL)
    x = np.column_stack([p, np.zeros(len(p))])
    clamp = np.flatnonzero(p[:, 0] < 1e-12)
    clamp = clamp[np.argsort(p[clamp, 1])]
    edges = np.column_stack([clamp[:-1], clamp[1:]])
    force = BendingForce(model, clamped_edges=edges, clamp_points=mirror_points(model, edges, x))
    k = -force.evaluate(x, x, 0.0, jacobian=True).dfdx.tocsr()
    free = np.setdiff1d(np.arange(len(p)), clamp)
    dz = 3 * free + 2
    load = np.bincount(t.ravel(), weights=np.repeat(model.rest_areas() / 3.0, 3), minlength=len(p))
    u = spla.spsolve(k[dz][:, dz].tocsc(), load[free])
    tip = np.isclose(p[free, 0], p[:, 0].max())
    return float(u[tip].mean() / (p[:, 0].max() ** 4 / 8.0))


def cylinder_ratio(p: np.ndarray, t: np.ndarray, angle: float, radius: float = 2.0) -> float:
    model = build_cloth_model(p, t, MATERIAL)
    force = BendingForce(model)
    x = roll_onto_cylinder(p - p.mean(axis=0), radius, angle)
    d = np.array([np.cos(angle), np.sin(angle)])
    kappa = force.curvatures(x)
    inner = np.all(force.tri_hinges >= 0, axis=1)
    law = plate_law(MATERIAL)
    area = model.rest_areas()[inner]
    exact = law.evaluate((np.array([d[0] ** 2, d[1] ** 2, d[0] * d[1]]) / radius)[None])[0][0]
    return float(np.sum(area * law.evaluate(kappa[inner])[0]) / (exact * area.sum()))


def main() -> None:
    kinds = ["right", "alternating", "rotated-15", "rotated-30", "rotated-45", "delaunay"]
    rows = []
    for kind in kinds:
        row = {"mesh": kind}
        for n in (8, 16, 32):
            row[f"plate_tip_ratio_n{n}"] = plate_tip_ratio(*mesh(kind, 1.0, 0.25, n))
        p, t = mesh(kind, 1.0, 1.0, 20)
        for deg in (0, 22.5, 45, 90):
            row[f"cylinder_energy_ratio_{deg}deg"] = cylinder_ratio(p, t, np.radians(deg))
        rows.append(row)
    if "--json" in sys.argv:
        print(json.dumps(rows, indent=1))
        return
    print(f"{'mesh':12s} {'plate tip / beam, n = 8 / 16 / 32':>36s}   cylinder energy ratio 0/22.5/45/90 deg")
    for r in rows:
        plate = " / ".join(f"{r[f'plate_tip_ratio_n{n}']:.4f}" for n in (8, 16, 32))
        cyl = " / ".join(f"{r[f'cylinder_energy_ratio_{d}deg']:.4f}" for d in (0, 22.5, 45, 90))
        print(f"{r['mesh']:12s} {plate:>36s}   {cyl:>40s}")


if __name__ == "__main__":
    main()
