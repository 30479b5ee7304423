"""Command line for results: compress, decompress, export."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `compress`, `decompress` and `export` commands to the main app."""
