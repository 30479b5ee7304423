"""Dressing benchmark: the bundled garments on the default avatar, end to end (issue 4's targets).

Per garment: vertices, triangles, avatar triangles, simulated and wall seconds, wall seconds per
simulated second, the largest seam gap, cloth vertices inside the body, intersecting cloth
triangle pairs, the crossings with the body and of the cloth frame by frame over those of the
last 60 frames written after the last merge (cloth edges through body triangles plus body edges
through cloth triangles; cloth edges through cloth triangles: the frames with any, the most in
one, and the frames with any after the first without), and where the time went:
collisions (body and self, begin and end of step), forces with their Jacobians, the solver's own
work (assembly, factorisations, linear solves: the step's time less forces and collisions) and
seams (merging, rebuilding the model). The process's CPU time is printed beside the wall time,
as the machine may be shared.

Run: .venv/bin/python bench/bench_dressing.py [--garment skirt --garment dress] [--spacing 0.06]
     [--duration 18] [--json]
     .venv/bin/python bench/bench_dressing.py --example all [--spacing 0.03] [--duration 12]
     (the example scenes of examples/, issue 13's real patterns: as shipped, or finer / longer;
     their data from ../shared or $EFABRIC_SHARED)
     .venv/bin/python bench/bench_dressing.py --large   (a ~10,000-vertex dress on a ~20,000-
     triangle avatar, a short run: wall time per simulated second)
     --no-crossing-guard: the same runs without the crossing guard, for the ratio
     --cpu-split: the phases in CPU seconds too (cProfile with a CPU clock, about 15 % slower):
     the wall-clock split is two to five times too large on a loaded machine.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path

from efabric.avatar.parametric import default_avatar, female, generate_body
from efabric.demo import demo_scene
from efabric.garment.job import PreparedGarment, run_dressing, scene_avatar, scene_garment
from efabric.io.trj import TrajectoryReader
from efabric.patterns.pipeline import prepare_garment
from efabric.physics.collision.checks import crossing_counts

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from scenes import EXAMPLES, example_name, load_example, scene_files  # noqa: E402

LARGE_SPACING = 0.0128  # the dress at this spacing has about 10,000 vertices
LARGE_BODY_SPACING = 0.0152  # the parametric female at about 20,000 triangles (bench_collision)
LAST_FRAMES = 60


def crossings_per_frame(trj: Path, avatar, last: int = LAST_FRAMES) -> tuple[list[int], list[int]]:
    """Crossings of the body (cloth edges through body triangles plus body edges through cloth
    triangles) and of the cloth (its edges through its triangles) in each of the last `last`
    frames of a dressing's trajectory written after its last merge, on the seamed surface."""
    reader = TrajectoryReader(trj)
    topo = reader.topology
    frames = [reader[k].astype(float) for k in range(max(0, len(reader) - last), len(reader))]
    tris = topo.seamed_triangles()
    counts = [crossing_counts(x, tris, avatar.vertices, avatar.faces, inside=False)
              for x in frames if topo.shows_seamed(x)]
    return ([c["cloth_edges_crossing_body"] + c["body_edges_crossing_cloth"] for c in counts],
            [c["cloth_edges_crossing_cloth"] for c in counts])


def crossed_after_clean(body_frames: list[int], cloth_frames: list[int]) -> int:
    """Frames with a crossing after the first frame without any."""
    crossed = [b + c > 0 for b, c in zip(body_frames, cloth_frames, strict=True)]
    first = crossed.index(False) if False in crossed else len(crossed)
    return sum(crossed[first:])


def cpu_split(stats: pstats.Stats) -> dict:
    """CPU seconds of the dressing's phases from a profile: collisions (body and self, begin and
    end of step), forces with Jacobians, the rest of the solver, and seams with the tangle checks."""
    def cumulative(path: str, name: str) -> float:
        return sum(v[3] for k, v in stats.stats.items() if k[0].endswith(path) and k[2] == name)

    collisions = (cumulative("collision/combined.py", "begin_step")
                  + cumulative("collision/combined.py", "end_step"))
    forces = cumulative("forces/base.py", "sum_forces")
    step = cumulative("solvers/implicit.py", "step")
    simulate = cumulative("garment/dressing.py", "simulate")
    return {"simulation": round(simulate, 2), "collisions": round(collisions, 2),
            "forces_and_jacobians": round(forces, 2),
            "solver_assembly_and_linear_solves": round(step - forces - collisions, 2),
            "seams": round(simulate - step, 2)}


def bench(garment: str, spacing: float, duration: float, newton: int, drape_dt: float | None,
          avatar=None, dt: float | None = None, solver: str = "direct", profile: bool = False,
          guard: bool = True) -> dict:
    scene = demo_scene(garment, duration)
    scene.simulation.linear_solver = solver
    scene.garment.spacing = spacing
    scene.simulation.time_step = dt or scene.simulation.time_step
    scene.simulation.newton_iterations = newton
    scene.simulation.drape_time_step = drape_dt
    pattern, seams, meshes = prepare_garment(garment, spacing=spacing)
    return run_row(garment, scene, PreparedGarment(pattern, seams, meshes),
                   avatar or default_avatar("female"), profile, guard=guard)


def bench_example(path: Path, shared: Path, spacing: float | None, duration: float | None,
                  profile: bool = False, pictures: Path | None = None, guard: bool = True) -> dict:
    """An example scene (examples/NAME/scene*.toml) as shipped, or finer / longer; its front and
    side picture copied into `pictures` as NAME.png (NAME_VARIANT.png)."""
    scene = load_example(path, shared)
    scene.garment.spacing = spacing or scene.garment.spacing
    scene.simulation.duration = duration or scene.simulation.duration
    base = path.parent
    return run_row(example_name(path), scene, scene_garment(scene, base), scene_avatar(scene, base), profile,
                   base, pictures, guard)


def run_row(label: str, scene, garment: PreparedGarment, avatar, profile: bool = False,
            base: Path | None = None, pictures: Path | None = None, guard: bool = True) -> dict:
    """Dress `garment` on `avatar` by `scene` in a temporary folder: the bench's figures (the
    picture kept in `pictures`)."""
    scene.collision.crossing_guard = guard
    spacing = scene.garment.spacing
    profiler = cProfile.Profile(time.process_time) if profile else None
    cpu = time.process_time()
    with tempfile.TemporaryDirectory() as out:
        if profiler:
            profiler.enable()
        name = label.replace("/", "_")
        s = run_dressing(garment, avatar, scene, Path(out), label=name, base=base)
        if profiler:
            profiler.disable()
        if pictures is not None:
            pictures.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(Path(out) / f"{name}.png", pictures / f"{name}.png")
        cpu = time.process_time() - cpu
        body_frames, cloth_frames = crossings_per_frame(Path(out) / f"{name}.trj", avatar)
    split = s["time_split_s"]
    forces, collisions = split.get("forces", 0.0), split.get("collisions", 0.0)
    return {
        "garment": label,
        "spacing_m": spacing,
        "vertices": s["vertices"],
        "triangles": s["triangles"],
        "avatar_triangles": s["avatar_triangles"],
        "simulated_s": round(s["simulated_seconds"], 3),
        "wall_s": s["wall_seconds"],
        "wall_per_simulated_s": round(s["wall_seconds"] / s["simulated_seconds"], 3),
        "cpu_s": round(cpu, 2),  # the process's CPU time: less inflated than wall time on a shared machine
        "steps": s["steps"],
        "newton_iterations": s["newton_iterations"],
        "largest_seam_gap_m": s["largest_seam_gap_m"],
        "inside_body": s["cloth_vertices_inside_body"],
        "intersecting_pairs": s["intersecting_cloth_triangle_pairs"],
        "cloth_edges_crossing_body": s["cloth_edges_crossing_body"],
        "body_edges_crossing_cloth": s["body_edges_crossing_cloth"],
        "cloth_edges_crossing_cloth": s["cloth_edges_crossing_cloth"],
        "frames_checked": len(body_frames),  # of the last 60, those after the last merge
        # the guard's promise: a frame with a crossing after one without (a merge's are exempt)
        "frames_crossed_after_a_clean_one": crossed_after_clean(body_frames, cloth_frames),
        f"frames_with_body_crossings_of_last_{LAST_FRAMES}": sum(c > 0 for c in body_frames),
        "most_body_crossings_in_a_frame": max(body_frames, default=0),
        f"frames_with_cloth_crossings_of_last_{LAST_FRAMES}": sum(c > 0 for c in cloth_frames),
        "most_cloth_crossings_in_a_frame": max(cloth_frames, default=0),
        "failed_checks": s["failed_checks"],
        "time_s": {
            "collisions": round(collisions, 2),
            "forces_and_jacobians": round(forces, 2),
            "solver_assembly_and_linear_solves": round(split.get("step", 0.0) - forces - collisions, 2),
            "seams": round(split.get("seams", 0.0), 2),
        },
        **({"cpu_time_s": cpu_split(pstats.Stats(profiler))} if profiler else {}),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--garment", action="append", choices=["skirt", "dress"])
    ap.add_argument("--example", action="append", metavar="NAME",
                    help="an example scene (examples/NAME/scene.toml; NAME/VARIANT for scene_VARIANT.toml; "
                    "'all'), at its own spacing and duration unless given")
    ap.add_argument("--pictures", type=Path, default=None,
                    help="with --example: keep each run's picture here")
    ap.add_argument("--spacing", type=float, default=None, help="pattern spacing, m (bundled garments: 0.06)")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (bundled garments: 18)")
    ap.add_argument("--newton", type=int, default=1, help="Newton iterations per step at most")
    ap.add_argument("--dt", type=float, default=1 / 30, help="time step while seams close, s")
    ap.add_argument("--drape-dt", type=float, default=1 / 15, help="time step once the seams are closed, s")
    ap.add_argument("--solver", choices=["direct", "cg"], default="direct", help="linear solver")
    ap.add_argument("--large", action="store_true", help="the ~10k-vertex dress on a ~20k-triangle avatar")
    ap.add_argument("--cpu-split", action="store_true", help="the phases in CPU seconds too (cProfile)")
    ap.add_argument("--no-crossing-guard", action="store_true",
                    help="[collision] crossing_guard = false: the runs without the guard, for the ratio")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    settings = dict(duration=args.duration or 18.0, newton=args.newton, drape_dt=args.drape_dt, dt=args.dt,
                    solver=args.solver, profile=args.cpu_split, guard=not args.no_crossing_guard)
    if args.example:
        shared = Path(os.environ.get("EFABRIC_SHARED", EXAMPLES.parents[1] / "shared"))
        paths = {example_name(p): p for p in scene_files()}
        names = list(paths) if "all" in args.example else args.example
        unknown = [n for n in names if n not in paths]
        if unknown:
            ap.error(f"no example {unknown[0]!r} (examples: {', '.join(paths)})")
        rows = [bench_example(paths[n], shared, args.spacing, args.duration, args.cpu_split, args.pictures,
                              not args.no_crossing_guard) for n in names]
    elif args.large:
        body = generate_body(female(), spacing=LARGE_BODY_SPACING)
        rows = [bench("dress", LARGE_SPACING, avatar=body, **settings)]
    else:
        rows = [bench(g, args.spacing or 0.06, **settings) for g in args.garment or ["skirt", "dress"]]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    width = max(8, *(len(r["garment"]) for r in rows))
    print(f"{'garment':{width}} {'verts':>6} {'tris':>6} {'avatar':>7} {'sim s':>6} {'wall s':>7} "
          f"{'wall/sim':>8} {'cpu s':>6} {'gap mm':>7} {'inside':>6} {'isect':>6} "
          f"{'crossings c>b/b>c/c>c':>21} {'frames body/cloth/after':>20}  "
          "collisions / forces / solver / seams (s)")
    for r in rows:
        t = r["time_s"]
        print(f"{r['garment']:{width}} {r['vertices']:6d} {r['triangles']:6d} {r['avatar_triangles']:7d} "
              f"{r['simulated_s']:6.1f} {r['wall_s']:7.1f} {r['wall_per_simulated_s']:8.2f} "
              f"{r['cpu_s']:6.1f} "
              f"{1e3 * r['largest_seam_gap_m']:7.2f} {r['inside_body']:6d} {r['intersecting_pairs']:6d} "
              f"{r['cloth_edges_crossing_body']:>7d}/{r['body_edges_crossing_cloth']}/"
              f"{r['cloth_edges_crossing_cloth']:<5d} "
              f"{r[f'frames_with_body_crossings_of_last_{LAST_FRAMES}']:>4d} "
              f"({r['most_body_crossings_in_a_frame']:>3d})"
              f"/{r[f'frames_with_cloth_crossings_of_last_{LAST_FRAMES}']:>2d} "
              f"({r['most_cloth_crossings_in_a_frame']:>3d}) {r['frames_crossed_after_a_clean_one']:>2d}  "
              f"{t['collisions']} / {t['forces_and_jacobians']} / "
              f"{t['solver_assembly_and_linear_solves']} / {t['seams']}")
        if "cpu_time_s" in r:
            c = r["cpu_time_s"]
            print(f"{'':{width}} CPU s of the simulation {c['simulation']}: {c['collisions']} / "
                  f"{c['forces_and_jacobians']} / {c['solver_assembly_and_linear_solves']} / {c['seams']}")


if __name__ == "__main__":
    main()
