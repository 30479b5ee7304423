"""The .seam file: exact round trips (hypothesis), hand-written files, errors with line numbers."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import FormatError
from efabric.patterns.seam_file import (
    SeamFile,
    format_seam_file,
    parse_seam_file,
    read_seam_file,
    write_seam_file,
)
from efabric.patterns.seams import BoundaryRange, Seam

names = st.text(min_size=0, max_size=12).filter(str.isprintable)
ranges = st.builds(
    BoundaryRange, names, st.integers(0, 10**6), st.integers(0, 10**6), st.sampled_from([1, -1])
)
vertex_pairs = st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)).filter(lambda t: t[0] != t[1])
seam_files = st.builds(
    SeamFile,
    st.lists(st.builds(Seam, ranges, ranges, names), max_size=6),
    st.dictionaries(names, st.lists(st.integers(0, 10**6), min_size=1, max_size=5).map(tuple), max_size=4),
    *[st.dictionaries(names, vertex_pairs, max_size=3)] * 2,
)


@settings(max_examples=150, deadline=None)
@given(data=seam_files)
def test_round_trip_is_exact(data: SeamFile):
    assert parse_seam_file(format_seam_file(data)) == data


def test_hand_written_file(tmp_path):
    path = tmp_path / "g.seam"
    path.write_text(
        "# skirt\n\n"
        "seam side front 0 12 +1 'back piece' 30 18 -1   # right side\n"
        "seam hem front 12 13 1 front 14 15 +1\n"
        "belt front 0 3 5\n"
        "fold front 22 23\ngrain front 23 22\n"
    )
    data = read_seam_file(path)
    assert data.seams[0] == Seam(
        BoundaryRange("front", 0, 12, 1), BoundaryRange("back piece", 30, 18, -1), "side"
    )
    assert data.seams[1].a.direction == 1
    assert data.belt == {"front": (0, 3, 5)}
    assert data.folds == {"front": (22, 23)} and data.grains == {"front": (23, 22)}
    write_seam_file(tmp_path / "again.seam", data)
    assert read_seam_file(tmp_path / "again.seam") == data


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("seam s a 0 1 +1 b 0 1\n", "line 1: a seam line has 9 fields"),
        ("\n# x\nseam s a 0 one +1 b 0 1 +1\n", "line 3: end 'one' is not a whole number"),
        ("seam s a 0 1 +2 b 0 1 +1\n", "direction '\\+2' must be \\+1 or -1"),
        ("seam s a -3 1 +1 b 0 1 +1\n", "start -3 is negative"),
        ("belt a 1\nbelt a 2\n", "line 2: belt points of 'a' given twice"),
        ("stitch a b\n", "unknown line kind 'stitch'"),
        ("fold a 1\n", "line 1: a fold line has 3 fields"),
        ("fold a 1 2\nfold a 3 4\n", "line 2: the fold of 'a' given twice"),
        ("grain a 4 4\n", "a grain runs between two different vertices"),
        ("grain a 4 x\n", "vertex 'x' is not a whole number"),
        ("seam 'open a 0 1 +1 b 0 1 +1\n", "cannot split"),
    ],
)
def test_errors_name_file_and_line(tmp_path, text, match):
    path = tmp_path / "bad.seam"
    path.write_text(text)
    with pytest.raises(FormatError, match=match) as err:
        read_seam_file(path)
    assert err.value.path == str(path)


def test_writer_refuses_names_that_would_break_a_line():
    data = SeamFile([Seam(BoundaryRange("a\nb", 0, 1), BoundaryRange("c", 0, 1), "s")])
    with pytest.raises(FormatError, match="line break"):
        format_seam_file(data)


@settings(max_examples=150, deadline=None)
@given(text=st.text(alphabet="seamblt '\"\\#+-0123456789\n", max_size=80))
def test_property_reader_fails_only_with_format_errors(text):
    try:
        parse_seam_file(text)
    except FormatError:
        pass
