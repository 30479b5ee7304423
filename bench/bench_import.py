"""Import of every real pattern file in ../shared/data/real (DXF and GarmentCode JSON): time to
read, piece count, total area, and per piece name, area and grain angle. Prints a table, or JSON
with --json. Files without stated units (JBlockCreator) are read as cm.

Usage: python bench/bench_import.py [--json] [--repeat 3] [--pieces]
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from pathlib import Path

from efabric.patterns.dxf import list_sizes, read_dxf
from efabric.patterns.garmentcode import read_garmentcode

REPO = Path(__file__).resolve().parents[1]
UNITS = {"jblockcreator": "cm"}  # plain R12 files without $INSUNITS


def real_files() -> list[Path]:
    """DXF and pattern JSON files under ../shared/data/real (or $EFABRIC_SHARED/data/real)."""
    env = os.environ.get("EFABRIC_SHARED")
    root = (Path(env) if env else REPO.parent / "shared") / "data" / "real"
    if not root.is_dir():
        return []
    dxf = [p for p in root.rglob("*") if p.suffix.lower() == ".dxf"]
    specs = [p for p in root.glob("garment*/*.json") if "body" not in p.name and "segmentation" not in p.name]
    return sorted(dxf) + sorted(specs)


def read(path: Path):
    """(pattern, seams or None, sizes or None)."""
    if path.suffix.lower() == ".dxf":
        return read_dxf(path, units=UNITS.get(path.parent.name)), None, list_sizes(path)
    pattern, seams = read_garmentcode(path)
    return pattern, seams, None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many reads")
    ap.add_argument("--pieces", action="store_true", help="also list every piece")
    args = ap.parse_args()
    files = real_files()
    if not files:
        print("no ../shared/data/real here: nothing to measure")
        return
    rows = []
    for path in files:
        best = float("inf")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(args.repeat):
                t = time.perf_counter()
                pattern, seams, sizes = read(path)
                best = min(best, time.perf_counter() - t)
        rows.append(
            {
                "file": f"{path.parent.name}/{path.name}",
                "bytes": path.stat().st_size,
                "read_s": best,
                "units": pattern.units,
                "sizes": None if sizes is None else len(sizes),
                "pieces": len(pattern.pieces),
                "seams": None if seams is None else len(seams),
                "total_area_m2": sum(p.area for p in pattern.pieces),
                "piece_list": [
                    {"name": p.name, "area_m2": p.area, "grain_deg": p.grain_deg, "vertices": len(p.outline)}
                    for p in pattern.pieces
                ],
            }
        )
    if args.json:
        print(json.dumps({"files": rows}, indent=1))
        return
    print(
        f"{'file':52s} {'KB':>6s} {'read s':>7s} {'units':>6s} {'sizes':>5s} {'pieces':>6s}"
        f" {'seams':>5s} {'area m2':>8s}"
    )
    for r in rows:
        sizes = "-" if r["sizes"] is None else str(r["sizes"])
        seams = "-" if r["seams"] is None else str(r["seams"])
        print(
            f"{r['file']:52s} {r['bytes'] / 1024:6.0f} {r['read_s']:7.3f} {r['units']:>6s} {sizes:>5s}"
            f" {r['pieces']:6d} {seams:>5s} {r['total_area_m2']:8.4f}"
        )
        if args.pieces:
            for p in r["piece_list"]:
                print(
                    f"    {p['name']:24s} {p['area_m2']:8.4f} m2  grain {p['grain_deg']:6.1f} deg"
                    f"  {p['vertices']} vertices"
                )


if __name__ == "__main__":
    main()
