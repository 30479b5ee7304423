"""`efabric simulate` and `efabric demo`: dress a garment on an avatar."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import typer

from efabric.cli.output import emit, progress

SUMMARY_KEYS = ("vertices", "triangles", "avatar_triangles", "simulated_seconds", "wall_seconds",
                "largest_seam_gap_m", "cloth_vertices_inside_body", "cloth_edges_crossing_body",
                "body_edges_crossing_cloth", "cloth_edges_crossing_cloth",
                "intersecting_cloth_triangle_pairs")
JSON_SUMMARY = typer.Option(False, "--json",
                            help="Print the summary as JSON (written files under \"files\").")


class Garment(StrEnum):
    skirt = "skirt"
    dress = "dress"


def _simulating(duration: float, label: str):
    """A progress bar over the simulated seconds."""
    return progress(label, duration, "{task.completed:.2f}/{task.total:.1f} s")


ALLOW_CROSSINGS = typer.Option(
    False, "--allow-crossings", help="Warn, instead of exiting with status 3, when the final state fails "
    "a check (crossings, cloth inside the body, a seam open by 1 mm or more).")


def _report(summary: dict, out: Path, as_json: bool, allow_crossings: bool, source: Path | None = None,
            pattern_png: bool = False, files: list[Path] | None = None) -> None:
    """The summary (selected figures, or all as JSON) and the files written (by default the run's
    own); then CheckFailed (exit status 3) naming the failed checks, or a warning with --allow-crossings."""
    files = files or ([out / "pattern.png"] if pattern_png else []) + [
        out / summary.get("trajectory", f"{summary['garment']}.trj"),
        out / summary.get("picture", f"{summary['garment']}.png"), out / "summary.json"]
    lines = [f"{k:36s} {summary[k]}" for k in SUMMARY_KEYS if k in summary]
    emit(summary, as_json, lines, files=files)
    failed = summary.get("failed_checks", [])
    if failed:
        checks_failed(f"the final state fails its checks: {', '.join(failed)} (results in {out})",
                      allow_crossings, source)


def checks_failed(problem: str, allow_crossings: bool, source: Path | None = None) -> None:
    """CheckFailed (exit status 3) naming `problem`, or with --allow-crossings a warning."""
    import warnings

    from efabric.errors import CheckFailed

    if not allow_crossings:
        raise CheckFailed(problem + "; --allow-crossings: warn only", path=source)
    warnings.warn(problem, UserWarning, stacklevel=1)


def demo(
    out: Path = typer.Option(Path("out"), "-o", "--out", help="Folder for the results."),
    garment: Garment = typer.Option(Garment.skirt, help="Bundled garment."),
    duration: float = typer.Option(18.0, help="Simulated seconds (seam joining, then draping)."),
    garmentcode: Path | None = typer.Option(
        None, "--garmentcode", help="Dress this GarmentCode specification (JSON) instead, on --body."),
    body: Path | None = typer.Option(
        None, "--body", help="Body mesh for --garmentcode: a GarmentCode body (metres, y up)."),
    lift: float = typer.Option(0.1, help="With --garmentcode: raise every panel by this much, m."),
    as_json: bool = JSON_SUMMARY,
    allow_crossings: bool = ALLOW_CROSSINGS,
) -> None:
    """Run the main job: bundled garment -> seamed, meshed pieces -> dressed on the default avatar.

    With --garmentcode and --body: a GarmentCode pattern wrapped around a GarmentCode body, in
    jersey knit (docs/dressing.md, "GarmentCode patterns")."""
    from efabric.demo import run_demo, run_garmentcode_demo
    from efabric.errors import ConfigError

    if (garmentcode is None) != (body is None):
        raise ConfigError("--garmentcode and --body go together",
                          item="--body" if body is None else "--garmentcode")
    _check_demo_options(out, duration, lift)
    with _simulating(duration, "demo") as tick:
        if garmentcode is None:
            summary = run_demo(garment.value, str(out), duration, progress=tick)
        else:
            summary = run_garmentcode_demo(garmentcode, body, str(out), duration, lift=lift, progress=tick)
    _report(summary, out, as_json, allow_crossings, garmentcode, pattern_png=garmentcode is None)


def _check_demo_options(out: Path, duration: float, lift: float) -> None:
    """The demo's own options, before anything is read or written: a finite --duration (the scene's
    bounds are checked by run_demo before out/ exists), a finite --lift, and an OUT that can be a folder."""
    import math

    from efabric.errors import ConfigError

    if not math.isfinite(duration) or duration <= 0:
        raise ConfigError(f"must be a finite number of seconds above 0, not {duration}", item="--duration")
    if not math.isfinite(lift):
        raise ConfigError(f"must be a finite height in metres, not {lift}", item="--lift")
    if out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", path=out)


def simulate(
    scene_file: Path = typer.Argument(..., help="Scene configuration TOML (see docs/formats.md)."),
    out: Path = typer.Option(Path("out"), "-o", "--out", help="Folder for the trajectory, picture, summary."),
    as_json: bool = JSON_SUMMARY,
    max_steps: int = typer.Option(2_000_000, "--max-steps", min=1,
                                  help="Refuse a run of more solver steps (duration / time step)."),
    max_frames: int = typer.Option(100_000, "--max-frames", min=1,
                                   help="Refuse a run of more frames (duration x frame rate)."),
    max_trajectory_gb: float = typer.Option(2.0, "--max-trajectory-gb", min=0.0,
                                            help="Refuse a run whose trajectory would be larger, GB."),
    max_memory_gb: float = typer.Option(16.0, "--max-memory-gb", min=0.0,
                                        help="Refuse a run estimated to need more memory, GB."),
    write_placement: Path | None = typer.Option(
        None, "--write-placement", help="Write every piece's placement, in the scene's \\[placement] "
        "syntax, to this file (before the run)."),
    allow_crossings: bool = ALLOW_CROSSINGS,
) -> None:
    """Run a scene: dress its garment on its avatar, write the trajectory and a summary.

    Everything is checked before OUT is touched: settings, materials, garment, avatar, fixed
    vertices, and the run's estimated steps, frames, trajectory size and memory against the limits
    (docs/reliability.md)."""
    from efabric.errors import ConfigError
    from efabric.garment.job import (
        GB,
        RunLimits,
        check_scene,
        run_dressing,
        scene_avatar,
        scene_garment,
        scene_placements,
    )
    from efabric.garment.placement import placement_toml
    from efabric.garment.scene import load_scene
    from efabric.io.outputs import atomic_file

    scene = load_scene(scene_file)
    base = scene_file.resolve().parent
    limits = RunLimits(max_steps, max_frames, max_trajectory_gb * GB, max_memory_gb * GB)
    try:
        check_scene(scene, base, limits)
        with _simulating(scene.simulation.duration, f"simulate {scene_file.stem}") as tick:
            garment = scene_garment(scene, base)
            avatar = scene_avatar(scene, base)
            placements = scene_placements(scene, garment, avatar)
            if write_placement is not None:
                with atomic_file(write_placement, "w") as fh:
                    fh.write(placement_toml(placements))
            summary = run_dressing(garment, avatar, scene, out, placements=placements, progress=tick,
                                   label=scene_file.stem, base=base, limits=limits)
    except ConfigError as err:
        if err.path is not None:
            raise
        raise ConfigError(err.problem, path=scene_file, item=err.item) from None
    _report(summary, out, as_json, allow_crossings, scene_file)


def register(app: typer.Typer) -> None:
    """Add the `simulate` and `demo` commands to the main app."""
    app.command()(simulate)
    app.command()(demo)
