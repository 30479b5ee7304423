"""Benchmark of the pattern pipeline: time to import, regularise and mesh the largest real DXF in
../shared/data/real (skipped with a message when absent) and the bundled sample garments.
Prints a table, or JSON with --json.

Usage: python bench/bench_patterns.py [--json] [--spacing 0.01] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from efabric.patterns.dxf import read_dxf
from efabric.patterns.mesh import mesh_piece, mesh_quality
from efabric.patterns.pipeline import bundled_garment_files
from efabric.patterns.regularise import regularise_pattern
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seams import set_belt_points

REPO = Path(__file__).resolve().parents[1]


def largest_real_dxf() -> Path | None:
    """The largest .dxf under ../shared/data/real (or $EFABRIC_SHARED/data/real), or None."""
    env = os.environ.get("EFABRIC_SHARED")
    root = (Path(env) if env else REPO.parent / "shared") / "data" / "real"
    files = [p for p in root.rglob("*") if p.suffix.lower() == ".dxf"] if root.is_dir() else []
    return max(files, key=lambda p: p.stat().st_size) if files else None


def best_of(repeat: int, job):
    """(result, smallest wall time in s) of `repeat` runs of job()."""
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = job()
        best = min(best, time.perf_counter() - t)
    return result, best


def bench_file(label: str, dxf: Path, seam_file: Path | None, spacing: float, repeat: int) -> dict:
    """Timings (s) of import, regularisation and meshing of one file, and the mesh quality."""
    pattern, t_import = best_of(repeat, lambda: read_dxf(dxf))
    seams = []
    if seam_file is not None:
        data = read_seam_file(seam_file)
        seams = data.seams
        for piece, points in data.belt.items():
            pattern = set_belt_points(pattern, piece, points)
    (reg, seams), t_reg = best_of(repeat, lambda: regularise_pattern(pattern, seams, spacing=spacing))
    meshes, t_mesh = best_of(repeat, lambda: [mesh_piece(p, 28.0, edge_length=spacing) for p in reg.pieces])
    quality = [mesh_quality(m, p, 28.0) for m, p in zip(meshes, reg.pieces, strict=True)]
    return {
        "file": label,
        "bytes": dxf.stat().st_size,
        "pieces": len(reg.pieces),
        "triangles": sum(len(m.triangles) for m in meshes),
        "nodes": sum(len(m.vertices) for m in meshes),
        "import_s": t_import,
        "regularise_s": t_reg,
        "mesh_s": t_mesh,
        "min_angle_deg": min(q.min_angle_deg for q in quality if q.min_angle_deg is not None),
        "sharp_corner_triangles": sum(q.sharp_corner_triangles for q in quality),
        "below_bound_triangles": sum(q.below_bound_triangles for q in quality),
        "boundary_preserved": all(q.boundary_preserved for q in quality),
        "max_area_relative_error": max(q.area_relative_error for q in quality),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--spacing", type=float, default=0.01, help="outline spacing and edge length, m")
    parser.add_argument("--repeat", type=int, default=3, help="runs per stage; the best time is kept")
    args = parser.parse_args()
    rows, notes = [], []
    real = largest_real_dxf()
    if real is None:
        notes.append("no ../shared/data/real: the real-file benchmark is skipped")
    else:
        rows.append(bench_file(f"real/{real.parent.name}/{real.name}", real, None, args.spacing, args.repeat))
    for name in ("skirt", "dress"):
        dxf, seam_file = bundled_garment_files(name)
        rows.append(bench_file(f"bundled/{name}", dxf, seam_file, args.spacing, args.repeat))
    if args.json:
        print(json.dumps({"spacing_m": args.spacing, "rows": rows, "notes": notes}, indent=2))
        return
    for note in notes:
        print(note)
    print(f"spacing = edge length = {args.spacing} m, min angle 28 deg, best of {args.repeat}")
    head = (
        f"{'file':44} {'KB':>6} {'pieces':>6} {'triangles':>9} {'import s':>9} {'regul. s':>9} {'mesh s':>7}"
    )
    print(head + f" {'min angle':>9} {'sharp':>5} {'below':>5} {'kept':>5} {'area err':>9}")
    for r in rows:
        print(
            f"{r['file']:44} {r['bytes'] / 1024:6.0f} {r['pieces']:6d} {r['triangles']:9d}"
            f" {r['import_s']:9.3f} {r['regularise_s']:9.3f} {r['mesh_s']:7.3f} {r['min_angle_deg']:9.2f}"
            f" {r['sharp_corner_triangles']:5d} {r['below_bound_triangles']:5d}"
            f" {str(r['boundary_preserved']):>5}"
            f" {r['max_area_relative_error']:9.1e}"
        )


if __name__ == "__main__":
    main()
