"""`efabric lab report`: every rig on one fabric, a Markdown report with plots and a comparison table.

Simulated values are set beside the fabric's measured ones (its [measured] tables, in their
units) or, where a quantity was not measured, beside the value the simulation was given.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from efabric.files import atomic_folder
from efabric.lab import conversions as cv
from efabric.lab.library import Fabric

RIG_RUNS = 10  # rig runs of one report (bending length x3, pure bending x2, shear, FAST, buckling x2, Cusick)
Progress = Callable[[str, int, int], None]  # (rig about to run, runs done, RIG_RUNS)


def _timer(runtimes: dict[str, float], progress: Progress | None):
    """`timed(name, run)`: run(), its wall time in runtimes[name], progress told before each run."""

    def timed(name: str, run: Callable):
        if progress is not None:
            progress(name, len(runtimes), RIG_RUNS)
        t0 = time.perf_counter()
        out = run()
        runtimes[name] = time.perf_counter() - t0
        return out

    return timed


def _row(quantity: str, simulated: float, reference: float | None, unit: str, basis: str) -> dict:
    diff = None if reference in (None, 0) else simulated / reference - 1.0
    return {"quantity": quantity, "simulated": simulated, "reference": reference, "unit": unit,
            "basis": basis, "relative_difference": diff}


def run_rigs(fabric: Fabric, folder: Path, cusick_h: float | None = None, progress: Progress | None = None
             ) -> tuple[list[dict], dict[str, float], list[str]]:
    """Run every rig, write their plots into folder; return table rows, runtimes (s) and plot names;
    `progress(rig, done, total)` is called before each rig runs."""
    from efabric.lab.bending_length import bending_length_test
    from efabric.lab.buckling import compression_buckling, shear_buckling
    from efabric.lab.cusick import cusick_test
    from efabric.lab.fast import fast_test
    from efabric.lab.pure_bending import pure_bending_test
    from efabric.lab.shear import TENSION, shear_test

    m = fabric.material()
    fast_m, kes_m = fabric.measured.get("fast", {}), fabric.measured.get("kes", {})
    rows: list[dict] = []
    runtimes: dict[str, float] = {}
    timed = _timer(runtimes, progress)
    plots: list[str] = []
    for d, angle in (("warp", 0.0), ("weft", 90.0), ("bias", 45.0)):
        r = timed(f"bending-length {d}", lambda a=angle: bending_length_test(m, a))
        measured = fast_m.get(f"c_{d}")
        ref = measured if measured is not None else 1e3 * fabric.bending_length(d)
        rows.append(_row(f"FAST-2 / ASTM D1388 c {d}", 1e3 * r.bending_length_m, ref, "mm",
                         "measured" if measured is not None else "input"))
        if d == "warp":
            r.plot(str(folder / "bending_length_warp.png"))
            plots.append("bending_length_warp.png")
    for d, angle in (("warp", 0.0), ("weft", 90.0)):
        r = timed(f"pure-bending {d}", lambda a=angle: pure_bending_test(m, a, steps=5))
        measured = kes_m.get(f"B_{d}")
        ref = measured if measured is not None else cv.si_bending_to_kes(fabric.values[f"bending_{d}"])
        rows.append(_row(f"KES-FB2 B {d}", cv.si_bending_to_kes(r.bending_rigidity_N_m), ref, "gf*cm^2/cm",
                         "measured" if measured is not None else "input"))
        if d == "warp":
            r.plot(str(folder / "pure_bending_warp.png"))
            plots.append("pure_bending_warp.png")
    r = timed("shear", lambda: shear_test(m))
    measured = kes_m.get("G")
    ref = measured if measured is not None else cv.si_shear_to_kes(m.shear + TENSION)
    rows.append(_row("KES-FB1 G (incl. tension)", r.G_kes_gf_cm_deg, ref, "gf/cm/deg",
                     "measured" if measured is not None else "input G12h + T"))
    for key, sim in (("2HG", r.two_hg_gf_cm), ("2HG5", r.two_hg5_gf_cm)):
        if key in kes_m or m.has_shear_friction:
            rows.append(_row(f"KES-FB1 {key}", sim, kes_m.get(key), "gf/cm",
                             "measured" if key in kes_m else "-"))
    r.plot(str(folder / "shear.png"))
    plots.append("shear.png")
    f = timed("fast", lambda: fast_test(m))
    for key, sim in (("EB5", f.EB5), ("E100_warp", f.E100_warp), ("E100_weft", f.E100_weft)):
        if key in fast_m:
            rows.append(_row(f"FAST-3 {key}", sim, fast_m[key], "%", "measured"))
    rows.append(_row("FAST-3 G = 123/EB5", f.shear_rigidity_N_m, m.shear, "N/m", "input G12h"))
    b = timed("buckling", lambda: compression_buckling(m, "clamped-free"))
    rows.append(_row("buckling P_cr clamped-free", b.critical_load_N_m, b.euler_load_N_m, "N/m", "Euler"))
    b.plot(str(folder / "buckling.png"))
    plots.append("buckling.png")
    s = timed("shear-buckling", lambda: shear_buckling(m, nx=16, ny=4, steps=8))
    if s.onset_angle_deg is not None:
        rows.append(_row("shear wrinkling onset", s.onset_angle_deg, None, "deg", "-"))
    s.plot(str(folder / "shear_buckling.png"))
    plots.append("shear_buckling.png")
    c = timed("cusick", lambda: cusick_test(m, h=cusick_h))
    rows.append(_row("Cusick drape coefficient", c.drape_coefficient, None, "%", "-"))
    rows.append(_row("Cusick nodes", float(c.nodes), None, "", "-"))
    c.plot(str(folder / "cusick.png"))
    plots.append("cusick.png")
    return rows, runtimes, plots


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}" if np.isfinite(v) else "-"


def markdown(fabric: Fabric, rows: list[dict], runtimes: dict[str, float], plots: list[str]) -> str:
    """The report text."""
    lines = [f"# Virtual fabric laboratory: {fabric.name}", "", fabric.description, "",
             f"Source: {fabric.source}", "", f"Provenance: {fabric.provenance}", "",
             "Not measured (assumed): " + (", ".join(fabric.assumed) or "none"), "",
             "| test quantity | simulated | reference | unit | reference is | difference |",
             "|---|---:|---:|---|---|---:|"]
    for r in rows:
        diff = "-" if r["relative_difference"] is None else f"{100 * r['relative_difference']:+.2f} %"
        lines.append(f"| {r['quantity']} | {_fmt(r['simulated'])} | {_fmt(r['reference'])} | {r['unit']} | "
                     f"{r['basis']} | {diff} |")
    lines += ["", "| rig | runtime (s) |", "|---|---:|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in runtimes.items()]
    lines += [""] + [f"![{p}]({p})" for p in plots] + [""]
    return "\n".join(lines)


def write_report(fabric: Fabric, out: Path | str, cusick_h: float | None = None,
                 progress: Progress | None = None) -> dict:
    """Run the rigs and write out/report.md with its plots; nothing is left half-written."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_folder(out) as work:
        rows, runtimes, plots = run_rigs(fabric, work, cusick_h, progress)
        (work / "report.md").write_text(markdown(fabric, rows, runtimes, plots))
    return {"report": str(out / "report.md"), "rows": rows, "runtimes_s": runtimes,
            "files": [str(out / "report.md"), *(str(out / p) for p in plots)]}
