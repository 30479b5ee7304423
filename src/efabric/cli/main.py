"""The `efabric` command: the Typer app, its entry point, and the one error boundary.

Exit status: 0 done; 1 an internal error, or a check that found problems (`seam check`); 2 a
usage error, bad input or a file that cannot be read or written (one line `efabric: ...` on stderr);
3 a simulation that wrote its results but whose final state fails a check (crossings, cloth inside
the body, open seams; `--allow-crossings` makes it a warning); 130 interrupted. `--debug` adds the traceback.
"""

from __future__ import annotations

import os
import sys
import traceback
import warnings

import typer

from efabric.cli import client, lab, pattern, results, server, simulate
from efabric.cli.output import error, one_line, os_error_problem
from efabric.errors import EfabricError

EXIT_FAILED, EXIT_ERROR, EXIT_INTERRUPTED = 1, 2, 130
MORE_WARNINGS = 3  # warnings printed after a successful run, at most

app = typer.Typer(
    help="efabric: DXF cutting patterns to simulated garments, and a virtual fabric laboratory.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


class _Settings:
    debug = False  # --debug or EFABRIC_DEBUG: tracebacks


def _version(value: bool) -> None:
    if value:
        from efabric import __version__

        print(f"efabric {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                 help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug",
                               help="Show the traceback of an error (also EFABRIC_DEBUG=1)."),
) -> None:
    """efabric: DXF cutting patterns to simulated garments, and a virtual fabric laboratory."""
    if debug:
        _Settings.debug = True


pattern.register(app)
simulate.register(app)
app.add_typer(lab.lab_app, name="lab")
results.register(app)
server.register(app)
client.register(app)


def _click_errors() -> tuple[type[Exception], type[Exception]]:
    """Click's UsageError and ClickException, from typer's BadParameter: typer >= 0.16 ships its own
    copy of click (no `click` package to import), older typer uses click itself."""
    mro = {c.__name__: c for c in typer.BadParameter.__mro__}
    return mro["UsageError"], mro["ClickException"]


def _usage_problem(err) -> str:
    """A click usage error as `lab tensile: Missing option '-m' / '--material' (efabric lab tensile -h)`."""
    ctx = getattr(err, "ctx", None)
    message = one_line(err.format_message()).rstrip(".")
    if ctx is None:
        return message
    path = ctx.command_path
    sub = path.split(" ", 1)[1] if " " in path else ""
    return f"{sub + ': ' if sub else ''}{message} (see '{path} -h')"


def _warning_lines(caught: list[warnings.WarningMessage]) -> list[str]:
    """Distinct warnings as one line each, at most MORE_WARNINGS and a count of the rest."""
    seen: dict[str, None] = {}
    for w in caught:
        seen.setdefault(f"warning: {w.category.__name__}: {one_line(str(w.message))}", None)
    lines = list(seen)
    if len(lines) > MORE_WARNINGS:
        lines = lines[:MORE_WARNINGS] + [f"warning: and {len(lines) - MORE_WARNINGS} more warnings"]
    return lines


def _invoke(args: list[str]) -> int:
    """Parse and run one command; exceptions go to the caller (the error boundary)."""
    command = typer.main.get_command(app)
    try:
        with command.make_context("efabric", args) as ctx:
            command.invoke(ctx)
    except typer.Exit as ex:
        return ex.exit_code
    return 0


def _failure(err: BaseException) -> tuple[str, int]:
    """The one-line problem and the exit status of an exception that ended a command."""
    usage_error, click_exception = _click_errors()
    if isinstance(err, usage_error):
        return _usage_problem(err), EXIT_ERROR
    if isinstance(err, click_exception):
        return one_line(err.format_message()), getattr(err, "exit_code", EXIT_FAILED)
    if isinstance(err, typer.Abort):
        return "aborted", EXIT_FAILED
    if isinstance(err, EfabricError):
        return err.message(), getattr(err, "exit_status", EXIT_ERROR)
    if isinstance(err, KeyboardInterrupt):  # a job may say what it kept, e.g. its partial trajectory
        return f"interrupted{' (' + one_line(str(err)) + ')' if str(err) else ''}", EXIT_INTERRUPTED
    if isinstance(err, MemoryError):
        return f"out of memory{': ' + one_line(str(err)) if str(err) else ''}", EXIT_ERROR
    if isinstance(err, OSError):
        return one_line(os_error_problem(err)), EXIT_ERROR
    hint = "" if _Settings.debug else " (run with --debug for the traceback)"
    return f"internal error: {type(err).__name__}: {one_line(str(err))[:500]}{hint}", EXIT_FAILED


def run(args: list[str] | None = None) -> int:
    """Run the command line on `args` (default: sys.argv[1:]) and return the exit status; every
    error becomes one line on stderr (with the traceback under --debug). Warnings are held back:
    printed one line each after a run that succeeded, dropped (shown with --debug) before an error."""
    _Settings.debug = bool(os.environ.get("EFABRIC_DEBUG"))
    args = sys.argv[1:] if args is None else list(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            code = _invoke(args)
        except BrokenPipeError:  # stdout closed early (`efabric ... | head`): nothing more to say
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - so the interpreter's flush at exit is quiet
            return EXIT_FAILED
        except (Exception, KeyboardInterrupt) as err:
            if type(err).__name__ == "NoArgsIsHelpError":  # a group without its command: its help
                text = err.format_message()  # typer's rich help is printed as it is made
                if text.strip():
                    print(text)
                return 0
            problem, code = _failure(err)
            if _Settings.debug:
                traceback.print_exception(err)
                for w in caught:
                    print(warnings.formatwarning(w.message, w.category, w.filename, w.lineno), end="",
                          file=sys.stderr)
            error(problem)
            return code
        for line in _warning_lines(caught):
            error(line)
        return code


def main() -> None:
    """Entry point of the `efabric` command."""
    sys.exit(run())
