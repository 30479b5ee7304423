"""Bending direction law over the Feng et al. 2022 set: ASTM D1388 rig against the heavy elastica.

For every distinct row of dataset.csv (a fabric TOML's [measured.feng] table), the simulated
bending length c of a warp, weft and 45 deg bias strip (lab/bending_length.py, narrow held strip)
is compared with the rig-independent heavy elastica of that direction's own law: linear,
c = (Lambda*/8)^(1/3) (B / w g)^(1/3), Lambda* = 8.0042; with --nonlinear also Feng's
M = k1 k + k2 k^2 (the library's moment curves), by shooting (heavy_elastica_overhang).
Prints the worst and 99th-percentile |error| in c and in B = w c^3 per law and direction, and the
rows the law refuses (MaterialError) or the rig cannot solve.
Run: .venv/bin/python bench/bench_direction_law.py [dataset.csv] [--rows N] [--nonlinear] [--json]
(default dataset: ../shared/data/real/feng2022-clothdrapetester/dataset.csv from the repository).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from efabric.errors import MaterialError, SolverDivergence
from efabric.lab.bending_length import bending_length_test, elastica_load_for_chord, heavy_elastica_overhang
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.library import fabric_from_dict

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real" / \
    "feng2022-clothdrapetester" / "dataset.csv"
COLUMNS = ("density", "linear_warp", "linear_weft", "linear_diag", "nonlinear_warp", "nonlinear_weft",
           "nonlinear_diag")
DIRECTIONS = {"warp": 0.0, "weft": 90.0, "bias": 45.0}
CURVES = {"warp": "moment_warp", "weft": "moment_weft", "bias": "moment_bias"}


def distinct_rows(path: Path) -> list[tuple[int, dict[str, float]]]:
    """(line number, row) of each distinct data row, header = line 1, first occurrence kept."""
    seen: dict[tuple[float, ...], int] = {}
    for line, text in enumerate(path.read_text(encoding="utf-8").splitlines()[1:], start=2):
        if text.strip():
            seen.setdefault(tuple(float(v) for v in text.split(",")), line)
    return [(line, dict(zip(COLUMNS, values, strict=True))) for values, line in seen.items()]


def reference_c(material, direction: str, nonlinear: bool, lam: float) -> float:
    """The heavy elastica's bending length (m) of the direction's own law."""
    w = material.areal_density * STANDARD_GRAVITY
    b = float(material.bending_rigidity(np.radians(DIRECTIONS[direction])))
    linear = (lam / 8.0 * b / w) ** (1.0 / 3.0)
    curve = getattr(material, CURVES[direction]) if nonlinear else None
    if curve is None:
        return linear
    return 0.5 * heavy_elastica_overhang(lambda m: curve.inverse(m), w, 2.0 * linear)


def sweep(rows, nonlinear: bool, lam: float) -> dict:
    """Errors of every row and direction for one law; refused and unsolved rows by line."""
    errors = {d: [] for d in DIRECTIONS}
    refused, unsolved, worst = [], [], {d: (0.0, 0) for d in DIRECTIONS}
    for line, row in rows:
        fabric = fabric_from_dict({"name": f"feng-l{line:03d}", "category": "feng2022", "description": "",
                                   "source": "", "provenance": "", "measured": {"feng": row}},
                                  Path(f"feng-l{line:03d}.toml"))
        try:
            material = fabric.material(nonlinear=nonlinear)
            results = {d: bending_length_test(material, a).bending_length_m for d, a in DIRECTIONS.items()}
        except MaterialError:
            refused.append(line)
            continue
        except SolverDivergence:
            unsolved.append(line)
            continue
        for d, c in results.items():
            err = c / reference_c(material, d, nonlinear, lam) - 1.0
            errors[d].append(err)
            if abs(err) > abs(worst[d][0]):
                worst[d] = (err, line)
    out = {"rows": len(rows), "refused_lines": refused, "unsolved_lines": unsolved, "directions": {}}
    for d, errs in errors.items():
        e = np.abs(np.asarray(errs))
        b = np.abs((1.0 + np.asarray(errs)) ** 3 - 1.0)
        out["directions"][d] = {
            "count": len(errs), "worst_c_percent": 100 * worst[d][0], "worst_line": worst[d][1],
            "p99_c_percent": float(100 * np.percentile(e, 99)) if len(e) else None,
            "worst_B_percent": float(100 * b.max()) if len(b) else None,
            "p99_B_percent": float(100 * np.percentile(b, 99)) if len(b) else None,
            "within_1_percent_c": int(np.sum(e <= 0.01))}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", nargs="?", type=Path, default=DEFAULT_DATA, help="Feng dataset.csv")
    parser.add_argument("--rows", type=int, default=0, help="sample N rows evenly (0: all distinct rows)")
    parser.add_argument("--nonlinear", action="store_true", help="also sweep Feng's M = k1 k + k2 k^2")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    rows = distinct_rows(args.dataset)
    if 0 < args.rows < len(rows):
        rows = [rows[i] for i in np.linspace(0, len(rows) - 1, args.rows).round().astype(int)]
    lam = elastica_load_for_chord()
    t0 = time.perf_counter()
    report = {"distinct_rows": len(distinct_rows(args.dataset)), "lambda_star": lam,
              "linear": sweep(rows, False, lam)}
    if args.nonlinear:
        report["nonlinear"] = sweep(rows, True, lam)
    report["wall_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"{len(rows)} of {report['distinct_rows']} distinct rows, Lambda* = {lam:.5f}, "
          f"{report['wall_s']:.0f} s")
    for law in ("linear", "nonlinear"):
        if law not in report:
            continue
        r = report[law]
        print(f"{law}: refused {len(r['refused_lines'])} {r['refused_lines'][:12]}, "
              f"unsolved {len(r['unsolved_lines'])} {r['unsolved_lines'][:12]}")
        for d, f in r["directions"].items():
            if f["count"]:
                print(f"  {d:5s} n {f['count']:3d}: c worst {f['worst_c_percent']:+.3f} % (line "
                      f"{f['worst_line']}), p99 {f['p99_c_percent']:.3f} %; B worst "
                      f"{f['worst_B_percent']:.3f} %, p99 {f['p99_B_percent']:.3f} %; within 1 % in c: "
                      f"{f['within_1_percent_c']}")


if __name__ == "__main__":
    main()
