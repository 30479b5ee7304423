"""The `efabric` command: subcommands from each area, errors as one line with exit status 2."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from efabric.errors import EfabricError
from efabric.io.cli import register as register_io
from efabric.lab.cli import lab_app
from efabric.patterns.cli import register as register_patterns

app = typer.Typer(
    help="efabric: DXF cutting patterns to simulated garments, and a virtual fabric laboratory.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
register_patterns(app)
app.add_typer(lab_app, name="lab")
register_io(app)


def _progress_bar(total: float):
    """A Rich progress bar over simulated seconds; returns (context, callback)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("simulating"), BarColumn(),
                   TextColumn("{task.completed:.2f}/{task.total:.1f} s"), TimeElapsedColumn(), transient=True)
    task = bar.add_task("sim", total=total)
    return bar, lambda t: bar.update(task, completed=t)


def _report(summary: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary, indent=2))
        return
    keys = ("vertices", "triangles", "avatar_triangles", "simulated_seconds", "wall_seconds",
            "largest_seam_gap_m", "cloth_vertices_inside_body", "intersecting_cloth_triangle_pairs")
    for k in keys:
        print(f"{k:36s} {summary[k]}")


@app.command()
def demo(
    out: str = typer.Option("out", "-o", "--out", help="Folder for the results."),
    garment: str = typer.Option("skirt", help="Bundled garment: skirt or dress."),
    duration: float = typer.Option(8.0, help="Simulated seconds (seam joining, then draping)."),
    garmentcode: Path | None = typer.Option(
        None, "--garmentcode", help="Dress this GarmentCode specification (JSON) instead, on --body."),
    body: Path | None = typer.Option(
        None, "--body", help="Body mesh for --garmentcode: a GarmentCode body (metres, y up)."),
    lift: float = typer.Option(0.1, help="With --garmentcode: raise every panel by this much, m."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Run the main job: bundled garment -> seamed, meshed pieces -> dressed on the default avatar.

    With --garmentcode and --body: a GarmentCode pattern wrapped around a GarmentCode body, in
    jersey knit (docs/dressing.md, "GarmentCode patterns")."""
    from efabric.demo import run_demo, run_garmentcode_demo
    from efabric.errors import ConfigError

    if (garmentcode is None) != (body is None):
        raise ConfigError("--garmentcode and --body go together",
                          item="--body" if body is None else "--garmentcode")
    bar, tick = _progress_bar(duration)
    with bar:
        if garmentcode is None:
            summary = run_demo(garment, out, duration, progress=tick)
        else:
            summary = run_garmentcode_demo(garmentcode, body, out, duration, lift=lift, progress=tick)
    _report(summary, as_json)
    if not as_json:
        name = summary["garment"]
        pattern = f"{out}/pattern.png, " if garmentcode is None else ""
        print(f"wrote {pattern}{out}/{name}.trj, {out}/{name}.png, {out}/summary.json")


@app.command()
def simulate(
    scene_file: Path = typer.Argument(..., help="Scene configuration TOML (see docs/formats.md)."),
    out: str = typer.Option("out", "-o", "--out", help="Folder for the trajectory, picture, summary."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Run a scene: dress its garment on its avatar, write the trajectory and a summary."""
    from efabric.garment.job import run_dressing, scene_avatar, scene_garment
    from efabric.garment.scene import load_scene

    scene = load_scene(scene_file)
    base = scene_file.resolve().parent
    garment = scene_garment(scene, base)
    avatar = scene_avatar(scene, base)
    bar, tick = _progress_bar(scene.simulation.duration)
    with bar:
        summary = run_dressing(garment, avatar, scene, Path(out), progress=tick, label=scene_file.stem,
                               base=base)
    _report(summary, as_json)


def main() -> None:
    """Entry point: run the app, turning EfabricError into one line on stderr and exit 2."""
    try:
        code = app(standalone_mode=False)
    except EfabricError as err:
        print(f"efabric: {err.message()}", file=sys.stderr)
        sys.exit(2)
    except typer.Exit as ex:
        sys.exit(ex.exit_code)
    except typer.Abort:
        sys.exit(1)
    except Exception as ex:  # click usage errors
        import click

        if isinstance(ex, click.ClickException):
            ex.show()
            sys.exit(ex.exit_code)
        raise
    sys.exit(code if isinstance(code, int) else 0)
