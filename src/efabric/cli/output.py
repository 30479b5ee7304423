"""What every command prints: figures as JSON or lines, rich tables, "wrote FILE" lines, progress on
stderr, and the one-line error format."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import typer

PROG = "efabric"
JSON_OPT = typer.Option(False, "--json", help="Print the figures as JSON on stdout (written files under "
                        "\"files\").")
MORE_FILES = 6  # a "wrote" line names this many files at most


def one_line(text: str) -> str:
    """`text` on one line: its lines joined by "; ", runs of blanks kept as they are."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


def error_line(problem: str) -> str:
    """The one line an error is reported as: `efabric: <problem>`."""
    return f"{PROG}: {one_line(problem)}"


def error(problem: str) -> None:
    """Print `efabric: <problem>` as one line on stderr."""
    print(error_line(problem), file=sys.stderr, flush=True)


def os_error_problem(err: OSError) -> str:
    """An OSError as `FILE: problem` (`SRC -> DST: problem` for a rename)."""
    problem = err.strerror or str(err) or type(err).__name__
    names = [str(n) for n in (err.filename, err.filename2) if n is not None]
    return f"{' -> '.join(names)}: {problem}" if names else problem


def _jsonable(value):
    """numpy scalars and arrays (and paths) for json.dumps."""
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def print_json(data) -> None:
    """`data` as indented JSON on stdout."""
    print(json.dumps(data, indent=2, default=_jsonable))


def wrote_line(files: Sequence[str | Path]) -> str:
    """`wrote A, B and 3 more files`."""
    names = [str(f) for f in files]
    if len(names) > MORE_FILES:
        return f"wrote {', '.join(names[:MORE_FILES - 1])} and {len(names) - MORE_FILES + 1} more files"
    return f"wrote {', '.join(names)}"


def figure_lines(figures: dict) -> list[str]:
    """One `name: value` line per figure."""
    return [f"{key}: {value}" for key, value in figures.items()]


def emit(data: dict, as_json: bool, lines: Iterable[str] | None = None,
         files: Sequence[str | Path] = ()) -> None:
    """The command's result on stdout: with --json, `data` (plus "files": the files written) as
    JSON; otherwise `lines` (default: one line per figure), then a "wrote ..." line."""
    if as_json:
        print_json({**data, "files": [str(f) for f in files]} if files else data)
        return
    for line in figure_lines(data) if lines is None else lines:
        print(line)
    if files:
        print(wrote_line(files))


def table(rows: Sequence[Sequence], columns: Sequence[str], *, title: str | None = None,
          right: Sequence[str] = ()) -> None:
    """Rows as a rich table on stdout (not wrapped to 80 columns when stdout is not a terminal);
    `right`: the columns to right-align (numbers)."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = Console(file=sys.stdout)
    if not console.is_terminal:
        console = Console(file=sys.stdout, width=200)
    t = Table(title=title, box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False)
    for c in columns:
        t.add_column(c, justify="right" if c in right else "left", overflow="fold")
    for row in rows:
        t.add_row(*(str(v) for v in row))
    console.print(t)


@contextmanager
def progress(label: str, total: float | None = None, counter: str = "{task.completed:g}/{task.total:g}"
             ) -> Iterator[Callable[..., None]]:
    """A transient progress display on stderr while the block runs, yielding `update(completed=None,
    label=None)`: a bar over `total` with `counter`, or without a total a spinner with the elapsed
    time (for work that reports no progress). Shown only when stderr is an interactive terminal, so
    stdout (--json) and piped or logged output stay clean."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    if total is None:
        columns = (SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
    else:
        columns = (TextColumn("{task.description}"), BarColumn(), TextColumn(counter), TimeElapsedColumn())
    bar = Progress(*columns, console=console, transient=True, disable=not console.is_interactive,
                   redirect_stdout=False, redirect_stderr=False)
    task = bar.add_task(label, total=total)

    def update(completed: float | None = None, label: str | None = None) -> None:
        bar.update(task, completed=completed, description=label)

    with bar:
        yield update


def check_output_file(path: str | Path | None, option: str = "--out", suffixes: Sequence[str] = ()) -> None:
    """Refuse, before any work, an output file that is a folder, whose folder is missing, or (with
    `suffixes`) whose extension is not one of them."""
    from efabric.errors import ConfigError

    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise ConfigError("is a folder; give a file name", path=p, item=option)
    if not p.resolve().parent.is_dir():
        raise ConfigError("the output folder does not exist", path=p.parent, item=option)
    if suffixes and p.suffix.lower() not in suffixes:
        raise ConfigError(f"give a {' or '.join(suffixes)} file", path=p, item=option)
