"""The human-readable `.seam` file: one seam or belt-point list per line, shell-style quoting, # comments.

    seam NAME PIECE_A START_A END_A DIR_A PIECE_B START_B END_B DIR_B
    belt PIECE INDEX INDEX ...
    fold PIECE START END
    grain PIECE FROM TO
    mirror PIECE NEW
    drop PIECE
    split PIECE I FRACTION

Indices are 0-based outline vertices; DIR is +1 (increasing index) or -1. For files that mark no
fold or grain line (generic CAD DXF): a `fold` says the piece is a half cut on the fold along its
straight outline stretch through vertices START and END, which the import unfolds; a `grain` says
the warp runs from vertex FROM towards vertex TO (up the garment: placement puts TO's end on top).
A `mirror` adds NEW, the mirror image of PIECE about its grain line (the other sleeve: vertex i of
PIECE is vertex (n - i) mod n of NEW); a `drop` leaves out a piece the garment does not use; a
`split` puts a new vertex I + 1 on the outline edge from vertex I to the next, FRACTION of the way
(a straight rib edge sewn to two necklines); every index of the file numbers the outline after the
splits, in file order.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field
from pathlib import Path

from efabric.errors import FormatError
from efabric.patterns.seams import BoundaryRange, Seam
from efabric.patterns.textfile import read_text, write_text

HEADER = ("# efabric seam file: seam NAME PIECE_A START END DIR PIECE_B START END DIR | belt PIECE INDEX..."
          " | fold PIECE START END | grain PIECE FROM TO | mirror PIECE NEW | drop PIECE"
          " | split PIECE I FRACTION")


@dataclass
class SeamFile:
    """Seams in file order, belt/sleeve points per piece, fold ends (START, END) and grain
    (FROM, TO) vertices per piece, mirrored copies (NEW -> PIECE), pieces left out and edge
    splits (PIECE, I, FRACTION) in file order."""

    seams: list[Seam] = field(default_factory=list)
    belt: dict[str, tuple[int, ...]] = field(default_factory=dict)
    folds: dict[str, tuple[int, int]] = field(default_factory=dict)
    grains: dict[str, tuple[int, int]] = field(default_factory=dict)
    mirrors: dict[str, str] = field(default_factory=dict)
    drops: list[str] = field(default_factory=list)
    splits: list[tuple[str, int, float]] = field(default_factory=list)


def _name(text: str, what: str) -> str:
    if not text.isprintable():
        raise FormatError(f"{what} {text!r} has a line break or control character")
    return shlex.quote(text)


def _range(r: BoundaryRange) -> str:
    return f"{_name(r.piece, 'piece name')} {r.start} {r.end} {'+1' if r.direction > 0 else '-1'}"


def format_seam_file(data: SeamFile, comments: dict[str, str] | None = None) -> str:
    """The .seam text: a header comment, one `seam` line per seam (after a `# ...` line where
    `comments` has one for its name), one `belt` line per piece with points."""
    lines = [HEADER]
    for s in data.seams:
        if s.a.direction not in (1, -1) or s.b.direction not in (1, -1):
            raise FormatError("seam direction must be +1 or -1", item=s.name)
        note = (comments or {}).get(s.name)
        if note:
            lines.append("# " + " ".join(note.split()))
        lines.append(f"seam {_name(s.name, 'seam name')} {_range(s.a)} {_range(s.b)}")
    for piece, points in data.belt.items():
        if points:
            lines.append(" ".join(["belt", _name(piece, "piece name"), *map(str, points)]))
    for kind, records in (("fold", data.folds), ("grain", data.grains)):
        for piece, (start, end) in records.items():
            lines.append(f"{kind} {_name(piece, 'piece name')} {start} {end}")
    for new, piece in data.mirrors.items():
        lines.append(f"mirror {_name(piece, 'piece name')} {_name(new, 'piece name')}")
    lines += [f"drop {_name(piece, 'piece name')}" for piece in data.drops]
    lines += [f"split {_name(piece, 'piece name')} {i} {f!r}" for piece, i, f in data.splits]
    return "\n".join(lines) + "\n"


def _int(word: str, what: str, err) -> int:
    try:
        value = int(word)
    except ValueError:
        raise err(f"{what} {word!r} is not a whole number") from None
    if value < 0:
        raise err(f"{what} {value} is negative")
    return value


def _direction(word: str, err) -> int:
    if word in ("+1", "1"):
        return 1
    if word == "-1":
        return -1
    raise err(f"direction {word!r} must be +1 or -1")


def parse_seam_file(text: str, path: str | Path = "") -> SeamFile:
    """Parse .seam text; errors name the file and line."""
    data = SeamFile()
    for number, line in enumerate(text.split("\n"), start=1):

        def err(problem: str, number: int = number) -> FormatError:
            return FormatError(problem, path=path or None, item=f"line {number}")

        try:
            words = shlex.split(line.rstrip("\r"), comments=True)
        except ValueError as ex:
            raise err(f"cannot split into words: {ex}") from None
        if not words:
            continue
        kind, args = words[0], words[1:]
        if kind == "seam":
            if len(args) != 9:
                raise err(f"a seam line has 9 fields after 'seam', found {len(args)}")
            a = BoundaryRange(
                args[1], _int(args[2], "start", err), _int(args[3], "end", err), _direction(args[4], err)
            )
            b = BoundaryRange(
                args[5], _int(args[6], "start", err), _int(args[7], "end", err), _direction(args[8], err)
            )
            data.seams.append(Seam(a, b, args[0]))
        elif kind == "belt":
            if not args:
                raise err("a belt line names a piece")
            if args[0] in data.belt:
                raise err(f"belt points of {args[0]!r} given twice")
            data.belt[args[0]] = tuple(_int(w, "belt point", err) for w in args[1:])
        elif kind in ("fold", "grain"):
            if len(args) != 3:
                raise err(f"a {kind} line has 3 fields after '{kind}' (PIECE and two vertices), "
                          f"found {len(args)}")
            records = data.folds if kind == "fold" else data.grains
            if args[0] in records:
                raise err(f"the {kind} of {args[0]!r} given twice")
            ends = (_int(args[1], "vertex", err), _int(args[2], "vertex", err))
            if ends[0] == ends[1]:
                raise err(f"a {kind} runs between two different vertices")
            records[args[0]] = ends
        elif kind == "mirror":
            if len(args) != 2:
                raise err(f"a mirror line has 2 fields after 'mirror' (PIECE and NEW), found {len(args)}")
            if args[1] in data.mirrors or args[1] == args[0]:
                raise err(f"the mirrored piece {args[1]!r} is named twice")
            data.mirrors[args[1]] = args[0]
        elif kind == "split":
            if len(args) != 3:
                raise err(f"a split line has 3 fields after 'split' (PIECE, I and FRACTION), "
                          f"found {len(args)}")
            try:
                fraction = float(args[2])
            except ValueError:
                raise err(f"fraction {args[2]!r} is not a number") from None
            if not 0.0 < fraction < 1.0:
                raise err(f"fraction {args[2]} is not between 0 and 1")
            data.splits.append((args[0], _int(args[1], "vertex", err), fraction))
        elif kind == "drop":
            if len(args) != 1:
                raise err(f"a drop line names one piece, found {len(args)} fields")
            data.drops.append(args[0])
        else:
            raise err(f"unknown line kind {kind!r} (expected 'seam', 'belt', 'fold', 'grain', 'mirror', "
                      "'drop' or 'split')")
    return data


def read_seam_file(path: str | Path) -> SeamFile:
    """Read a .seam file."""
    return parse_seam_file(read_text(path), path)


def write_seam_file(path: str | Path, data: SeamFile, comments: dict[str, str] | None = None) -> None:
    """Write a .seam file (UTF-8); `comments[seam name]`: a comment line above that seam."""
    write_text(path, format_seam_file(data, comments))
