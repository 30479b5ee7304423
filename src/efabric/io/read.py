"""Reading a result file of either kind: .trj or .wvt, told apart by its magic bytes."""

from __future__ import annotations

from pathlib import Path

from efabric.errors import FormatError
from efabric.io import trj, wvt
from efabric.io.animation import Animation


def head(path: str | Path, size: int = 16) -> bytes:
    """The first `size` bytes of a file; an unreadable file is a FormatError naming it."""
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except OSError as err:
        raise FormatError(f"cannot read: {err.strerror}", path=path) from err


def result_format(path: str | Path) -> str:
    """'trj' or 'wvt' by the file's magic bytes."""
    start = head(path)
    if trj.is_trj(start):
        return "trj"
    if wvt.is_wvt(start):
        return "wvt"
    raise FormatError("neither a .trj nor a .wvt file (unknown magic bytes)", path=path)


def read_animation(path: str | Path, *, partial: bool = False) -> Animation:
    """The animation of a .trj or .wvt file (`partial`: accept a cut .wvt stream, decode what it holds)."""
    if result_format(path) == "trj":
        return trj.read_trj(path)
    return wvt.read_wvt(path, partial=partial).animation
