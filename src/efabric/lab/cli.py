"""Command line for the virtual fabric laboratory: `efabric lab <rig>`."""

from __future__ import annotations

import typer

from efabric.lab.figures import save_figure

lab_app = typer.Typer(help="Virtual fabric laboratory: run standard fabric tests.", no_args_is_help=True)


def _emit(figures: dict, as_json: bool) -> None:
    """Print a rig's figures: JSON on stdout, or one `name: value` line each."""
    import json

    if as_json:
        typer.echo(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            typer.echo(f"{key}: {value}")


def _finish(result, plot: str, as_json: bool) -> None:
    """Write a rig result's plot if asked, then print its figures."""
    if plot:
        result.plot(plot)
    _emit(result.figures(), as_json)


@lab_app.command("library")
def library_cmd(
    as_json: bool = typer.Option(False, "--json", help="Print the library as JSON."),
    category: str = typer.Option("", help="Only fabrics of this category (woven, knit, feng2022)."),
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
        _emit({"fabrics": rows}, True)
        return
    for r in rows:
        typer.echo(f"{r['name']:28s} {r['category']:9s} c warp/weft {100 * r['bending_length_warp_m']:.2f}/"
                   f"{100 * r['bending_length_weft_m']:.2f} cm  {r['description']}")


def _plot_tensile(result, path: str) -> None:
    """Stress-strain plot (loading and unloading) written atomically to `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(100 * result.strain, result.stress, "o-", ms=3, label="loading")
    if len(result.unload_strain):
        ax.plot(100 * result.unload_strain, result.unload_stress, "--", label="unloading")
    ax.set_xlabel("strain (%)")
    ax.set_ylabel("stress (N/m)")
    ax.set_title(f"tensile, {result.angle_deg:g} deg from warp")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


@lab_app.command("tensile")
def tensile_cmd(
    material: str = typer.Option(..., "--material", help="Material TOML file, or a shipped material or "
                                 "fabric-library name (efabric lab library)."),
    angle: float = typer.Option(0.0, "--angle", help="Angle of the pull direction to the warp, degrees."),
    max_strain: float | None = typer.Option(
        None, "--max-strain", help="Pull to this engineering strain (displacement control). Default: to "
        "500 gf/cm = 490.3 N/m and back (KES-FB1), reporting EMT, LT, WT, RT."),
    narrow: bool = typer.Option(
        False, "--narrow", help="Narrow strip with sideways-sliding clamps (uniaxial stress: the off-axis "
        "modulus) instead of the rigidly clamped 5 x 20 cm KES strip."),
    steps: int = typer.Option(20, "--steps", help="Points on the loading curve."),
    plot: str | None = typer.Option(None, "--plot", help="Write the stress-strain curve to this PNG file."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """Tensile test of a strip cut at an angle to the warp: stress-strain curve and initial modulus."""
    import os

    from efabric.errors import ConfigError
    from efabric.lab.tensile import off_axis_modulus, tensile_test

    if max_strain is not None and not 0 < max_strain < 10:
        raise ConfigError(f"must lie in (0, 10), got {max_strain}", item="--max-strain")
    if steps < 1:
        raise ConfigError(f"must be at least 1, got {steps}", item="--steps")
    if plot and not os.path.isdir(os.path.dirname(os.path.abspath(plot))):
        raise ConfigError("the folder for the plot does not exist", path=plot, item="--plot")
    mat = _material(material)
    result = tensile_test(mat, angle, max_strain=max_strain, narrow=narrow, steps=steps)
    if plot:
        _plot_tensile(result, plot)
    figures = {"material": mat.name, **result.figures(),
               "off_axis_formula_N_per_m": off_axis_modulus(mat, angle)}
    if as_json:
        _emit(figures, True)
    else:
        _emit({k: v for k, v in figures.items() if k not in ("strain", "stress_N_per_m")}, False)


def _material(spec: str, nonlinear: bool = False):
    """A Material from a library name, or a fabric or material TOML file (lab.library.resolve_material)."""
    from efabric.lab.library import resolve_material

    return resolve_material(spec, nonlinear=nonlinear)


MATERIAL_HELP = "Library fabric name (see `efabric lab library`), or a fabric or material TOML file."


@lab_app.command("bending-length")
def bending_length_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    angle: float = typer.Option(0.0, "--angle", help="Strip direction from the warp, degrees."),
    plot: str = typer.Option("", "--plot", help="Write a side-view PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """ASTM D1388 option A / FAST-2 cantilever: overhang at the 41.5 deg line, c = O/2, B = w c^3."""
    from efabric.lab.bending_length import bending_length_test

    result = bending_length_test(_material(material), angle)
    _finish(result, plot, as_json)


@lab_app.command("pure-bending")
def pure_bending_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    angle: float = typer.Option(0.0, "--angle", help="Bending direction from the warp, degrees."),
    nonlinear: bool = typer.Option(False, help="Use the fabric's measured nonlinear bending law."),
    plot: str = typer.Option("", "--plot", help="Write the M(kappa) PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """KES-FB2 pure bending to +-2.5 1/cm: B (slope over 0.5-1.5 1/cm) and the M(kappa) curve."""
    from efabric.lab.pure_bending import pure_bending_test

    result = pure_bending_test(_material(material, nonlinear), angle)
    _finish(result, plot, as_json)


@lab_app.command("cantilever")
def cantilever_cmd(
    lam: float = typer.Option(..., "--lambda", help="Load parameter lambda = P L^2/EI (0 to 12)."),
    elements: int = typer.Option(16, "--elements", help="Elements along the strip."),
    plot: str = typer.Option("", "--plot", help="Write the deflected strip and the elastica to this PNG."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """Eischen tip-loaded cantilever (L = 1, EA = 2 sqrt3 e-3, EI = 2 sqrt3 e-9): tip dx/L, dy/L, elastica."""
    import os

    from efabric.errors import ConfigError
    from efabric.lab.cantilever import plot_cantilever, tip_loaded_cantilever

    if not 0 <= lam <= 20:
        raise ConfigError(f"must lie in [0, 20], got {lam}", item="--lambda")
    if not 1 <= elements <= 512:
        raise ConfigError(f"must lie in [1, 512], got {elements}", item="--elements")
    if plot and not os.path.isdir(os.path.dirname(os.path.abspath(plot))):
        raise ConfigError("the folder for the plot does not exist", path=plot, item="--plot")
    result = tip_loaded_cantilever(lam, elements)
    if plot:
        plot_cantilever([result], plot)
    _emit(result.as_dict(), as_json)


@lab_app.command("fast")
def fast_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """FAST-3 extension meter: E5, E20, E100 warp/weft, bias EB5, G = 123/EB5, formability."""
    from efabric.lab.fast import fast_test

    _emit(fast_test(_material(material)).figures(), as_json)


@lab_app.command("shear")
def shear_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    angle: float = typer.Option(0.0, "--angle", help="Warp angle from the gauge direction, degrees."),
    plot: str = typer.Option("", "--plot", help="Write the shear curve PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """KES-FB1 shear to 8 deg under 10 gf/cm tension: G (gf/cm/deg) and the curve."""
    from efabric.lab.shear import shear_test

    result = shear_test(_material(material), angle)
    _finish(result, plot, as_json)


@lab_app.command("buckling")
def buckling_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    case: str = typer.Option("clamped-free", help="clamped-free or clamped-clamped."),
    angle: float = typer.Option(0.0, "--angle", help="Strip direction from the warp, degrees."),
    length: float = typer.Option(0.05, help="Strip length, m."),
    plot: str = typer.Option("", "--plot", help="Write the post-buckled shape PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """Compression buckling: critical end load vs Euler, and the post-buckled shape."""
    from efabric.lab.buckling import compression_buckling

    result = compression_buckling(_material(material), case, angle, length=length)
    _finish(result, plot, as_json)


@lab_app.command("shear-buckling")
def shear_buckling_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    angle: float = typer.Option(0.0, "--angle", help="Warp angle from the gauge direction, degrees."),
    plot: str = typer.Option("", "--plot", help="Write the wrinkle-mode PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """Shear buckling in the KES-FB1 set-up: wrinkling onset angle and the wrinkle pattern."""
    from efabric.lab.buckling import shear_buckling

    result = shear_buckling(_material(material), angle)
    _finish(result, plot, as_json)


@lab_app.command("fit")
def fit_cmd(
    measured: str = typer.Option("", "--measured", help="Fabric TOML whose measured.fast / measured.kes "
                                 "tables hold the values to reproduce (fast: c_*, EB5, E100_*; kes: B_*, G, "
                                 "EMT_*, 2HG or 2HG5)."),
    curve: list[str] = typer.Option([], "--curve", help="Measured curve CSV (docs/formats.md, 'Measured "
                                    "curve CSV'): tensile, KES-FB1 shear or KES-FB2 bending; repeatable."),
    mode: str = typer.Option("curve", "--mode", help="What a curve steers: 'curve' (the material's "
                             "piecewise-linear curve on that axis) or 'linear' (its constant)."),
    nodes: int = typer.Option(10, "--nodes", help="Most nodes of a fitted curve."),
    start: str = typer.Option("", "--start", help="Starting fabric (library name or fabric TOML; default: "
                              "the measured file's own values; needed when only curves are given)."),
    out: str = typer.Option("", "-o", "--out", help="Write the fitted fabric TOML here."),
    as_json: bool = typer.Option(False, "--json", help="Print parameters and residuals as JSON."),
) -> None:
    """Fit material parameters so that the rigs reproduce measured KES/FAST values and curves."""
    import dataclasses
    import tomllib
    from pathlib import Path

    import tomli_w

    from efabric.errors import ConfigError
    from efabric.lab.fit import fit_curves, fit_material, targets_from_measured
    from efabric.lab.library import (
        MATERIAL_KEYS,
        OPTIONAL_KEYS,
        curve_tables,
        fabric_from_dict,
        measured_values,
        resolve_fabric,
    )
    from efabric.lab.measured_curves import read_curve

    if not measured and not curve:
        raise ConfigError("give --measured FILE.toml and/or --curve FILE.csv", item="lab fit")
    if mode not in ("curve", "linear"):
        raise ConfigError(f"must be 'curve' or 'linear', got {mode!r}", item="--mode")
    if nodes < 1:
        raise ConfigError(f"must be at least 1, got {nodes}", item="--nodes")
    if out and not Path(out).resolve().parent.is_dir():
        raise ConfigError("the folder for the fitted fabric does not exist", path=out, item="--out")
    data: dict = {}
    if measured:
        try:
            data = tomllib.loads(Path(measured).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"cannot read measurements: {exc}", path=measured) from exc
    curves = [read_curve(c) for c in curve]
    name = data.get("name", Path(measured or curve[0]).stem)
    if start:
        base = resolve_fabric(start).material()
        rho = measured_values(data.get("measured", {})).get("areal_density", base.areal_density)
        base = dataclasses.replace(base, name=name, areal_density=rho)
    elif measured:
        base = fabric_from_dict(data, measured).material()
    else:
        raise ConfigError("curves alone need a starting fabric", item="--start")
    figures: dict = {}
    material = base
    if measured:
        result = fit_material(base, targets_from_measured(data.get("measured", {})))
        material = result.material
        figures = result.figures()
    if curves:
        cfit = fit_curves(material, curves, mode=mode, nodes=nodes)
        material = cfit.material
        figures["curves"] = cfit.rows
        figures["curve_rig_runs"] = cfit.rig_runs
        figures["fitted_curves"] = curve_tables(material)
    figures["values"] = {k: float(getattr(material, k)) for k in MATERIAL_KEYS + OPTIONAL_KEYS}
    if out:
        sources = [Path(p).name for p in ([measured] if measured else []) + list(curve)]
        doc = {"name": name, "description": data.get("description", ""), "source": data.get("source", ""),
               "provenance": f"fitted by `efabric lab fit` to {', '.join(sources)}",
               "values": {k: v for k, v in figures["values"].items() if k in MATERIAL_KEYS or v > 0},
               "curves": curve_tables(material), "measured": data.get("measured", {})}
        tmp = Path(out).with_suffix(".toml.part")
        tmp.write_text(tomli_w.dumps(doc))
        tmp.replace(out)
    _emit(figures, as_json)


@lab_app.command("cusick")
def cusick_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    diameter: float = typer.Option(0.30, "--diameter", help="Specimen diameter, m (0.24, 0.30 or 0.36)."),
    h: float | None = typer.Option(None, "--mesh-size", help="Mesh edge length, m (default 0.01)."),
    seed: int = typer.Option(0, help="Seed of the symmetry-breaking perturbation."),
    max_starts: int = typer.Option(
        4, "--max-starts", help="Drapes tried by the fold search (1: the seeded start only); the lowest-"
        "energy one is measured."),
    collisions: bool = typer.Option(True, "--collisions/--no-collisions",
                                    help="Collide with the support pedestal and between folds."),
    plot: str = typer.Option("", "--plot", help="Write the top-view PNG here."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as JSON."),
) -> None:
    """Cusick drape test (BS 5058 / ISO 9073-9): drape coefficient, nodes, top view."""
    from efabric.errors import ConfigError
    from efabric.lab.cusick import cusick_test

    if max_starts < 1:
        raise ConfigError(f"must be at least 1, got {max_starts}", item="--max-starts")
    result = cusick_test(_material(material), specimen_diameter=diameter, h=h, seed=seed,
                         collisions=collisions, max_starts=max_starts)
    _finish(result, plot, as_json)


@lab_app.command("report")
def report_cmd(
    material: str = typer.Option(..., "--material", "-m", help=MATERIAL_HELP),
    out: str = typer.Option(..., "-o", "--out", help="Folder for report.md and its plots."),
    h: float | None = typer.Option(None, "--mesh-size", help="Cusick mesh edge length, m (default 0.01)."),
    as_json: bool = typer.Option(False, "--json", help="Print the table and runtimes as JSON."),
) -> None:
    """Run every rig on a fabric and write a Markdown report comparing simulated and measured values."""
    from efabric.lab.library import resolve_fabric
    from efabric.lab.report import write_report

    summary = write_report(resolve_fabric(material), out, h)
    _emit(summary if as_json else {"report": summary["report"]}, as_json)
