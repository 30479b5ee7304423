"""The garment project: `garment.toml` (validated with pydantic) plus per-piece `.poly`, meshes
`.1.node/.1.ele/.1.poly` and `garment.seam`, all in one project directory."""

from __future__ import annotations

import os
import re
import shutil
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from efabric.errors import ConfigError, EfabricError, config_error
from efabric.files import sibling_folder
from efabric.patterns.mesh import PieceMesh
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.seam_file import SeamFile, read_seam_file, write_seam_file
from efabric.patterns.seams import Seam
from efabric.patterns.textfile import read_text, write_text
from efabric.patterns.triangle_files import (
    files_mesh,
    format_ele,
    format_node,
    format_poly,
    mesh_files,
    piece_poly,
    poly_piece,
    read_ele,
    read_node,
    read_poly,
)

PROJECT_FILE = "garment.toml"
SEAM_FILE = "garment.seam"
MESH_EXTENSIONS = (".1.node", ".1.ele", ".1.poly")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RegulariseSettings(_Model):
    """Side split angle (deg), either points per side or a spacing (m), and the spacing growth
    next to short sides (0: none)."""

    corner_angle: float = 30.0
    points_per_side: int | None = Field(default=None, ge=0)
    spacing: float | None = Field(default=None, gt=0)
    grading: float = Field(default=1.5, ge=0)


class MeshSettings(_Model):
    """Minimum angle (deg) and the area bound: max_area m^2 or edge_length m (not both)."""

    min_angle: float = Field(default=28.0, ge=0, le=34)
    max_area: float | None = Field(default=None, gt=0)
    edge_length: float | None = Field(default=None, gt=0)


class PieceEntry(_Model):
    """One piece: its files in the project directory and what the .poly cannot hold."""

    name: str = Field(min_length=1)
    poly: str
    mesh: str = ""
    grain: tuple[float, float] = (0.0, 1.0)
    quantity: int = Field(default=1, ge=0)
    corners: list[int] = []
    material: str = ""
    size: str = ""
    category: str = ""
    annotation: str = ""
    mirror_line: list[tuple[float, float]] | None = None
    grain_line: list[tuple[float, float]] | None = None


class Operation(_Model):
    """One applied piece operation, recorded in order: the pieces list is its result.

    An unfold records the line it folded about (`line`: "mirror" or an internal line's name), that
    fold's two end points in the piece's frame (`fold`: the project does not keep internal lines)
    and the other pieces unfolded in the same step (`together`: seams between them got mirror-image
    twins), which is enough to replay it (`operations.replay_operations`).
    """

    op: Literal["copy", "mirror", "delete", "rename", "unfold"]
    piece: str
    new: str = ""
    about: Literal["", "grain", "mirror"] = ""
    line: str = ""
    fold: list[tuple[float, float]] | None = Field(default=None, min_length=2, max_length=2)
    together: list[str] = []


class ProjectFile(_Model):
    """The whole `garment.toml`."""

    format: Literal["efabric-garment"] = "efabric-garment"
    version: Literal[1] = 1
    source: str = ""
    units: str = ""
    size: str = ""
    seams: str = SEAM_FILE
    regularise: RegulariseSettings = RegulariseSettings()
    mesh: MeshSettings = MeshSettings()
    pieces: list[PieceEntry] = []
    operations: list[Operation] = []


def _clean(value):
    """Drop None (TOML has no null) and turn tuples into lists, recursively."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def format_project(config: ProjectFile) -> str:
    """The TOML text of a project file."""
    return tomli_w.dumps(_clean(config.model_dump()))


def validated(model: type[BaseModel], **values) -> BaseModel:
    """`model(**values)`, a validation failure raised as ConfigError naming the field."""
    try:
        return model(**values)
    except ValidationError as ex:
        raise config_error(ex) from None


def parse_project(text: str, path: str | Path = PROJECT_FILE) -> ProjectFile:
    """Parse and validate `garment.toml` text; errors name the file and the offending key."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as ex:
        raise ConfigError(f"not valid TOML: {ex}", path=path) from None
    try:
        return ProjectFile.model_validate(raw)
    except ValidationError as ex:
        raise config_error(ex, path) from None


def read_project(path: str | Path) -> ProjectFile:
    """Read and validate a `garment.toml`."""
    return parse_project(read_text(path, ConfigError), path)


def _line(line: np.ndarray | None) -> list[tuple[float, float]] | None:
    return None if line is None else [(float(x), float(y)) for x, y in np.asarray(line)]


def file_stem(name: str, taken: set[str]) -> str:
    """A file-name-safe stem for a piece name, distinct from those in `taken` (case-insensitively)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "piece"
    candidate, k = stem, 2
    while candidate.lower() in taken or candidate.lower() == "garment":
        candidate, k = f"{stem}_{k}", k + 1
    taken.add(candidate.lower())
    return candidate


@dataclass
class GarmentProject:
    """A project in memory: settings, the (regularised) pattern, seams and any meshes by piece name."""

    config: ProjectFile
    pattern: Pattern
    seams: list[Seam] = field(default_factory=list)
    meshes: dict[str, PieceMesh] = field(default_factory=dict)

    def entries(self) -> list[PieceEntry]:
        """The `pieces` list for the current pattern, keeping each piece's material, new file stems
        for new pieces and a mesh stem for meshed pieces."""
        old = {e.name: e for e in self.config.pieces}
        taken: set[str] = set()
        out = []
        for p in self.pattern.pieces:
            stem = file_stem(p.name, taken)
            out.append(
                PieceEntry(
                    name=p.name,
                    poly=f"{stem}.poly",
                    mesh=stem if p.name in self.meshes else "",
                    grain=p.grain,
                    quantity=p.quantity,
                    corners=list(p.corners),
                    material=old[p.name].material if p.name in old else "",
                    size=p.size,
                    category=p.category,
                    annotation=p.annotation,
                    mirror_line=_line(p.mirror_line),
                    grain_line=_line(p.grain_line),
                )
            )
        return out


def _array(line: list[tuple[float, float]] | None) -> np.ndarray | None:
    return None if line is None else np.array(line, dtype=float)


def _piece(entry: PieceEntry, poly_path: Path, belt: tuple[int, ...]) -> Piece:
    shape = poly_piece(read_poly(poly_path), entry.name, poly_path)
    try:
        return shape.with_(
            grain=entry.grain,
            quantity=entry.quantity,
            corners=tuple(entry.corners),
            size=entry.size,
            category=entry.category,
            annotation=entry.annotation,
            mirror_line=_array(entry.mirror_line),
            grain_line=_array(entry.grain_line),
            belt_points=belt,
        )
    except EfabricError as ex:
        raise ConfigError(ex.problem, path=poly_path, item=entry.name) from None


def load_project(directory: str | Path) -> GarmentProject:
    """Read a project directory: garment.toml, each piece's .poly (and mesh), the seam file."""
    d = Path(directory)
    config = read_project(d / PROJECT_FILE)
    seam_path = d / config.seams
    seam_data = read_seam_file(seam_path) if seam_path.exists() else SeamFile()
    as_read = [*seam_data.folds, *seam_data.grains, *seam_data.mirrors, *seam_data.drops,
               *(piece for piece, _, _ in seam_data.splits)]
    if as_read:
        raise ConfigError("fold, grain, mirror, drop and split records describe a pattern file's outlines "
                          "as read: give this seam file at import (efabric pattern import FILE --seams), "
                          "not in a project", path=seam_path, item=as_read[0])
    unknown = sorted(set(seam_data.belt) - {e.name for e in config.pieces})
    if unknown:
        raise ConfigError(
            "belt points for a piece the project does not have", path=seam_path, item=unknown[0]
        )
    pieces, meshes = [], {}
    for entry in config.pieces:
        piece = _piece(entry, d / entry.poly, seam_data.belt.get(entry.name, ()))
        pieces.append(piece)
        if entry.mesh:
            node, ele, poly = (d / f"{entry.mesh}{ext}" for ext in MESH_EXTENSIONS)
            nodes = read_node(node)
            mesh = files_mesh(
                entry.name, nodes, read_ele(ele, nodes.first_index), read_poly(poly), piece.grain
            )
            if not np.array_equal(mesh.vertices[mesh.boundary], piece.outline):
                raise ConfigError(
                    "mesh does not match the piece's outline: run efabric mesh again", path=node
                )
            meshes[entry.name] = mesh
    names = [p.name for p in pieces]
    if len(set(names)) < len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ConfigError("two pieces have this name", path=d / PROJECT_FILE, item=twice)
    return GarmentProject(
        config, Pattern(pieces, config.source, config.units or "m"), seam_data.seams, meshes
    )


def _write_all(folder: Path, project: GarmentProject) -> ProjectFile:
    entries = project.entries()
    for entry, piece in zip(entries, project.pattern.pieces, strict=True):
        write_text(folder / entry.poly, format_poly(piece_poly(piece)))
        if entry.mesh:
            nodes, ele, poly = mesh_files(project.meshes[piece.name])
            texts = (format_node(nodes), format_ele(ele), format_poly(poly))
            for ext, text in zip(MESH_EXTENSIONS, texts, strict=True):
                write_text(folder / f"{entry.mesh}{ext}", text)
    belt = {p.name: p.belt_points for p in project.pattern.pieces if p.belt_points}
    write_seam_file(folder / project.config.seams, SeamFile(list(project.seams), belt))
    config = project.config.model_copy(update={"pieces": entries})
    write_text(folder / PROJECT_FILE, format_project(config))
    return config


def owned_files(config: ProjectFile) -> set[str]:
    """Names of the files a project's garment.toml refers to inside its directory."""
    names = {PROJECT_FILE, config.seams}
    for e in config.pieces:
        names.add(e.poly)
        names.update(f"{e.mesh}{ext}" for ext in MESH_EXTENSIONS if e.mesh)
    return names


def save_project(directory: str | Path, project: GarmentProject) -> ProjectFile:
    """Write the project into `directory` all at once: every file is first written to a temporary
    folder beside it and moved in only when all were written, then files of dropped pieces are removed.

    A directory that exists, is not empty and has no garment.toml is refused.
    """
    d = Path(directory)
    old: set[str] = set()
    if d.exists():
        if not d.is_dir():
            raise ConfigError("exists and is not a folder", path=d)
        if (d / PROJECT_FILE).exists():
            try:
                old = owned_files(read_project(d / PROJECT_FILE))
            except ConfigError:
                old = set()
        elif any(d.iterdir()):
            raise ConfigError(f"folder is not empty and has no {PROJECT_FILE}; not writing into it", path=d)
    d.parent.mkdir(parents=True, exist_ok=True)
    tmp = sibling_folder(d)
    try:
        config = _write_all(tmp, project)
        if not d.exists():
            os.replace(tmp, d)
            return config
        new = {p.name for p in tmp.iterdir()}
        for name in new:
            os.replace(tmp / name, d / name)
        for name in old - new:
            (d / name).unlink(missing_ok=True)
        return config
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
