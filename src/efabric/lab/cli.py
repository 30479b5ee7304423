"""Command line for the virtual fabric laboratory: `efabric lab <rig>`."""

from __future__ import annotations

import typer

lab_app = typer.Typer(help="Virtual fabric laboratory: run standard fabric tests.", no_args_is_help=True)


def _emit(figures: dict, as_json: bool) -> None:
    """Print a rig's figures: JSON on stdout, or one `name: value` line each."""
    import json

    if as_json:
        typer.echo(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            typer.echo(f"{key}: {value}")


@lab_app.command("library")
def library_cmd(
    as_json: bool = typer.Option(False, "--json", help="Print the library as JSON."),
    category: str = typer.Option("", help="Only fabrics of this category (woven, knit, feng2022)."),
) -> None:
    """List the fabric library: name, category, bending lengths, SI values and their source."""
    from efabric.lab.library import library

    rows = [
        {"name": f.name, "category": f.category, "description": f.description,
         "bending_length_warp_m": f.bending_length("warp"), "bending_length_weft_m": f.bending_length("weft"),
         "values": f.values, "assumed": list(f.assumed), "source": f.source, "provenance": f.provenance}
        for f in library().values() if not category or f.category == category
    ]
    if as_json:
        _emit({"fabrics": rows}, True)
        return
    for r in rows:
        typer.echo(f"{r['name']:28s} {r['category']:9s} c warp/weft {100 * r['bending_length_warp_m']:.2f}/"
                   f"{100 * r['bending_length_weft_m']:.2f} cm  {r['description']}")
