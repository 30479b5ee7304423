"""`efabric pattern`, `efabric seam` and `efabric mesh`: the pattern pipeline on a project folder."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import numpy as np
import typer

from efabric.cli.output import JSON_OPT, check_output_file, emit, table

pattern_app = typer.Typer(
    help="Import cutting patterns into a project folder and edit its pieces.", no_args_is_help=True
)
seam_app = typer.Typer(help="Seams and belt/sleeve points of a project folder.", no_args_is_help=True)

DIR_ARG = typer.Argument(..., help="Project folder (garment.toml, per-piece .poly, garment.seam).")
RANGE_HELP = (
    "PIECE:START-END walks outline vertices START to END by increasing index (wrapping);"
    " PIECE:START-END:rev walks by decreasing index."
)


class Units(StrEnum):
    mm = "mm"
    cm = "cm"
    m = "m"
    inch = "inch"
    ft = "ft"


class MirrorLine(StrEnum):
    grain = "grain"
    mirror = "mirror"


def _pieces(project, files: list[Path], as_json: bool, **extra) -> None:
    """Print the project's pieces: a table, or JSON {"pieces": [...], **extra, "files": [...]}."""
    from efabric.patterns.editing import pieces_summary

    rows = pieces_summary(project.pattern)
    if as_json:
        emit({"pieces": rows, **extra}, True, files=files)
        return
    table([(r["name"], r["vertices"], r["holes"], f"{r['area_m2']:.4f}", f"{r['perimeter_m']:.3f}",
            f"{r['grain_deg']:.1f}", r["quantity"]) for r in rows],
          ("piece", "vertices", "holes", "area m2", "perimeter m", "grain deg", "quantity"),
          right=("vertices", "holes", "area m2", "perimeter m", "grain deg", "quantity"))
    emit({}, False, [f"{k}: {v}" for k, v in extra.items()], files=files)


@pattern_app.command("import")
def import_command(
    file: Path = typer.Argument(..., help="A DXF (AAMA/ASTM or generic) or GarmentCode JSON pattern."),
    out: Path = typer.Option(..., "-o", "--out", help="Project folder to create (or replace)."),
    units: Units | None = typer.Option(None, help="DXF units when the file does not say."),
    size: str | None = typer.Option(None, help="Size to take from a multi-size AAMA/ASTM file "
                                    "(default: base)."),
    seams: Path | None = typer.Option(None, help="A .seam file whose indices refer to the imported "
                                      "outlines."),
    corner_angle: float = typer.Option(30.0, help="Turning angle (deg) at which an outline side ends."),
    points_per_side: int | None = typer.Option(None, help="New points between the ends of each side."),
    spacing: float | None = typer.Option(None, help="Target point spacing along sides, m (default 0.02)."),
    grading: float = typer.Option(
        1.5, help="With --spacing: largest spacing growth per segment next to a shorter side (<= 1: even)."
    ),
    unfold: bool = typer.Option(False, help="Unfold every half piece whose mirror line (or --unfold-line) "
                                "lies on its outline."),
    unfold_line: str | None = typer.Option(None, help="With --unfold: unfold about the internal lines of "
                                           "this name instead of the mirror lines (implies --unfold)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Import a pattern, regularise its outlines and write a project folder (all files or none)."""
    from efabric.patterns.editing import import_project

    line = unfold_line or ("mirror" if unfold else None)
    project, files = import_project(
        file, out, units=units.value if units else None, size=size, seams=seams, corner_angle=corner_angle,
        points_per_side=points_per_side, spacing=spacing, grading=grading, unfold=line)
    extra = {}
    if line is not None:
        extra["unfolded"] = [op.piece for op in project.config.operations if op.op == "unfold"]
    _pieces(project, files, as_json, seams=len(project.seams), **extra)


@pattern_app.command("copy")
def copy_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to copy."),
    new: str = typer.Argument(..., help="Name of the copy."),
    as_json: bool = JSON_OPT,
) -> None:
    """Add a copy of a piece with its material (its seams are not copied)."""
    from efabric.patterns.editing import copy_project_piece, edit_project

    _pieces(*edit_project(directory, lambda p: copy_project_piece(p, piece, new)), as_json)


@pattern_app.command("mirror")
def mirror_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to mirror."),
    new: str | None = typer.Option(None, "--as", help="Add the mirror image as a new piece of this name."),
    about: MirrorLine = typer.Option(MirrorLine.grain, help="Line to mirror about: the grain or mirror "
                                     "line."),
    as_json: bool = JSON_OPT,
) -> None:
    """Mirror a piece in place (its seams follow) or into a new piece with --as."""
    from efabric.patterns.editing import edit_project, mirror_project_piece

    _pieces(*edit_project(directory, lambda p: mirror_project_piece(p, piece, about.value, new)), as_json)


@pattern_app.command("unfold")
def unfold_command(
    directory: Path = DIR_ARG,
    pieces: list[str] = typer.Argument(..., help="Half pieces to unfold (seams between pieces unfolded "
                                       "together get mirror-image twins)."),
    line: str = typer.Option("mirror", help="Fold line: 'mirror' (the DXF mirror line) or the name of an "
                             "internal line (read from the project's source file)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Unfold half pieces about their fold line: outline, notches and internal lines mirrored, seams kept."""
    from efabric.patterns.editing import edit_project
    from efabric.patterns.unfold import unfold_project_pieces

    found = []
    project, files = edit_project(
        directory, lambda p: found.append(unfold_project_pieces(p, list(pieces), line, directory)))
    _pieces(project, files, as_json, unfolded=list(found[0].unfolded), twin_seams=found[0].twins)


@pattern_app.command("delete")
def delete_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece to delete, with the seams that touch it."),
    as_json: bool = JSON_OPT,
) -> None:
    """Delete a piece and its seams (pockets, button holes ...)."""
    from efabric.patterns.editing import delete_project_piece, edit_project

    _pieces(*edit_project(directory, lambda p: delete_project_piece(p, piece)), as_json)


@pattern_app.command("rename")
def rename_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Current name."),
    new: str = typer.Argument(..., help="New name."),
    as_json: bool = JSON_OPT,
) -> None:
    """Rename a piece; its seams, mesh and material follow."""
    from efabric.patterns.editing import edit_project, rename_project_piece

    _pieces(*edit_project(directory, lambda p: rename_project_piece(p, piece, new)), as_json)


@pattern_app.command("plot")
def plot_command(
    directory: Path = typer.Argument(..., help="Project folder, or a pattern file (DXF, GarmentCode JSON) "
                                     "drawn as read: the numbering of a scene's seams file."),
    out: Path = typer.Option(..., "-o", "--out", help="PNG file to write."),
    indices: bool = typer.Option(False, "--indices", help="Number the outline vertices (corners always, "
                                 "every k-th elsewhere) and draw the notches, to read seam ranges off."),
    units: Units | None = typer.Option(None, help="With a pattern file: DXF units when the file does "
                                       "not say."),
    size: str | None = typer.Option(None, help="With a pattern file: the size of a multi-size AAMA/ASTM "
                                    "file."),
    as_json: bool = JSON_OPT,
) -> None:
    """Draw the pieces (meshes where meshed), grain arrows, seams and belt points as a PNG."""
    from efabric.errors import PatternError
    from efabric.patterns.plot import save_pattern_png

    if out.suffix.lower() != ".png":
        raise PatternError("the picture is written as PNG: give a .png file", path=out)
    check_output_file(out)
    if directory.is_file():
        from efabric.patterns.pipeline import read_pattern_file

        pattern, seams = read_pattern_file(directory, units.value if units else None, size)
        meshes = {}
        notches = {p.name: np.asarray(p.notches, dtype=float).reshape(-1, 2) for p in pattern.pieces} \
            if indices else {}
    else:
        from efabric.patterns.project import load_project

        project = load_project(directory)
        pattern, seams, meshes, notches = project.pattern, project.seams, project.meshes, {}
        if indices:
            from efabric.patterns.seam_suggest import project_notches

            notches = {name: points for name, (points, _) in project_notches(project, directory).items()}
    title = f"{directory.name}: {len(pattern.pieces)} pieces, {len(seams)} seams"
    save_pattern_png(out, pattern, meshes, seams, title=title, indices=indices, notches=notches)
    data = {"png": str(out), "pieces": len(pattern.pieces), "seams": len(seams)}
    if indices:
        data["notches"] = sum(len(v) for v in notches.values())
    emit(data, as_json, [], files=[out])


@seam_app.command("add")
def seam_add_command(
    directory: Path = DIR_ARG,
    a: str | None = typer.Option(None, "--a", help=RANGE_HELP),
    b: str | None = typer.Option(None, "--b", help="The range sewn to --a, vertex k to vertex k; same "
                                 "notation."),
    name: str = typer.Option("", help="Seam name (default: seam<k>)."),
    from_file: Path | None = typer.Option(None, "--from", help="Add every seam (and belt line) of a .seam "
                                          "file whose indices refer to the project's outlines, e.g. one "
                                          "written by `seam suggest -o` and edited; instead of --a/--b."),
    resample: bool = typer.Option(False, help="Insert points so both ranges have the same vertex count."),
    length_tolerance: float = typer.Option(0.02, help="Relative length difference reported as a warning."),
    as_json: bool = JSON_OPT,
) -> None:
    """Add a seam between two boundary ranges (errors: missing piece, bad range, a range on outline
    edges another seam uses (two layers at most), unequal counts without --resample)."""
    from efabric.errors import PatternError
    from efabric.patterns.editing import add_project_seam, edit_project
    from efabric.patterns.seams import parse_range, range_length

    if from_file is not None:
        if a is not None or b is not None or name:
            raise PatternError("give --from FILE or --a/--b (and --name), not both")
        _add_from_file(directory, from_file, resample, length_tolerance, as_json)
        return
    if a is None or b is None:
        raise PatternError("give both --a and --b (or --from FILE)")
    found: list = []
    ra, rb = parse_range(a), parse_range(b)
    project, files = edit_project(directory, lambda p: found.extend(
        add_project_seam(p, ra, rb, name, resample=resample, length_tolerance=length_tolerance)))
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
    emit(data, as_json, lines + [f"warning: {w}" for w in data["warnings"]], files=files)


def _add_from_file(directory: Path, path: Path, resample: bool, length_tolerance: float, as_json: bool
                   ) -> None:
    from efabric.patterns.editing import add_project_seams, edit_project, set_project_belt
    from efabric.patterns.seam_file import read_seam_file

    data = read_seam_file(path)
    found: list = []

    def change(project) -> None:
        found.extend(add_project_seams(project, data.seams, resample=resample,
                                       length_tolerance=length_tolerance))
        for piece, points in data.belt.items():
            set_project_belt(project, piece, points)

    project, files = edit_project(directory, change)
    names = [s.name for s in data.seams]
    out = {"added": names, "seams": len(project.seams), "belt": {k: list(v) for k, v in data.belt.items()},
           "warnings": [f"{p.seam}: {p.message}" for p in found]}
    lines = [f"added {len(names)} seams ({', '.join(names) or 'none'}); the project has {len(project.seams)}"]
    emit(out, as_json, lines + [f"warning: {w}" for w in out["warnings"]], files=files)


@seam_app.command("list")
def seam_list_command(
    directory: Path = DIR_ARG,
    as_json: bool = JSON_OPT,
) -> None:
    """List every seam: its two ranges (PIECE:START-END[:rev]), vertex counts and lengths in m, and the
    belt/sleeve points of each piece."""
    from efabric.patterns.editing import seam_rows
    from efabric.patterns.project import load_project

    project = load_project(directory)
    rows = seam_rows(project)
    belt = {p.name: list(p.belt_points) for p in project.pattern.pieces if p.belt_points}
    if as_json:
        emit({"seams": rows, "belt": belt}, True)
        return

    def num(v, fmt):
        return "-" if v is None else format(v, fmt)

    table([(r["name"], r["a"], r["b"], f"{num(r['vertices_a'], 'd')} / {num(r['vertices_b'], 'd')}",
            num(r["length_a_m"], ".4f"), num(r["length_b_m"], ".4f")) for r in rows],
          ("seam", "a", "b", "vertices", "length a m", "length b m"),
          right=("vertices", "length a m", "length b m"))
    lines = [f"{len(rows)} seams"]
    lines += [f"belt {piece}: {' '.join(map(str, pts))}" for piece, pts in belt.items()]
    emit({}, False, lines)


@seam_app.command("delete")
def seam_delete_command(
    directory: Path = DIR_ARG,
    names: list[str] = typer.Argument(..., help="Seams to remove, by name (`seam list` shows them; an "
                                      "unnamed seam is #k)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Remove seams by name (all or none: an unknown name changes nothing)."""
    from efabric.patterns.editing import delete_project_seams, edit_project

    project, files = edit_project(directory, lambda p: delete_project_seams(p, list(names)))
    data = {"deleted": list(names), "seams": len(project.seams)}
    emit(data, as_json, [f"deleted {', '.join(names)}; {len(project.seams)} seams left"], files=files)


@seam_app.command("suggest")
def seam_suggest_command(
    directory: Path = DIR_ARG,
    out: Path | None = typer.Option(None, "-o", "--out", help="Write the suggestions as a .seam file to "
                                    "edit (then `seam add DIR --from FILE --resample`)."),
    tolerance: float = typer.Option(0.02, help="Relative length difference of two stretches sewn together."),
    abs_tolerance: float = typer.Option(0.005, help="Or this length difference, m, whichever is larger."),
    min_length: float = typer.Option(0.025, help="Shortest seam suggested, m."),
    add: bool = typer.Option(False, "--add", help="Add the suggestions to the project at once (ranges of "
                             "unequal vertex counts resampled)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Propose seams: stretches between corners of equal length, checked against the grain, piece
    names (front/back side and shoulder seams, sleeve to armhole, bands) and notches; none on edges
    the project's seams use. Each comes with a score and its reasons."""
    from efabric.patterns.project import load_project
    from efabric.patterns.seam_file import SeamFile, write_seam_file
    from efabric.patterns.seam_suggest import project_notches, suggest_seams
    from efabric.patterns.seams import format_range

    check_output_file(out, suffixes=(".seam",))
    project = load_project(directory)
    notches = {name: v for name, (_, v) in project_notches(project, directory).items()}
    found = suggest_seams(project.pattern, project.seams, notches, tolerance=tolerance,
                          abs_tolerance=abs_tolerance, min_length=min_length)
    files: list = []
    if out is not None:
        comments = {s.seam.name: f"score {s.score:.2f}: {'; '.join(s.reasons)}" for s in found}
        write_seam_file(out, SeamFile([s.seam for s in found]), comments)
        files.append(out)
    if add and found:
        from efabric.patterns.editing import add_project_seams, edit_project

        _, written = edit_project(directory, lambda p: add_project_seams(p, [s.seam for s in found],
                                                                         resample=True))
        files += written
    rows = [{"name": s.seam.name, "a": format_range(s.seam.a), "b": format_range(s.seam.b),
             "length_a_m": s.length_a, "length_b_m": s.length_b, "score": round(s.score, 3),
             "reasons": s.reasons} for s in found]
    if as_json:
        emit({"suggestions": rows, "added": bool(add and found)}, True, files=files)
        return
    table([(r["name"], r["a"], r["b"], f"{r['length_a_m']:.4f}", f"{r['length_b_m']:.4f}",
            f"{r['score']:.2f}", "; ".join(r["reasons"])) for r in rows],
          ("seam", "a", "b", "length a m", "length b m", "score", "reasons"),
          right=("length a m", "length b m", "score"))
    emit({}, False, [f"{len(rows)} seams suggested" + ("; added to the project" if add and rows else "")],
         files=files)


@seam_app.command("belt")
def seam_belt_command(
    directory: Path = DIR_ARG,
    piece: str = typer.Argument(..., help="Piece whose belt/sleeve points to set."),
    indices: list[int] = typer.Argument(None, help="Outline vertex indices held on the avatar (none "
                                        "clears)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Set a piece's belt/sleeve points: outline vertices that stay on the avatar once they touch it."""
    from efabric.patterns.editing import edit_project, set_project_belt

    project, files = edit_project(directory, lambda p: set_project_belt(p, piece, tuple(indices or ())))
    points = list(project.pattern.piece(piece).belt_points)
    emit({"piece": piece, "belt_points": points}, as_json, [f"{piece}: belt points {points}"], files=files)


@seam_app.command("check")
def seam_check_command(
    directory: Path = DIR_ARG,
    length_tolerance: float = typer.Option(0.02, help="Largest relative length difference of a seam's "
                                           "ranges."),
    as_json: bool = JSON_OPT,
) -> None:
    """Check every seam; exit status 1 when problems are found."""
    from efabric.patterns.project import load_project
    from efabric.patterns.seams import check_seams

    project = load_project(directory)
    problems = check_seams(project.pattern, project.seams, length_tolerance)
    data = {
        "seams": len(project.seams),
        "problems": [{"seam": p.seam, "kind": p.kind, "message": p.message} for p in problems],
    }
    lines = [f"{len(project.seams)} seams, {len(problems)} problems"]
    emit(data, as_json, lines + [f"{p.seam}: {p.kind}: {p.message}" for p in problems])
    if problems:
        raise typer.Exit(1)


def mesh_command(
    directory: Path = DIR_ARG,
    min_angle: float = typer.Option(28.0, help="Smallest triangle angle, deg (Triangle's -q; at most 34)."),
    edge_length: float | None = typer.Option(None, help="Target edge length, m (default: the import "
                                             "spacing)."),
    max_area: float | None = typer.Option(None, help="Largest triangle area, m^2."),
    as_json: bool = JSON_OPT,
) -> None:
    """Triangulate every piece (boundary vertices kept exactly) and write .1.node/.1.ele/.1.poly."""
    from efabric.patterns.editing import edit_project, mesh_project

    rows: list[dict] = []
    _, files = edit_project(directory,
                            lambda p: rows.extend(mesh_project(p, min_angle, edge_length, max_area)))
    if as_json:
        emit({"pieces": rows}, True, files=files)
        return
    numbers = ("nodes", "triangles", "min angle deg", "at sharp corners", "others below bound")
    table([(r["name"], r["nodes"], r["triangles"],
            "-" if r["min_angle_deg"] is None else f"{r['min_angle_deg']:.2f}", r["sharp_corner_triangles"],
            r["below_bound_triangles"], "kept" if r["boundary_preserved"] else "CHANGED") for r in rows],
          ("piece", *numbers, "boundary"), right=numbers)
    emit({}, False, [], files=files)


def register(app: typer.Typer) -> None:
    """Add the `pattern` and `seam` groups and the `mesh` command to the main app."""
    app.add_typer(pattern_app, name="pattern")
    app.add_typer(seam_app, name="seam")
    app.command("mesh")(mesh_command)
