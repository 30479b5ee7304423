"""Command line for the virtual fabric laboratory: `efabric lab <rig>`."""

from __future__ import annotations

import typer

lab_app = typer.Typer(help="Virtual fabric laboratory: run standard fabric tests.", no_args_is_help=True)
