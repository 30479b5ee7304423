"""The `efabric` command: subcommands from each area, errors as one line with exit status 2."""

from __future__ import annotations

import sys

import typer

from efabric.errors import EfabricError
from efabric.io.cli import register as register_io
from efabric.lab.cli import lab_app
from efabric.patterns.cli import register as register_patterns

app = typer.Typer(
    help="efabric: DXF cutting patterns to simulated garments, and a virtual fabric laboratory.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
register_patterns(app)
app.add_typer(lab_app, name="lab")
register_io(app)


@app.command()
def demo(
    out: str = typer.Option("out", "-o", "--out", help="Folder for the results."),
    garment: str = typer.Option("skirt", help="Bundled garment: skirt or dress."),
) -> None:
    """Run the main job on the bundled sample garment and write its results and pictures."""
    from efabric.demo import run_demo

    run_demo(garment, out)


def main() -> None:
    """Entry point: run the app, turning EfabricError into one line on stderr and exit 2."""
    try:
        code = app(standalone_mode=False)
    except EfabricError as err:
        print(f"efabric: {err.message()}", file=sys.stderr)
        sys.exit(2)
    except typer.Exit as ex:
        sys.exit(ex.exit_code)
    except typer.Abort:
        sys.exit(1)
    except Exception as ex:  # click usage errors
        import click

        if isinstance(ex, click.ClickException):
            ex.show()
            sys.exit(ex.exit_code)
        raise
    sys.exit(code if isinstance(code, int) else 0)
