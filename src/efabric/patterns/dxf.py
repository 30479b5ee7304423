"""DXF cutting patterns: AAMA/ASTM D6673 files (one block per piece and size) or generic CAD DXF."""

from __future__ import annotations

import math
from pathlib import Path

import ezdxf

from efabric.errors import PatternError
from efabric.patterns.dxf_aama import is_aama, piece_blocks, read_aama, sizes_of
from efabric.patterns.dxf_common import open_dxf
from efabric.patterns.dxf_generic import read_generic
from efabric.patterns.pieces import Pattern


def read_dxf(
    path: str | Path, *, units: str | None = None, size: str | None = None, chord_tolerance: float = 0.5e-3
) -> Pattern:
    """Pieces of a DXF file in metres; curves flattened to `chord_tolerance` m, which is also the
    largest gap closed when chaining open boundary pieces. `units` overrides the file's own."""
    if not (isinstance(chord_tolerance, int | float) and 0.0 < chord_tolerance < math.inf):
        raise PatternError(f"chord tolerance must be a finite number > 0 m, got {chord_tolerance!r}",
                           path=path)
    doc = open_dxf(path)
    try:
        if is_aama(doc):
            return read_aama(doc, path, units=units, size=size, chord_tolerance=chord_tolerance)
        return read_generic(doc, path, units=units, chord_tolerance=chord_tolerance)
    except PatternError as exc:
        if exc.path is None:
            raise PatternError(exc.problem, path=path, item=exc.item) from None
        raise
    except ezdxf.DXFError as exc:  # an entity a damaged file left without a required attribute
        raise PatternError(f"damaged DXF ({type(exc).__name__}: {exc})", path=path) from None
    except MemoryError:
        raise PatternError("reading the file needs more memory than there is", path=path) from None


def list_sizes(path: str | Path) -> list[str]:
    """Sizes of an AAMA/ASTM file in file order; a generic DXF has none."""
    doc = open_dxf(path)
    return sizes_of(piece_blocks(doc)) if is_aama(doc) else []
