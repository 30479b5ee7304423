"""Contact quality with the implicit solver at dt = 1/60 s: prints figures, asserts nothing.

Scenarios: a sheet dropped on a box and on a sphere (1 s), a sphere driven up into a resting
sheet at 1.5 m/s (2.5 cm, 6 thicknesses per step; with self-collision), two stacked sheets
dropped on a box (self-collision). Figures: smallest signed distance to the body over the run
(m; the thickness is 4 mm), points ever inside (ray parity), largest speed of the contact region
at the end (m/s), most intersecting cloth triangle pairs at any step, wall time.

Usage: python bench/bench_contact.py [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import trimesh

from efabric.lab.library import resolve_material
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import count_inside, count_intersecting_triangle_pairs
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity, MassDamping
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers.implicit import BackwardEuler

DT = 1.0 / 60.0
THICK = 4e-3


def sheets(size, cells, heights):
    p2, tris = rectangle_mesh(size, size, cells, cells)
    p2 = p2 - size / 2
    k = len(p2)
    model = build_cloth_model(np.concatenate([p2] * len(heights)),
                              np.concatenate([tris + i * k for i in range(len(heights))]),
                              resolve_material("cotton-shirting"))
    x = np.concatenate([np.column_stack([p2, np.full(k, z)]) for z in heights])
    return model, x


def run(model, x, body, steps, self_collision=False, motion=None):
    col = BodyCollider(*body, thickness=THICK, friction=0.5)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model),
              MassDamping(model, 1.0)]
    handler = col
    if self_collision:
        sc = SelfCollider(model, thickness=THICK)
        forces.append(sc)
        handler = CollisionSet([sc, col])  # the body last: it has the final word on positions
    solver = BackwardEuler(model, forces, max_newton=30)
    state = model.state(x)
    worst, inside, crossing = np.inf, 0, 0
    t0 = time.perf_counter()
    for k in range(steps):
        if motion is not None:
            col.move_to(motion(k + 1))
        state = solver.advance(state, DT, None, handler)
        d, _ = col.signed_distance(state.x)
        worst = min(worst, float(d.min()))
        inside = max(inside, count_inside(state.x, col.vertices, col.tris))
        crossing = max(crossing, count_intersecting_triangle_pairs(state.x, model.triangles))
    d, _ = col.signed_distance(state.x)
    touching = d < 1.5 * THICK
    speed = np.linalg.norm(state.v, axis=1)
    return {"min_distance_m": worst, "ever_inside": inside, "intersecting_pairs": crossing,
            "contact_speed_end_mps": float(speed[touching].max()) if touching.any() else 0.0,
            "steps": steps, "wall_s": time.perf_counter() - t0, "ccd_hits": col.stats["ccd_hits"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.2))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.15)
    small = trimesh.creation.icosphere(subdivisions=2, radius=0.08)
    figures = {
        "sheet_on_box": run(*sheets(0.4, 8, [0.13]), (box.vertices, box.faces), 60),
        "sheet_on_sphere": run(*sheets(0.3, 10, [0.16]), (ball.vertices, ball.faces), 60),
        "sphere_through_sheet": run(*sheets(0.4, 10, [0.0]),
                                    (small.vertices - [0, 0, 0.2], small.faces), 8,
                                    self_collision=True,
                                    motion=lambda k: small.vertices - [0, 0, 0.2 - 1.5 * DT * k]),
        "stacked_sheets_on_box": run(*sheets(0.2, 8, [0.12, 0.15]), (box.vertices, box.faces), 60,
                                     self_collision=True),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for name, f in figures.items():
            cells = (f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in f.items())
            print(name, " ".join(cells))


if __name__ == "__main__":
    main()
