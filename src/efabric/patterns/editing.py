"""Operations on a project folder, each one transaction: load, change, save (nothing written on error).

These are what `efabric pattern` / `seam` / `mesh` do; the command line only parses and prints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from efabric.errors import PatternError
from efabric.patterns.mesh import mesh_piece, mesh_quality
from efabric.patterns.operations import copy_piece, delete_piece, mirror_piece, rename_piece
from efabric.patterns.pieces import Pattern
from efabric.patterns.pipeline import import_pattern
from efabric.patterns.project import (
    GarmentProject,
    MeshSettings,
    Operation,
    ProjectFile,
    RegulariseSettings,
    load_project,
    owned_files,
    save_project,
    validated,
)
from efabric.patterns.seams import (
    BoundaryRange,
    Seam,
    SeamProblem,
    check_seams,
    resample_seam,
    seam_label,
    set_belt_points,
)

DEFAULT_SPACING = 0.02  # m, when neither points_per_side nor spacing is given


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


def project_files(directory: str | Path, config: ProjectFile) -> list[Path]:
    """The files of a saved project, sorted."""
    return sorted(Path(directory) / name for name in owned_files(config))


def import_project(
    file: Path,
    out: Path,
    *,
    units: str | None = None,
    size: str | None = None,
    seams: Path | None = None,
    corner_angle: float = 30.0,
    points_per_side: int | None = None,
    spacing: float | None = None,
    grading: float = 1.5,
    unfold: str | None = None,
) -> tuple[GarmentProject, list[Path]]:
    """Import a pattern file (and a .seam file whose indices refer to its outlines), regularise its
    outlines and write the project folder `out` (all files or none); the project and its files.

    `unfold` ("mirror" or an internal line's name): first unfold every piece that has such a line
    on its outline (`unfold.unfold_pieces`), recorded in the project's operations."""
    if points_per_side is not None and spacing is not None:
        raise PatternError("give --points-per-side or --spacing, not both")
    if points_per_side is None and spacing is None:
        spacing = DEFAULT_SPACING
    pattern, found, report = import_pattern(file, seams, units=units, size=size, unfold=unfold,
                                            corner_angle=corner_angle, points_per_side=points_per_side,
                                            spacing=spacing, grading=grading or None)
    settings = validated(
        RegulariseSettings,
        corner_angle=corner_angle,
        points_per_side=points_per_side,
        spacing=spacing,
        grading=grading,
    )
    config = ProjectFile(source=str(file), units=units or "", size=size or "", regularise=settings)
    project = GarmentProject(config, pattern, found)
    if report is not None:
        from efabric.patterns.unfold import record_unfolds

        record_unfolds(project, report)
    return project, project_files(out, save_project(out, project))


def edit_project(
    directory: str | Path, change: Callable[[GarmentProject], None]
) -> tuple[GarmentProject, list[Path]]:
    """Load the project, apply `change(project)` and save it back (nothing written if it raises);
    the project and its files."""
    project = load_project(directory)
    change(project)
    return project, project_files(directory, save_project(directory, project))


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


def copy_project_piece(project: GarmentProject, piece: str, new: str) -> None:
    """Add a copy of a piece with its material (its seams are not copied)."""
    project.pattern = copy_piece(project.pattern, piece, new)
    _inherit_material(project, piece, new)
    _record(project, op="copy", piece=piece, new=new)


def mirror_project_piece(project: GarmentProject, piece: str, about: str = "grain", new: str | None = None
                         ) -> None:
    """Mirror a piece in place (its seams follow, its mesh is dropped) or into a new piece `new`."""
    project.pattern, project.seams = mirror_piece(project.pattern, project.seams, piece, about, new)
    if new is None:
        project.meshes.pop(piece, None)
    else:
        _inherit_material(project, piece, new)
    _record(project, op="mirror", piece=piece, new=new or "", about=about)


def delete_project_piece(project: GarmentProject, piece: str) -> None:
    """Delete a piece with its seams and mesh."""
    project.pattern, project.seams = delete_piece(project.pattern, project.seams, piece)
    project.meshes.pop(piece, None)
    _record(project, op="delete", piece=piece)


def rename_project_piece(project: GarmentProject, piece: str, new: str) -> None:
    """Rename a piece; its seams, mesh and material follow."""
    project.pattern, project.seams = rename_piece(project.pattern, project.seams, piece, new)
    if piece in project.meshes:
        project.meshes[new] = replace(project.meshes.pop(piece), name=new)
    entries = [e.model_copy(update={"name": new}) if e.name == piece else e for e in project.config.pieces]
    project.config = project.config.model_copy(update={"pieces": entries})
    _record(project, op="rename", piece=piece, new=new)


def add_project_seam(
    project: GarmentProject,
    a: BoundaryRange,
    b: BoundaryRange,
    name: str = "",
    *,
    resample: bool = False,
    length_tolerance: float = 0.02,
) -> list[SeamProblem]:
    """Add a seam (missing piece, bad range, overlap or unequal counts without `resample` raise);
    with `resample`, points are inserted so both ranges have the same count. The remaining
    warnings (lengths) of the new seam."""
    seam = Seam(a, b, name or f"seam{len(project.seams)}")
    if seam.name in {s.name for s in project.seams}:
        raise PatternError("a seam of this name exists already", item=seam.name)
    seams = [*project.seams, seam]
    problems = [p for p in check_seams(project.pattern, seams, length_tolerance) if p.seam == seam.name]
    fatal = [p for p in problems
             if p.kind in ("missing", "range", "overlap") or (p.kind == "count" and not resample)]
    if fatal:
        hint = " (use --resample)" if fatal[0].kind == "count" else ""
        raise PatternError(fatal[0].message + hint, item=f"seam {seam.name}")
    if resample:
        project.pattern, seams = resample_seam(project.pattern, seams, len(seams) - 1)
        for r in (seam.a, seam.b):
            project.meshes.pop(r.piece, None)
    project.seams = seams
    return [p for p in check_seams(project.pattern, seams, length_tolerance) if p.seam == seam.name]


def set_project_belt(project: GarmentProject, piece: str, indices: tuple[int, ...]) -> None:
    """Set a piece's belt/sleeve points (outline vertex indices; none clears)."""
    project.pattern = set_belt_points(project.pattern, piece, tuple(indices))


def mesh_project(project: GarmentProject, min_angle: float = 28.0, edge_length: float | None = None,
                 max_area: float | None = None) -> list[dict]:
    """Triangulate every piece (edges near `edge_length`, default the import spacing, unless only
    `max_area` is given); per-piece quality figures."""
    length = edge_length
    if length is None and max_area is None:
        length = project.config.regularise.spacing
    rows = []
    for piece in project.pattern.pieces:
        mesh = mesh_piece(piece, min_angle, max_area, length)
        q = mesh_quality(mesh, piece, min_angle)
        project.meshes[piece.name] = mesh
        rows.append({
            "name": piece.name,
            "nodes": len(mesh.vertices),
            "triangles": len(mesh.triangles),
            "min_angle_deg": q.min_angle_deg,
            "sharp_corner_triangles": q.sharp_corner_triangles,
            "below_bound_triangles": q.below_bound_triangles,
            "boundary_preserved": q.boundary_preserved,
            "area_relative_error": q.area_relative_error,
        })
    settings = validated(MeshSettings, min_angle=min_angle, max_area=max_area, edge_length=length)
    project.config = project.config.model_copy(update={"mesh": settings})
    return rows


def seam_rows(project: GarmentProject) -> list[dict]:
    """Every seam of the project: name, both ranges (`PIECE:START-END[:rev]`), vertex counts and
    lengths in m."""
    from efabric.patterns.seams import format_range, range_length

    rows = []
    names = set(project.pattern.names())
    for k, seam in enumerate(project.seams):
        row: dict = {"name": seam_label(project.seams, k)}
        for side, r in (("a", seam.a), ("b", seam.b)):
            row[side] = format_range(r)
            if r.piece in names:
                piece = project.pattern.piece(r.piece)
                row[f"vertices_{side}"] = len(r.indices(len(piece.outline)))
                row[f"length_{side}_m"] = range_length(piece, r)
            else:
                row[f"vertices_{side}"] = None
                row[f"length_{side}_m"] = None
        rows.append(row)
    return rows


def delete_project_seams(project: GarmentProject, names: list[str]) -> None:
    """Remove the seams of these names (unnamed seams are `#k`); an unknown name raises, naming the
    known ones, and nothing is removed."""
    labels = [seam_label(project.seams, k) for k in range(len(project.seams))]
    unknown = [n for n in names if n not in labels]
    if unknown:
        known = ", ".join(labels) if labels else "none"
        raise PatternError(f"no seam of this name (the project's seams: {known})", item=unknown[0])
    drop = set(names)
    project.seams = [s for k, s in enumerate(project.seams) if labels[k] not in drop]


def add_project_seams(project: GarmentProject, seams: list[Seam], *, resample: bool = False,
                      length_tolerance: float = 0.02) -> list[SeamProblem]:
    """Add several seams at once, all or none (the checks of `add_project_seam` on all of them
    together); with `resample`, each new seam is resampled in turn and every seam renumbered, so
    the indices of all refer to the outlines as they were. The warnings (lengths) of the new seams."""
    start = len(project.seams)
    names = {s.name for s in project.seams}
    new = []
    for k, s in enumerate(seams):
        seam = Seam(s.a, s.b, s.name or f"seam{start + k}")
        if seam.name in names:
            raise PatternError("a seam of this name exists already", item=seam.name)
        names.add(seam.name)
        new.append(seam)
    every = [*project.seams, *new]
    labels = {s.name for s in new}
    problems = [p for p in check_seams(project.pattern, every, length_tolerance) if p.seam in labels]
    fatal = [p for p in problems
             if p.kind in ("missing", "range", "overlap") or (p.kind == "count" and not resample)]
    if fatal:
        hint = " (use --resample)" if fatal[0].kind == "count" else ""
        raise PatternError(fatal[0].message + hint, item=f"seam {fatal[0].seam}")
    pattern = project.pattern
    if resample:
        for k in range(start, len(every)):
            resampled, every = resample_seam(pattern, every, k)
            for piece in resampled.pieces:
                if piece is not next(p for p in pattern.pieces if p.name == piece.name):
                    project.meshes.pop(piece.name, None)
            pattern = resampled
    project.pattern, project.seams = pattern, every
    return [p for p in check_seams(pattern, every, length_tolerance) if p.seam in labels]
