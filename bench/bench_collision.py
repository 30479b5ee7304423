"""Speed of the collision layer on a garment-sized problem: prints figures, asserts nothing.

Body: the parametric female avatar remeshed to about 20,000 triangles. Cloth: a 100 x 100-vertex
tube (10,000 vertices, 1 m long) wrapped around the body from waist to shin, partly within the contact
band. CPU times (the machine is shared): hash build, BodyCollider begin_step / end_step
(proximity + CCD), SelfCollider broad phase (refitted hierarchy, candidate pairs), begin_step /
repulsion force with Jacobian / end_step (each with its own broad phase, as in a step where the
cloth moves), and the final-state checks.

Usage: python bench/bench_collision.py [--json] [--repeat 3] [--flutter 0.05]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from efabric.avatar.parametric import female, generate_body
from efabric.lab.library import resolve_material
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import count_inside, count_intersecting_triangle_pairs
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes
from efabric.physics.constraints import VertexConstraints
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model

DT = 1.0 / 60.0


def tube(avatar, n=100):
    """A closed-around tube of n x n vertices hugging the torso/legs 2 mm outside the hip ellipse."""
    hip = avatar.sections["hip"]
    p2, tris = rectangle_mesh(1.0, 1.0, n - 1, n - 1)
    theta = 2 * np.pi * p2[:, 0] * (n - 1) / n
    z = hip.z + 0.35 - 1.0 * p2[:, 1]
    a, b = hip.semi_axes + 0.002
    x = np.column_stack([hip.centre[0] + a * np.cos(theta), hip.centre[1] + b * np.sin(theta), z])
    rest = np.column_stack([p2[:, 0] * 2 * np.pi * a, p2[:, 1] * 1.0])
    model = build_cloth_model(rest, tris, resolve_material("cotton-shirting"))
    return model, x


def timed(fn, repeat):
    """Least CPU time of `repeat` calls, s, and the last result."""
    best = np.inf
    for _ in range(repeat):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--flutter", type=float, default=0.05, help="random velocity, m/s (0.2: many crossings)")
    args = ap.parse_args()
    avatar = generate_body(female(), spacing=0.0152)
    model, x = tube(avatar)
    rng = np.random.default_rng(0)
    v = rng.normal(scale=args.flutter, size=x.shape) + [0.0, 0.0, -0.5]  # falling, with some flutter
    x1 = x + DT * v
    col = BodyCollider(avatar.vertices, avatar.faces, thickness=4e-3, friction=0.3)
    selfc = SelfCollider(model, thickness=4e-3)
    # warm up the compiled kernels once
    col.begin_step(x, v, DT, VertexConstraints.free(len(x)))
    col.end_step(x, x1, v, DT)
    selfc.begin_step(x, v, DT, None)
    selfc.evaluate(x, v, 0.0, True)
    selfc.end_step(x, x1, v, DT)
    count_intersecting_triangle_pairs(x, model.triangles)
    figures = {"body_triangles": int(avatar.n_triangles), "cloth_vertices": int(len(x)),
               "cloth_triangles": int(model.n_triangles)}
    lo, hi = triangle_boxes(avatar.vertices, avatar.faces, 6e-3)
    figures["body_hash_build_s"], _ = timed(lambda: SpatialHash(lo, hi), args.repeat)
    figures["body_begin_step_s"], _ = timed(
        lambda: col.begin_step(x, v, DT, VertexConstraints.free(len(x))), args.repeat)
    figures["body_contacts"] = col.stats["contacts"]
    figures["body_end_step_s"], _ = timed(lambda: col.end_step(x, x1, v, DT), args.repeat)
    figures["self_broad_phase_s"], cand = timed(lambda: selfc._broad.sweep(x, x1, 6e-3), args.repeat)
    figures["self_candidates_vt_ee"] = [len(cand.vt_vertex), len(cand.ee_first)]

    def fresh(call):
        selfc._candidates = None  # each call pays for its broad phase
        return call()

    figures["self_begin_step_s"], _ = timed(lambda: fresh(lambda: selfc.begin_step(x, v, DT, None)),
                                            args.repeat)
    figures["self_pairs"] = selfc.stats["pairs"]
    figures["self_force_jacobian_s"], _ = timed(lambda: selfc.evaluate(x, v, 0.0, True), args.repeat)
    before = selfc.stats["impulses"]
    figures["self_end_step_s"], _ = timed(lambda: fresh(lambda: selfc.end_step(x, x1, v, DT)), args.repeat)
    figures["self_ccd_impulses_per_step"] = (selfc.stats["impulses"] - before) // args.repeat
    figures["self_unresolved"] = selfc.stats["unresolved"]
    figures["count_intersecting_s"], pairs = timed(
        lambda: count_intersecting_triangle_pairs(x, model.triangles), args.repeat)
    figures["intersecting_pairs"] = pairs
    figures["count_inside_s"], inside = timed(lambda: count_inside(x, avatar.vertices, avatar.faces), 1)
    figures["inside"] = inside
    if args.json:
        print(json.dumps({k: (round(v, 5) if isinstance(v, float) else v) for k, v in figures.items()}))
    else:
        for k, val in figures.items():
            print(f"{k:24s} {val:.4f}" if isinstance(val, float) else f"{k:24s} {val}")


if __name__ == "__main__":
    main()
