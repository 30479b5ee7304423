"""`efabric lab <rig>`: the virtual fabric laboratory's rigs, the library, fitting and the report."""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum
from pathlib import Path

import typer

from efabric.cli.output import JSON_OPT, check_output_file, emit, progress, table

lab_app = typer.Typer(help="Virtual fabric laboratory: run standard fabric tests.", no_args_is_help=True)

MATERIAL_HELP = ("Library fabric or shipped material name (`efabric lab library`), or a fabric or material "
                 "TOML file (a `lab fit` output too).")
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def material_option():
    """-m/--material, the same on every rig."""
    return typer.Option(..., "-m", "--material", help=MATERIAL_HELP)


def plot_option(what: str):
    """-o/--out (alias --plot): the rig's picture."""
    return typer.Option(None, "-o", "--out", "--plot", help=f"Write {what} to this PNG (or .svg, .pdf) file.")


class BucklingCase(StrEnum):
    clamped_free = "clamped-free"
    clamped_clamped = "clamped-clamped"


class FitMode(StrEnum):
    curve = "curve"
    linear = "linear"


def _material(spec: str, nonlinear: bool = False):
    from efabric.lab.library import resolve_material

    return resolve_material(spec, nonlinear=nonlinear)


def _rig(label: str, plot: Path | None, run: Callable, write_plot: Callable | None = None):
    """Check the plot's path, run the rig under a spinner, write its plot; (result, files written)."""
    check_output_file(plot, "--out", PLOT_SUFFIXES)
    with progress(label):
        result = run()
        if plot and write_plot:
            write_plot(result, str(plot))
        elif plot:
            result.plot(str(plot))
    return result, [plot] if plot else []


def _finish(label: str, plot: Path | None, as_json: bool, run: Callable) -> None:
    """Run a rig whose result has .plot(path) and .figures(), and print them."""
    result, files = _rig(label, plot, run)
    emit(result.figures(), as_json, files=files)


@lab_app.command("library")
def library_cmd(
    as_json: bool = typer.Option(False, "--json", help="Print the library as JSON."),
    category: str = typer.Option("", help="Only fabrics of this category (woven, knit, feng2022, ...)."),
) -> None:
    """List the fabric library: name, category, bending lengths, SI values and their source."""
    from efabric.lab.library import library

    rows = [
        {"name": f.name, "category": f.category, "description": f.description,
         "bending_length_warp_m": f.bending_length("warp"), "bending_length_weft_m": f.bending_length("weft"),
         "values": f.values, "assumed": list(f.assumed), "source": f.source, "provenance": f.provenance}
        for f in library().values() if not category or f.category == category
    ]
    if as_json:
        emit({"fabrics": rows}, True)
        return
    table([(r["name"], r["category"], f"{100 * r['bending_length_warp_m']:.2f}",
            f"{100 * r['bending_length_weft_m']:.2f}", r["description"]) for r in rows],
          ("name", "category", "c warp cm", "c weft cm", "description"), right=("c warp cm", "c weft cm"))


@lab_app.command("tensile")
def tensile_cmd(
    material: str = material_option(),
    angle: float = typer.Option(0.0, "--angle", help="Angle of the pull direction to the warp, degrees."),
    max_strain: float | None = typer.Option(
        None, "--max-strain", help="Pull to this engineering strain (displacement control). Default: to "
        "500 gf/cm = 490.3 N/m and back (KES-FB1), reporting EMT, LT, WT, RT."),
    narrow: bool = typer.Option(
        False, "--narrow", help="Narrow strip with sideways-sliding clamps (uniaxial stress: the off-axis "
        "modulus) instead of the rigidly clamped 5 x 20 cm KES strip."),
    steps: int = typer.Option(20, "--steps", help="Points on the loading curve."),
    plot: Path | None = plot_option("the stress-strain curve"),
    as_json: bool = JSON_OPT,
) -> None:
    """Tensile test of a strip cut at an angle to the warp: stress-strain curve and initial modulus."""
    from efabric.errors import ConfigError
    from efabric.lab.figures import plot_tensile
    from efabric.lab.tensile import off_axis_modulus, tensile_test

    if max_strain is not None and not 0 < max_strain < 10:
        raise ConfigError(f"must lie in (0, 10), got {max_strain}", item="--max-strain")
    if steps < 1:
        raise ConfigError(f"must be at least 1, got {steps}", item="--steps")
    mat = _material(material)
    result, files = _rig("lab tensile", plot, lambda: tensile_test(mat, angle, max_strain=max_strain,
                                                                   narrow=narrow, steps=steps), plot_tensile)
    figures = {"material": mat.name, **result.figures(),
               "off_axis_formula_N_per_m": off_axis_modulus(mat, angle)}
    if not as_json:
        figures = {k: v for k, v in figures.items() if k not in ("strain", "stress_N_per_m")}
    emit(figures, as_json, files=files)


@lab_app.command("bending-length")
def bending_length_cmd(
    material: str = material_option(),
    angle: float = typer.Option(0.0, "--angle", help="Strip direction from the warp, degrees."),
    nonlinear: bool = typer.Option(False, help="Use the fabric's measured nonlinear bending law."),
    plot: Path | None = plot_option("a side view"),
    as_json: bool = JSON_OPT,
) -> None:
    """ASTM D1388 option A / FAST-2 cantilever: overhang at the 41.5 deg line, c = O/2, B = w c^3."""
    from efabric.lab.bending_length import bending_length_test

    mat = _material(material, nonlinear)
    _finish("lab bending-length", plot, as_json, lambda: bending_length_test(mat, angle))


@lab_app.command("pure-bending")
def pure_bending_cmd(
    material: str = material_option(),
    angle: float = typer.Option(0.0, "--angle", help="Bending direction from the warp, degrees."),
    nonlinear: bool = typer.Option(False, help="Use the fabric's measured nonlinear bending law."),
    plot: Path | None = plot_option("the M(kappa) curve"),
    as_json: bool = JSON_OPT,
) -> None:
    """KES-FB2 pure bending to +-2.5 1/cm: B (slope over 0.5-1.5 1/cm) and the M(kappa) curve."""
    from efabric.lab.pure_bending import pure_bending_test

    mat = _material(material, nonlinear)
    _finish("lab pure-bending", plot, as_json, lambda: pure_bending_test(mat, angle))


@lab_app.command("cantilever")
def cantilever_cmd(
    lam: float = typer.Option(..., "--lambda", help="Load parameter lambda = P L^2/EI (0 to 20)."),
    elements: int = typer.Option(16, "--elements", help="Elements along the strip."),
    plot: Path | None = plot_option("the deflected strip and the elastica"),
    as_json: bool = JSON_OPT,
) -> None:
    """Eischen tip-loaded cantilever (L = 1, EA = 2 sqrt3 e-3, EI = 2 sqrt3 e-9): tip dx/L, dy/L, elastica."""
    from efabric.errors import ConfigError
    from efabric.lab.cantilever import plot_cantilever, tip_loaded_cantilever

    if not 0 <= lam <= 20:
        raise ConfigError(f"must lie in [0, 20], got {lam}", item="--lambda")
    if not 1 <= elements <= 512:
        raise ConfigError(f"must lie in [1, 512], got {elements}", item="--elements")
    result, files = _rig("lab cantilever", plot, lambda: tip_loaded_cantilever(lam, elements),
                         lambda r, path: plot_cantilever([r], path))
    emit(result.as_dict(), as_json, files=files)


@lab_app.command("fast")
def fast_cmd(
    material: str = material_option(),
    as_json: bool = JSON_OPT,
) -> None:
    """FAST-3 extension meter: E5, E20, E100 warp/weft, bias EB5, G = 123/EB5, formability."""
    from efabric.lab.fast import fast_test

    mat = _material(material)
    result, _ = _rig("lab fast", None, lambda: fast_test(mat))
    emit(result.figures(), as_json)


@lab_app.command("shear")
def shear_cmd(
    material: str = material_option(),
    angle: float = typer.Option(0.0, "--angle", help="Warp angle from the gauge direction, degrees."),
    plot: Path | None = plot_option("the shear curve"),
    as_json: bool = JSON_OPT,
) -> None:
    """KES-FB1 shear to 8 deg under 10 gf/cm tension: G (gf/cm/deg) and the curve."""
    from efabric.lab.shear import shear_test

    mat = _material(material)
    _finish("lab shear", plot, as_json, lambda: shear_test(mat, angle))


@lab_app.command("buckling")
def buckling_cmd(
    material: str = material_option(),
    case: BucklingCase = typer.Option(BucklingCase.clamped_free, help="How the strip's ends are held."),
    angle: float = typer.Option(0.0, "--angle", help="Strip direction from the warp, degrees."),
    length: float = typer.Option(0.05, help="Strip length, m."),
    plot: Path | None = plot_option("the post-buckled shape"),
    as_json: bool = JSON_OPT,
) -> None:
    """Compression buckling: critical end load vs Euler, and the post-buckled shape."""
    from efabric.lab.buckling import compression_buckling

    mat = _material(material)
    _finish("lab buckling", plot, as_json,
            lambda: compression_buckling(mat, case.value, angle, length=length))


@lab_app.command("shear-buckling")
def shear_buckling_cmd(
    material: str = material_option(),
    angle: float = typer.Option(0.0, "--angle", help="Warp angle from the gauge direction, degrees."),
    plot: Path | None = plot_option("the wrinkle mode"),
    as_json: bool = JSON_OPT,
) -> None:
    """Shear buckling in the KES-FB1 set-up: wrinkling onset angle and the wrinkle pattern."""
    from efabric.lab.buckling import shear_buckling

    mat = _material(material)
    _finish("lab shear-buckling", plot, as_json, lambda: shear_buckling(mat, angle))


@lab_app.command("cusick")
def cusick_cmd(
    material: str = material_option(),
    diameter: float = typer.Option(0.30, "--diameter", help="Specimen diameter, m (0.24, 0.30 or 0.36)."),
    h: float | None = typer.Option(None, "--mesh-size", help="Mesh edge length, m (default 0.01)."),
    seed: int = typer.Option(0, help="Seed of the symmetry-breaking perturbation."),
    max_starts: int = typer.Option(
        4, "--max-starts", help="Drapes tried by the fold search (1: the seeded start only); the lowest-"
        "energy one is measured."),
    collisions: bool = typer.Option(True, "--collisions/--no-collisions",
                                    help="Collide with the support pedestal and between folds."),
    plot: Path | None = plot_option("the top view"),
    as_json: bool = JSON_OPT,
) -> None:
    """Cusick drape test (BS 5058 / ISO 9073-9): drape coefficient, nodes, top view (minutes at the
    default mesh size)."""
    from efabric.errors import ConfigError
    from efabric.lab.cusick import cusick_test

    if max_starts < 1:
        raise ConfigError(f"must be at least 1, got {max_starts}", item="--max-starts")
    mat = _material(material)
    _finish("lab cusick", plot, as_json, lambda: cusick_test(
        mat, specimen_diameter=diameter, h=h, seed=seed, collisions=collisions, max_starts=max_starts))


@lab_app.command("fit")
def fit_cmd(
    measured: Path | None = typer.Option(
        None, "--measured", help="Fabric TOML whose measured.fast / measured.kes tables hold the values to "
        "reproduce (fast: c_*, EB5, E100_*; kes: B_*, G, EMT_*, 2HG or 2HG5)."),
    curve: list[Path] = typer.Option([], "--curve", help="Measured curve CSV (docs/formats.md, 'Measured "
                                     "curve CSV'): tensile, KES-FB1 shear or KES-FB2 bending; repeatable."),
    mode: FitMode = typer.Option(FitMode.curve, "--mode", help="What a curve steers: the material's "
                                 "piecewise-linear curve on that axis, or its linear constant."),
    nodes: int = typer.Option(10, "--nodes", help="Most nodes of a fitted curve."),
    start: str = typer.Option("", "--start", help="Starting fabric (" + MATERIAL_HELP[0].lower()
                              + MATERIAL_HELP[1:-1] + "; default: the measured file's own values; needed "
                              "when only curves are given)."),
    out: Path | None = typer.Option(None, "-o", "--out", help="Write the fitted fabric TOML here."),
    as_json: bool = typer.Option(False, "--json", help="Print parameters and residuals as JSON."),
) -> None:
    """Fit material parameters so that the rigs reproduce measured KES/FAST values and curves."""
    from efabric.errors import ConfigError
    from efabric.lab.fit_job import fit_measurements, write_fitted_fabric

    if measured is None and not curve:
        raise ConfigError("give --measured FILE.toml and/or --curve FILE.csv", item="lab fit")
    if nodes < 1:
        raise ConfigError(f"must be at least 1, got {nodes}", item="--nodes")
    check_output_file(out, "--out", (".toml",))
    with progress("lab fit"):
        fitted = fit_measurements(measured, curve, start=start or None, mode=mode.value, nodes=nodes)
        if out:
            write_fitted_fabric(out, fitted)
    emit(fitted.figures, as_json, files=[out] if out else [])


@lab_app.command("report")
def report_cmd(
    material: str = material_option(),
    out: Path = typer.Option(..., "-o", "--out", help="Folder for report.md and its plots."),
    h: float | None = typer.Option(None, "--mesh-size", help="Cusick mesh edge length, m (default 0.01)."),
    as_json: bool = typer.Option(False, "--json", help="Print the table and runtimes as JSON."),
) -> None:
    """Run every rig on a fabric and write a Markdown report comparing simulated and measured values."""
    from efabric.errors import ConfigError
    from efabric.lab.library import resolve_fabric
    from efabric.lab.report import RIG_RUNS, write_report

    fabric = resolve_fabric(material)
    if out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", path=out, item="--out")
    with progress("lab report", RIG_RUNS, "{task.completed:.0f}/{task.total:.0f} rigs") as update:
        summary = write_report(fabric, out, h,
                               progress=lambda rig, done, _: update(done, f"lab report: {rig}"))
    files = summary.pop("files")
    emit(summary if as_json else {"report": summary["report"]}, as_json, files=files)
