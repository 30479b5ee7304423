"""The pre-simulation pipeline in one call: bundled garment -> regularised pieces, seams, meshes."""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.mesh import PieceMesh, mesh_piece
from efabric.patterns.operations import _with_pieces, delete_piece, mirror_piece, split_edge
from efabric.patterns.pieces import Pattern
from efabric.patterns.regularise import regularise_pattern
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seams import Seam, set_belt_points

if TYPE_CHECKING:
    from efabric.patterns.unfold import UnfoldReport

BUNDLED = ("skirt", "dress")


def bundled_garment_files(name: str) -> tuple[Path, Path]:
    """The bundled sample garment's DXF and .seam file (inside the installed package)."""
    if name not in BUNDLED:
        raise PatternError(f"no bundled garment {name!r} (choose {', '.join(BUNDLED)})")
    folder = resources.files("efabric") / "data" / "garments"
    return Path(str(folder / f"{name}.dxf")), Path(str(folder / f"{name}.seam"))


def read_pattern_files(files: str | Path | Sequence[str | Path], units: str | None = None,
                       size: str | None = None) -> tuple[Pattern, list[Seam]]:
    """Pieces and seams of one or more pattern files (`read_pattern_file`), joined in order; a piece
    name met twice is an error naming the second file."""
    paths = [Path(files)] if isinstance(files, str | Path) else [Path(f) for f in files]
    if not paths:
        raise PatternError("no pattern file given")
    pattern, seams = read_pattern_file(paths[0], units, size)
    came_from = dict.fromkeys(pattern.names(), paths[0].name)
    for path in paths[1:]:
        more, more_seams = read_pattern_file(path, units, size)
        for piece in more.pieces:
            if piece.name in came_from:
                raise PatternError(f"piece {piece.name!r} is also in {came_from[piece.name]}", path=path)
            pattern.add(piece)
            came_from[piece.name] = path.name
        seams = seams + more_seams
    return pattern, seams


def import_pattern(
    files: str | Path | Sequence[str | Path],
    seam_file: str | Path | None = None,
    *,
    units: str | None = None,
    size: str | None = None,
    unfold: str | None = None,
    corner_angle: float = 30.0,
    points_per_side: int | None = None,
    spacing: float | None = 0.02,
    grading: float | None = 1.5,
) -> tuple[Pattern, list[Seam], UnfoldReport | None]:
    """Pattern files -> regularised pieces and seams: read (`read_pattern_files`), add the seams and
    belt points of a .seam file whose indices refer to the outlines as read (its pieces dropped, its
    edges split and mirrored copies added first; `unfold.mirror_twins`: seams on a mirrored piece
    get twins on its copy), unfold every piece with a mirror line or internal line `unfold` on its
    outline, or the pieces the .seam file's `fold` records name about those outline stretches,
    regularise (`regularise_pattern`)."""
    from efabric.patterns.unfold import FOLD_EDGE, mirror_twins, unfold_pieces

    pattern, seams = read_pattern_files(files, units, size)
    folds, mirrors = {}, {}
    if seam_file is not None:
        data = read_seam_file(seam_file)
        for name in data.drops:
            _require_piece(pattern, name, "drop", seam_file)
            pattern, seams = delete_piece(pattern, seams, name)
        for name, index, fraction in data.splits:
            _require_piece(pattern, name, "split", seam_file)
            try:
                pattern = split_edge(pattern, name, index, fraction)
            except PatternError as err:
                raise PatternError(err.problem, path=seam_file, item=name) from None
        mirrors = data.mirrors
        for new, name in mirrors.items():
            _require_piece(pattern, name, "mirror", seam_file)
            pattern = mirror_piece(pattern, [], name, "grain", new)[0]
        seams = seams + data.seams
        for piece, points in data.belt.items():
            pattern = set_belt_points(pattern, piece, points)
        for name, ends in data.grains.items():
            a, b = _outline_points(pattern, name, ends, "grain", seam_file)
            d = (b - a) / np.hypot(*(b - a))
            grained = [p.with_(grain=(float(d[0]), float(d[1])), grain_line=np.array([a, b]))
                       if p.name == name else p for p in pattern.pieces]
            pattern = _with_pieces(pattern, grained)
        folds = {name: _outline_points(pattern, name, ends, "fold", seam_file)
                 for name, ends in data.folds.items()}
    report = None
    raw, sizes = list(seams), {p.name: len(p.outline) for p in pattern.pieces}
    if folds and unfold is not None:
        raise PatternError(f"the seam file gives folds: unfold about them or about {unfold!r}, not both",
                           path=seam_file)
    if folds:
        try:
            pattern, seams, report = unfold_pieces(pattern, seams, list(folds), FOLD_EDGE, folds)
        except PatternError as err:
            raise PatternError(err.problem, path=seam_file, item=err.item) from None
    elif unfold is not None:
        pattern, seams, report = unfold_pieces(pattern, seams, None, unfold)
    if mirrors:
        seams = seams + mirror_twins(raw, seams[: len(raw)], mirrors, sizes, report)
    pattern, seams = regularise_pattern(pattern, seams, corner_angle, points_per_side, spacing, grading)
    return pattern, seams, report


def _require_piece(pattern: Pattern, name: str, kind: str, seam_file: str | Path) -> None:
    """A seam file's `kind` record names a piece the pattern has, or PatternError naming it."""
    if name not in pattern.names():
        raise PatternError(f"{kind} of a piece the pattern does not have (pieces: "
                           f"{', '.join(pattern.names())})", path=seam_file, item=name)


def _outline_points(pattern: Pattern, name: str, ends: tuple[int, int], kind: str,
                    seam_file: str | Path) -> np.ndarray:
    """The (2, 2) outline points of a seam file's `fold` or `grain` record NAME START END."""
    _require_piece(pattern, name, kind, seam_file)
    outline = pattern.piece(name).outline
    if max(ends) >= len(outline):
        raise PatternError(f"{kind} {ends[0]}-{ends[1]}: the outline has vertices 0..{len(outline) - 1}",
                           path=seam_file, item=name)
    return np.asarray(outline[list(ends)], dtype=float)


def prepare_pattern(
    files: str | Path | Sequence[str | Path],
    seam_file: str | Path | None = None,
    spacing: float = 0.02,
    corner_angle: float = 30.0,
    min_angle: float = 28.0,
    edge_length: float | None = None,
    *,
    units: str | None = None,
    size: str | None = None,
    unfold: str | None = None,
) -> tuple[Pattern, list[Seam], dict[str, PieceMesh]]:
    """`import_pattern` at `spacing` m, then every piece meshed with edges near `edge_length`
    (default: spacing)."""
    pattern, seams, _ = import_pattern(files, seam_file, units=units, size=size, unfold=unfold,
                                       corner_angle=corner_angle, spacing=spacing)
    length = spacing if edge_length is None else edge_length
    meshes = {p.name: mesh_piece(p, min_angle, edge_length=length) for p in pattern.pieces}
    return pattern, seams, meshes


def prepare_garment(name: str, **settings: float) -> tuple[Pattern, list[Seam], dict[str, PieceMesh]]:
    """`prepare_pattern` on the bundled garment `name` (skirt or dress) and its seam file."""
    dxf, seam_file = bundled_garment_files(name)
    return prepare_pattern(dxf, seam_file, **settings)


def read_pattern_file(path: str | Path, units: str | None = None, size: str | None = None
                      ) -> tuple[Pattern, list[Seam]]:
    """Pieces and seams of a .dxf (no seams) or GarmentCode .json (stitches become seams)."""
    path = Path(path)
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
