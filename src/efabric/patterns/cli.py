"""Command line for the pattern pipeline: pattern import/copy/mirror/delete/rename, seam, mesh."""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import typer

from efabric.errors import PatternError
from efabric.patterns.mesh import mesh_piece, mesh_quality
from efabric.patterns.operations import copy_piece, delete_piece, mirror_piece, rename_piece
from efabric.patterns.pieces import Pattern
from efabric.patterns.plot import save_pattern_png
from efabric.patterns.project import (
    GarmentProject,
    MeshSettings,
    Operation,
    ProjectFile,
    RegulariseSettings,
    load_project,
    save_project,
    validated,
)
from efabric.patterns.regularise import regularise_pattern
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seams import (
    BoundaryRange,
    Seam,
    check_seams,
    range_length,
    resample_seam,
    set_belt_points,
)

pattern_app = typer.Typer(
    help="Import cutting patterns into a project folder and edit its pieces.", no_args_is_help=True
)
seam_app = typer.Typer(help="Seams and belt/sleeve points of a project folder.", no_args_is_help=True)

DIR_ARG = typer.Argument(..., help="Project folder (garment.toml, per-piece .poly, garment.seam).")
JSON_OPT = typer.Option(False, "--json", help="Print the figures as JSON.")

DEFAULT_SPACING = 0.02  # m, when neither --points-per-side nor --spacing is given


def pieces_summary(pattern: Pattern) -> list[dict]:
    """Per-piece figures: name, area m^2, perimeter m, outline vertices, holes, grain angle deg, quantity."""
    return [
        {
            "name": p.name,
            "area_m2": p.area,
            "perimeter_m": p.perimeter,
            "vertices": len(p.outline),
            "holes": len(p.holes),
            "grain_deg": p.grain_deg,
            "quantity": p.quantity,
        }
        for p in pattern.pieces
    ]


def _emit(as_json: bool, data: dict, lines: list[str]) -> None:
    typer.echo(json.dumps(data, indent=2) if as_json else "\n".join(lines))


def _piece_lines(pattern: Pattern) -> list[str]:
    return [
        f"{d['name']}: {d['vertices']} vertices, {d['holes']} holes, {d['area_m2']:.4f} m2, "
        f"perimeter {d['perimeter_m']:.3f} m, grain {d['grain_deg']:.1f} deg, x{d['quantity']}"
        for d in pieces_summary(pattern)
    ]


def read_pattern_file(path: Path, units: str | None, size: str | None) -> tuple[Pattern, list[Seam]]:
    """Pieces and seams of a .dxf (no seams) or GarmentCode .json (stitches become seams)."""
    if not path.is_file():
        raise PatternError("no such file", path=path)
    suffix = path.suffix.lower()
    if suffix == ".dxf":
        from efabric.patterns.dxf import read_dxf

        return read_dxf(path, units=units, size=size), []
    if suffix == ".json":
        from efabric.patterns.garmentcode import read_garmentcode

        return read_garmentcode(path)
    raise PatternError(f"unknown pattern file type {suffix!r}: use .dxf or .json", path=path)


@pattern_app.command("import")
def import_command(
    file: Path = typer.Argument(..., help="A DXF (AAMA/ASTM or generic) or GarmentCode JSON pattern."),
    out: Path = typer.Option(..., "-o", "--out", help="Project folder to create (or replace)."),
    units: str | None = typer.Option(None, help="DXF units when the file does not say: mm, cm, m, inch."),
    size: str | None = typer.Option(
        None, help="Size to take from a multi-size AAMA/ASTM file (default: base)."
    ),
    seams: Path | None = typer.Option(
        None, help="A .seam file whose indices refer to the imported outlines."
    ),
    corner_angle: float = typer.Option(30.0, help="Turning angle (deg) at which an outline side ends."),
    points_per_side: int | None = typer.Option(None, help="New points between the ends of each side."),
    spacing: float | None = typer.Option(
        None, help=f"Target point spacing along sides, m (default {DEFAULT_SPACING})."
    ),
    grading: float = typer.Option(
        1.5, help="With --spacing: largest spacing growth per segment next to a shorter side (<= 1: even)."
    ),
    as_json: bool = JSON_OPT,
) -> None:
    """Import a pattern, regularise its outlines and write a project folder (all files or none)."""
    if points_per_side is not None and spacing is not None:
        raise PatternError("give --points-per-side or --spacing, not both")
    if points_per_side is None and spacing is None:
        spacing = DEFAULT_SPACING
    pattern, found = read_pattern_file(file, units, size)
    if seams is not None:
        seam_data = read_seam_file(seams)
        found = found + seam_data.seams
        for piece, points in seam_data.belt.items():
            pattern = set_belt_points(pattern, piece, points)
    pattern, found = regularise_pattern(
        pattern, found, corner_angle, points_per_side, spacing, grading or None
    )
    settings = validated(
        RegulariseSettings,
        corner_angle=corner_angle,
        points_per_side=points_per_side,
        spacing=spacing,
        grading=grading,
    )
    config = ProjectFile(source=str(file), units=units or "", size=size or "", regularise=settings)
    save_project(out, GarmentProject(config, pattern, found))
    _emit(as_json, {"pieces": pieces_summary(pattern), "seams": len(found)}, _piece_lines(pattern))


def _edit(directory: Path, change: Callable[[GarmentProject], None]) -> GarmentProject:
    """Load the project, apply `change(project)` and save it back (nothing written if it raises)."""
    project = load_project(directory)
    change(project)
    save_project(directory, project)
    return project


def _edit_pieces(directory: Path, change: Callable[[GarmentProject], None], as_json: bool) -> None:
    """`_edit`, then print the pieces' figures."""
    project = _edit(directory, change)
    _emit(as_json, {"pieces": pieces_summary(project.pattern)}, _piece_lines(project.pattern))


def _inherit_material(project: GarmentProject, piece: str, new: str) -> None:
    """Give piece `new` (a copy or mirror image of `piece`) the same material name."""
    source = next((e for e in project.config.pieces if e.name == piece), None)
    if source is not None:
        entry = source.model_copy(update={"name": new})
        project.config = project.config.model_copy(update={"pieces": [*project.config.pieces, entry]})


def _record(project: GarmentProject, **op: str) -> None:
    project.config = project.config.model_copy(
        update={"operations": [*project.config.operations, Operation(**op)]}
    )


@pattern_app.command("copy")
def copy_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to copy."),
    new: str = typer.Argument(..., help="Name of the copy."),
    as_json: bool = JSON_OPT,
) -> None:
    """Add a copy of a piece with its material (its seams are not copied)."""

    def change(project: GarmentProject) -> None:
        project.pattern = copy_piece(project.pattern, piece, new)
        _inherit_material(project, piece, new)
        _record(project, op="copy", piece=piece, new=new)

    _edit_pieces(directory, change, as_json)


@pattern_app.command("mirror")
def mirror_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to mirror."),
    new: str | None = typer.Option(None, "--as", help="Add the mirror image as a new piece of this name."),
    about: str = typer.Option(
        "grain", help="Line to mirror about: grain (grain line) or mirror (mirror line)."
    ),
    as_json: bool = JSON_OPT,
) -> None:
    """Mirror a piece in place (its seams follow) or into a new piece with --as."""

    def change(project: GarmentProject) -> None:
        project.pattern, project.seams = mirror_piece(project.pattern, project.seams, piece, about, new)
        if new is None:
            project.meshes.pop(piece, None)
        else:
            _inherit_material(project, piece, new)
        _record(project, op="mirror", piece=piece, new=new or "", about=about)

    _edit_pieces(directory, change, as_json)


@pattern_app.command("delete")
def delete_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to delete, with the seams that touch it."),
    as_json: bool = JSON_OPT,
) -> None:
    """Delete a piece and its seams (pockets, button holes ...)."""

    def change(project: GarmentProject) -> None:
        project.pattern, project.seams = delete_piece(project.pattern, project.seams, piece)
        project.meshes.pop(piece, None)
        _record(project, op="delete", piece=piece)

    _edit_pieces(directory, change, as_json)


@pattern_app.command("rename")
def rename_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Current name."),
    new: str = typer.Argument(..., help="New name."),
    as_json: bool = JSON_OPT,
) -> None:
    """Rename a piece; its seams, mesh and material follow."""

    def change(project: GarmentProject) -> None:
        project.pattern, project.seams = rename_piece(project.pattern, project.seams, piece, new)
        if piece in project.meshes:
            project.meshes[new] = replace(project.meshes.pop(piece), name=new)
        entries = [
            e.model_copy(update={"name": new}) if e.name == piece else e for e in project.config.pieces
        ]
        project.config = project.config.model_copy(update={"pieces": entries})
        _record(project, op="rename", piece=piece, new=new)

    _edit_pieces(directory, change, as_json)


@pattern_app.command("plot")
def plot_command(
    directory: Path = DIR_ARG,
    out: Path = typer.Option(..., "-o", "--out", help="PNG file to write."),
    as_json: bool = JSON_OPT,
) -> None:
    """Draw the project's pieces (meshes where meshed), grain arrows, seams and belt points as a PNG."""
    project = load_project(directory)
    if out.suffix.lower() != ".png":
        raise PatternError("the picture is written as PNG: give a .png file", path=out)
    title = f"{directory.name}: {len(project.pattern.pieces)} pieces, {len(project.seams)} seams"
    save_pattern_png(out, project.pattern, project.meshes, project.seams, title=title)
    data = {"png": str(out), "pieces": len(project.pattern.pieces), "seams": len(project.seams)}
    _emit(as_json, data, [f"wrote {out}"])


RANGE_HELP = (
    "PIECE:START-END walks outline vertices START to END by increasing index (wrapping);"
    " PIECE:START-END:rev walks by decreasing index."
)


def parse_range(text: str) -> BoundaryRange:
    """`PIECE:START-END` (increasing index) or `PIECE:START-END:rev` (decreasing) -> BoundaryRange."""
    direction = 1
    body = text
    if body.endswith(":rev"):
        direction, body = -1, body[: -len(":rev")]
    piece, _, span = body.rpartition(":")
    m = re.fullmatch(r"(\d+)-(\d+)", span)
    if not piece or m is None:
        raise PatternError(f"range {text!r} is not PIECE:START-END or PIECE:START-END:rev")
    return BoundaryRange(piece, int(m.group(1)), int(m.group(2)), direction)


@seam_app.command("add")
def seam_add_command(
    directory: Path = DIR_ARG,
    a: str = typer.Option(..., "--a", help=RANGE_HELP),
    b: str = typer.Option(..., "--b", help="The range sewn to --a, vertex k to vertex k; same notation."),
    name: str = typer.Option("", help="Seam name (default: seam<k>)."),
    resample: bool = typer.Option(False, help="Insert points so both ranges have the same vertex count."),
    length_tolerance: float = typer.Option(0.02, help="Relative length difference reported as a warning."),
    as_json: bool = JSON_OPT,
) -> None:
    """Add a seam between two boundary ranges (errors: missing piece, bad range, overlap, unequal counts)."""
    found: list = []

    def change(project: GarmentProject) -> None:
        seam = Seam(parse_range(a), parse_range(b), name or f"seam{len(project.seams)}")
        if seam.name in {s.name for s in project.seams}:
            raise PatternError("a seam of this name exists already", item=seam.name)
        seams = [*project.seams, seam]
        problems = [p for p in check_seams(project.pattern, seams, length_tolerance) if p.seam == seam.name]
        fatal = [
            p
            for p in problems
            if p.kind in ("missing", "range", "overlap") or (p.kind == "count" and not resample)
        ]
        if fatal:
            hint = " (use --resample)" if fatal[0].kind == "count" else ""
            raise PatternError(fatal[0].message + hint, item=f"seam {seam.name}")
        if resample:
            project.pattern, seams = resample_seam(project.pattern, seams, len(seams) - 1)
            for r in (seam.a, seam.b):
                project.meshes.pop(r.piece, None)
        project.seams = seams
        found.extend(p for p in check_seams(project.pattern, seams, length_tolerance) if p.seam == seam.name)

    project = _edit(directory, change)
    seam = project.seams[-1]
    pa, pb = project.pattern.piece(seam.a.piece), project.pattern.piece(seam.b.piece)
    data = {
        "name": seam.name,
        "a": [seam.a.piece, seam.a.start, seam.a.end, seam.a.direction],
        "b": [seam.b.piece, seam.b.start, seam.b.end, seam.b.direction],
        "vertices": len(seam.a.indices(len(pa.outline))),
        "length_a_m": range_length(pa, seam.a),
        "length_b_m": range_length(pb, seam.b),
        "warnings": [p.message for p in found],
    }
    la, lb = data["length_a_m"], data["length_b_m"]
    lines = [f"{seam.name}: {data['vertices']} vertex pairs, {la:.4f} m / {lb:.4f} m"]
    _emit(as_json, data, lines + [f"warning: {w}" for w in data["warnings"]])


@seam_app.command("belt")
def seam_belt_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece whose belt/sleeve points to set."),
    indices: list[int] = typer.Argument(
        None, help="Outline vertex indices held on the avatar (none clears)."
    ),
    as_json: bool = JSON_OPT,
) -> None:
    """Set a piece's belt/sleeve points: outline vertices that stay on the avatar once they touch it."""

    def change(project: GarmentProject) -> None:
        project.pattern = set_belt_points(project.pattern, piece, tuple(indices or ()))

    project = _edit(directory, change)
    points = list(project.pattern.piece(piece).belt_points)
    _emit(as_json, {"piece": piece, "belt_points": points}, [f"{piece}: belt points {points}"])


@seam_app.command("check")
def seam_check_command(
    directory: Path = DIR_ARG,
    length_tolerance: float = typer.Option(
        0.02, help="Largest relative length difference of a seam's ranges."
    ),
    as_json: bool = JSON_OPT,
) -> None:
    """Check every seam; exit status 1 when problems are found."""
    project = load_project(directory)
    problems = check_seams(project.pattern, project.seams, length_tolerance)
    data = {
        "seams": len(project.seams),
        "problems": [{"seam": p.seam, "kind": p.kind, "message": p.message} for p in problems],
    }
    lines = [f"{len(project.seams)} seams, {len(problems)} problems"]
    _emit(as_json, data, lines + [f"{p.seam}: {p.kind}: {p.message}" for p in problems])
    if problems:
        sys.exit(1)  # typer.Exit would be swallowed by efabric.cli.main's standalone_mode=False


def _mesh_line(r: dict) -> str:
    angle = "-" if r["min_angle_deg"] is None else f"{r['min_angle_deg']:.2f}"
    return (
        f"{r['name']}: {r['nodes']} nodes, {r['triangles']} triangles, min angle {angle} deg, "
        f"{r['sharp_corner_triangles']} at sharp corners, {r['below_bound_triangles']} others below bound, "
        f"boundary {'kept' if r['boundary_preserved'] else 'CHANGED'}"
    )


def mesh_command(
    directory: Path = DIR_ARG,
    min_angle: float = typer.Option(28.0, help="Smallest triangle angle, deg (Triangle's -q; at most 34)."),
    edge_length: float | None = typer.Option(
        None, help="Target edge length, m (default: the import spacing)."
    ),
    max_area: float | None = typer.Option(None, help="Largest triangle area, m^2."),
    as_json: bool = JSON_OPT,
) -> None:
    """Triangulate every piece (boundary vertices kept exactly) and write .1.node/.1.ele/.1.poly."""
    rows: list[dict] = []

    def change(project: GarmentProject) -> None:
        length = edge_length
        if length is None and max_area is None:
            length = project.config.regularise.spacing
        for piece in project.pattern.pieces:
            mesh = mesh_piece(piece, min_angle, max_area, length)
            q = mesh_quality(mesh, piece, min_angle)
            project.meshes[piece.name] = mesh
            rows.append(
                {
                    "name": piece.name,
                    "nodes": len(mesh.vertices),
                    "triangles": len(mesh.triangles),
                    "min_angle_deg": q.min_angle_deg,
                    "sharp_corner_triangles": q.sharp_corner_triangles,
                    "below_bound_triangles": q.below_bound_triangles,
                    "boundary_preserved": q.boundary_preserved,
                    "area_relative_error": q.area_relative_error,
                }
            )
        settings = validated(MeshSettings, min_angle=min_angle, max_area=max_area, edge_length=length)
        project.config = project.config.model_copy(update={"mesh": settings})

    _edit(directory, change)
    _emit(as_json, {"pieces": rows}, [_mesh_line(r) for r in rows])


def register(app: typer.Typer) -> None:
    """Add the `pattern` and `seam` groups and the `mesh` command to the main app."""
    app.add_typer(pattern_app, name="pattern")
    app.add_typer(seam_app, name="seam")
    app.command("mesh")(mesh_command)
