"""Command line for the pattern pipeline: pattern import/copy/mirror/delete/rename, seam, mesh."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `pattern` and `seam` groups and the `mesh` command to the main app."""
