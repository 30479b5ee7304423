"""The main job of `make demo`: bundled sample garment through the pipeline into out/."""

from __future__ import annotations

import json
import time
from pathlib import Path

from efabric.avatar.loading import load_avatar
from efabric.avatar.parametric import default_avatar
from efabric.garment.garmentcode import garmentcode_garment
from efabric.garment.job import PreparedGarment, check_scene, run_dressing
from efabric.garment.scene import Scene
from efabric.io.outputs import atomic_file
from efabric.patterns.mesh import mesh_quality
from efabric.patterns.pipeline import prepare_garment
from efabric.patterns.plot import save_pattern_png
from efabric.patterns.seams import check_seams, range_length


def pattern_summary(name: str, pattern, seams, meshes, min_angle: float = 28.0) -> dict:
    """Figures of a prepared garment: per piece outline and mesh quality, per seam counts and lengths."""
    pieces = []
    for p in pattern.pieces:
        q = mesh_quality(meshes[p.name], p, min_angle)
        pieces.append(
            {
                "name": p.name,
                "area_m2": p.area,
                "outline_vertices": len(p.outline),
                "nodes": len(meshes[p.name].vertices),
                "triangles": len(meshes[p.name].triangles),
                "min_angle_deg": q.min_angle_deg,
                "sharp_corner_triangles": q.sharp_corner_triangles,
                "below_bound_triangles": q.below_bound_triangles,
                "boundary_preserved": q.boundary_preserved,
                "area_relative_error": q.area_relative_error,
                "belt_points": len(p.belt_points),
            }
        )
    seam_rows = [
        {
            "name": s.name,
            "vertices": len(s.a.indices(len(pattern.piece(s.a.piece).outline))),
            "length_a_m": range_length(pattern.piece(s.a.piece), s.a),
            "length_b_m": range_length(pattern.piece(s.b.piece), s.b),
        }
        for s in seams
    ]
    problems = [f"{p.seam}: {p.kind}: {p.message}" for p in check_seams(pattern, seams)]
    return {"garment": name, "pieces": pieces, "seams": seam_rows, "seam_problems": problems}


def demo_scene(garment: str, duration: float = 18.0) -> Scene:
    """The demo's scene: the bundled garment at 6 cm spacing (about the paper's 403-vertex skirt)
    on the default female avatar, cotton shirting; one (linearised) Newton iteration per step of
    1/30 s, 1/15 s once the seams are closed (docs/dressing.md has the measurements)."""
    scene = Scene()
    scene.garment.bundled = garment
    scene.garment.spacing = 0.06
    scene.simulation.duration = duration
    scene.simulation.time_step = 1 / 30
    scene.simulation.newton_iterations = 1
    scene.simulation.drape_time_step = 1 / 15
    return scene


def run_demo(garment: str, out: str, duration: float = 18.0, progress=None) -> dict:
    """Prepare the bundled `garment` (import, regularise, seams, mesh), dress it on the default
    avatar, and write out/pattern.png, out/<garment>.trj, out/<garment>.png and out/summary.json."""
    start = time.perf_counter()
    scene = demo_scene(garment, duration)
    check_scene(scene)  # settings, steps and frames, materials: refused before out/ or pattern.png exist
    pattern, seams, meshes = prepare_garment(garment, spacing=scene.garment.spacing)
    seconds = time.perf_counter() - start
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    patterns = pattern_summary(garment, pattern, seams, meshes)
    patterns["prepare_seconds"] = seconds
    title = f"{garment}: {sum(len(m.triangles) for m in meshes.values())} triangles, {len(seams)} seams"
    save_pattern_png(folder / "pattern.png", pattern, meshes, seams, title=title)
    summary = run_dressing(PreparedGarment(pattern, seams, meshes), default_avatar("female"), scene,
                           folder, progress=progress, label=garment)
    summary["pattern"] = patterns
    with atomic_file(folder / "summary.json", "w") as fh:
        fh.write(json.dumps(summary, indent=2) + "\n")
    return summary


def run_garmentcode_demo(
    spec: str | Path, body: str | Path, out: str, duration: float = 5.0, spacing: float = 0.06,
    lift: float = 0.1, wrap: float | None = 0.02, material: str = "jersey-knit", progress=None,
) -> dict:
    """A GarmentCode specification dressed on a GarmentCode body (metres, y up) in the demo's
    scene: panels by their own transforms, `lift` m higher and wrapped around the body at `wrap`
    m; writes out/<spec>.trj, out/<spec>.png and out/summary.json (docs/dressing.md)."""
    scene = demo_scene("dress", duration)
    scene.garment.spacing = spacing
    scene.materials.default = material
    check_scene(scene)  # before the pattern and body are read and before out/ exists
    garment, placements = garmentcode_garment(spec, spacing=spacing, lift=lift, wrap=wrap)
    avatar = load_avatar(body, units="m", up="y", recentre=False)
    label = Path(spec).stem.removesuffix("_specification")
    return run_dressing(garment, avatar, scene, Path(out), placements=placements, progress=progress,
                        label=label)
