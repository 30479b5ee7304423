"""Reading and writing the pattern pipeline's UTF-8 text files, with errors that name the file."""

from __future__ import annotations

from pathlib import Path

from efabric.errors import EfabricError, FormatError


def read_text(path: str | Path, error: type[EfabricError] = FormatError) -> str:
    """The file's text; an unreadable or non-UTF-8 file raises `error` naming it."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as ex:
        raise error(f"cannot read: {ex}", path=path) from None


def write_text(path: str | Path, text: str) -> None:
    """Write one file as UTF-8 with Unix newlines."""
    Path(path).write_text(text, encoding="utf-8", newline="\n")
