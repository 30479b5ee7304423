"""DXF cutting patterns: AAMA/ASTM D6673 files (one block per piece and size) or generic CAD DXF."""

from __future__ import annotations

from pathlib import Path

from efabric.patterns.dxf_aama import is_aama, piece_blocks, read_aama, sizes_of
from efabric.patterns.dxf_common import open_dxf
from efabric.patterns.dxf_generic import read_generic
from efabric.patterns.pieces import Pattern


def read_dxf(
    path: str | Path, *, units: str | None = None, size: str | None = None, chord_tolerance: float = 0.5e-3
) -> Pattern:
    """Pieces of a DXF file in metres; curves flattened to `chord_tolerance` m, which is also the
    largest gap closed when chaining open boundary pieces. `units` overrides the file's own."""
    doc = open_dxf(path)
    if is_aama(doc):
        return read_aama(doc, path, units=units, size=size, chord_tolerance=chord_tolerance)
    return read_generic(doc, path, units=units, chord_tolerance=chord_tolerance)


def list_sizes(path: str | Path) -> list[str]:
    """Sizes of an AAMA/ASTM file in file order; a generic DXF has none."""
    doc = open_dxf(path)
    return sizes_of(piece_blocks(doc)) if is_aama(doc) else []
