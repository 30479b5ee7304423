"""The pre-simulation pipeline in one call: bundled garment -> regularised pieces, seams, meshes."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from efabric.errors import PatternError
from efabric.patterns.mesh import PieceMesh, mesh_piece
from efabric.patterns.pieces import Pattern
from efabric.patterns.regularise import regularise_pattern
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seams import Seam, set_belt_points

BUNDLED = ("skirt", "dress")


def bundled_garment_files(name: str) -> tuple[Path, Path]:
    """The bundled sample garment's DXF and .seam file (inside the installed package)."""
    if name not in BUNDLED:
        raise PatternError(f"no bundled garment {name!r} (choose {', '.join(BUNDLED)})")
    folder = resources.files("efabric") / "data" / "garments"
    return Path(str(folder / f"{name}.dxf")), Path(str(folder / f"{name}.seam"))


def prepare_pattern(
    dxf: str | Path,
    seam_file: str | Path | None = None,
    spacing: float = 0.02,
    corner_angle: float = 30.0,
    min_angle: float = 28.0,
    edge_length: float | None = None,
) -> tuple[Pattern, list[Seam], dict[str, PieceMesh]]:
    """Import a DXF, add the seams and belt points of a .seam file whose indices refer to the imported
    outlines, regularise to `spacing` m, and mesh each piece with edges near `edge_length` (default:
    spacing)."""
    from efabric.patterns.dxf import read_dxf

    pattern = read_dxf(dxf)
    seams: list[Seam] = []
    if seam_file is not None:
        data = read_seam_file(seam_file)
        seams = data.seams
        for piece, points in data.belt.items():
            pattern = set_belt_points(pattern, piece, points)
    pattern, seams = regularise_pattern(pattern, seams, corner_angle, spacing=spacing)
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
