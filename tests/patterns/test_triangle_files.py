"""Triangle .node/.ele/.poly: exact round trips, Shewchuk's spec examples, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from efabric.errors import FormatError
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.pieces import Piece
from efabric.patterns.textfile import write_text
from efabric.patterns.triangle_files import (
    EleFile,
    NodeFile,
    PolyFile,
    files_mesh,
    format_ele,
    format_node,
    format_poly,
    mesh_files,
    piece_poly,
    poly_piece,
    read_ele,
    read_node,
    read_poly,
)

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def node_files(draw, min_size: int = 0) -> NodeFile:
    n = draw(st.integers(min_size, 12))
    k = draw(st.integers(0, 2))
    points = draw(arrays(float, (n, 2), elements=finite))
    attrs = draw(arrays(float, (n, k), elements=finite))
    markers = draw(st.none() | arrays(int, (n,), elements=st.integers(-5, 5)))
    return NodeFile(points, attrs, markers, draw(st.sampled_from([0, 1])))


def assert_nodes_equal(a: NodeFile, b: NodeFile) -> None:
    np.testing.assert_array_equal(a.points, b.points)
    assert a.points.tobytes() == b.points.tobytes(), "bit-for-bit, signed zeros included"
    assert a.attributes.shape == b.attributes.shape
    np.testing.assert_array_equal(a.attributes, b.attributes)
    assert (a.markers is None) == (b.markers is None)
    if a.markers is not None:
        np.testing.assert_array_equal(a.markers, b.markers)
    assert a.first_index == (b.first_index if len(b.points) else 0)


@settings(max_examples=60, deadline=None)
@given(nodes=node_files())
def test_node_round_trip_is_exact(tmp_path_factory, nodes: NodeFile):
    path = tmp_path_factory.mktemp("n") / "a.node"
    write_text(path, format_node(nodes))
    assert_nodes_equal(read_node(path), nodes)


@settings(max_examples=60, deadline=None)
@given(
    m=st.integers(0, 10),
    per=st.sampled_from([3, 6]),
    k=st.integers(0, 2),
    first=st.sampled_from([0, 1]),
    data=st.data(),
)
def test_ele_round_trip_is_exact(tmp_path_factory, m, per, k, first, data):
    tri = data.draw(arrays(int, (m, per), elements=st.integers(0, 10_000)))
    attrs = data.draw(arrays(float, (m, k), elements=finite))
    path = tmp_path_factory.mktemp("e") / "a.ele"
    write_text(path, format_ele(EleFile(tri, attrs, first)))
    back = read_ele(path)
    np.testing.assert_array_equal(back.triangles, tri)
    np.testing.assert_array_equal(back.attributes, attrs)
    assert back.first_index == (first if m else 0)


@settings(max_examples=60, deadline=None)
@given(nodes=node_files(min_size=2), data=st.data())
def test_poly_round_trip_is_exact(tmp_path_factory, nodes: NodeFile, data):
    n = len(nodes.points)
    s = data.draw(st.integers(0, 8))
    segs = data.draw(arrays(int, (s, 2), elements=st.integers(0, n - 1)))
    marks = data.draw(st.none() | arrays(int, (s,), elements=st.integers(0, 9)))
    holes = data.draw(arrays(float, (data.draw(st.integers(0, 3)), 2), elements=finite))
    regions = data.draw(arrays(float, (data.draw(st.integers(0, 2)), 4), elements=finite))
    poly = PolyFile(nodes, segs, marks, holes, regions)
    path = tmp_path_factory.mktemp("p") / "a.poly"
    write_text(path, format_poly(poly))
    back = read_poly(path)
    assert_nodes_equal(back.nodes, nodes)
    np.testing.assert_array_equal(back.segments, segs)
    assert (back.segment_markers is None) == (marks is None)
    if marks is not None:
        np.testing.assert_array_equal(back.segment_markers, marks)
    np.testing.assert_array_equal(back.holes, holes)
    np.testing.assert_array_equal(back.regions, regions)


# The square-with-a-hole example of Triangle's .poly documentation (1-based, comments, markers).
SPEC_POLY = """\
# A box with eight vertices in 2D, no attribute, one boundary marker.
8 2 0 1
 # Outer box has these vertices:
 1   0 0   0
 2   0 3   0
 3   3 0   0
 4   3 3   33     # A special marker for this vertex.
 # Inner square has these vertices:
 5   1 1   0
 6   1 2   0
 7   2 1   0
 8   2 2   0
# Five segments with boundary markers.
5 1
 1   1 2   5      # Left side of outer box.
 # Square hole has these segments:
 2   5 7   0
 3   7 8   0
 4   8 6   10
 5   6 5   0
# One hole in the middle of the inner square.
1
 1   1.5 1.5
"""


def test_reads_the_specification_example(tmp_path):
    path = tmp_path / "box.poly"
    path.write_text(SPEC_POLY)
    poly = read_poly(path)
    assert poly.nodes.first_index == 1
    np.testing.assert_array_equal(poly.nodes.points[3], [3.0, 3.0])
    assert poly.nodes.markers[3] == 33
    np.testing.assert_array_equal(poly.segments[0], [0, 1])
    np.testing.assert_array_equal(poly.segment_markers, [5, 0, 0, 10, 0])
    np.testing.assert_array_equal(poly.holes, [[1.5, 1.5]])
    assert read_poly(path).segments.tolist() == poly.segments.tolist()
    # written back 1-based and re-read gives the same content
    write_text(tmp_path / "again.poly", format_poly(poly))
    again = read_poly(tmp_path / "again.poly")
    np.testing.assert_array_equal(again.segments, poly.segments)
    assert format_poly(again) == format_poly(poly)


def test_piece_and_mesh_round_trip_through_files(tmp_path):
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    outline = np.column_stack([0.3 * np.cos(t), 0.2 * np.sin(t)])
    hole = np.column_stack([0.05 * np.cos(-t[::4]), 0.05 * np.sin(-t[::4])]) + [0.1, 0.0]
    piece = Piece("p", outline, holes=(hole,), belt_points=(0, 5))
    write_text(tmp_path / "p.poly", format_poly(piece_poly(piece)))
    back = poly_piece(read_poly(tmp_path / "p.poly"), "p")
    assert back.outline.tobytes() == piece.outline.tobytes()
    assert back.holes[0].tobytes() == piece.holes[0].tobytes()

    mesh = mesh_piece(piece, max_area=0.001)
    nodes, ele, poly = mesh_files(mesh)
    for ext, text in (
        (".1.node", format_node(nodes)),
        (".1.ele", format_ele(ele)),
        (".1.poly", format_poly(poly)),
    ):
        write_text(tmp_path / f"p{ext}", text)
    again = files_mesh(
        "p",
        read_node(tmp_path / "p.1.node"),
        read_ele(tmp_path / "p.1.ele"),
        read_poly(tmp_path / "p.1.poly"),
        mesh.grain,
    )
    assert again.vertices.tobytes() == mesh.vertices.tobytes()
    np.testing.assert_array_equal(again.triangles, mesh.triangles)
    np.testing.assert_array_equal(again.boundary, mesh.boundary)
    np.testing.assert_array_equal(again.holes[0], mesh.holes[0])
    np.testing.assert_array_equal(again.belt, [0, 5])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("3 2 0 0\n0 0 0\n1 1 0\n", "file ends before vertex"),
        ("2 3 0 0\n0 0 0\n1 1 0\n", "dimension must be 2"),
        ("2 2 0 0\n0 0 0\n2 1 0\n", "numbered consecutively"),
        ("2 2 0 0\n0 0 x\n1 1 0\n", "expected numbers"),
        ("1 2 0 0\n0 0 0 7\n", "expected 3 numbers, found 4"),
        ("1 2 0 0\n0 0 0\n5\n", "unexpected extra content"),
    ],
)
def test_bad_node_files_name_the_line(tmp_path, text, match):
    path = tmp_path / "bad.node"
    path.write_text(text)
    with pytest.raises(FormatError, match=match) as err:
        read_node(path)
    assert str(path) in str(err.value)


def test_bad_poly_segments_and_open_loops(tmp_path):
    path = tmp_path / "bad.poly"
    path.write_text("3 2 0 0\n0 0 0\n1 1 0\n2 0 1\n1 0\n0 0 7\n0\n")
    with pytest.raises(FormatError, match="does not exist"):
        read_poly(path)
    path.write_text("3 2 0 0\n0 0 0\n1 1 0\n2 0 1\n2 0\n0 0 1\n1 1 2\n0\n")
    with pytest.raises(FormatError, match="closed loops"):
        poly_piece(read_poly(path), "x", path)


@settings(max_examples=80, deadline=None)
@given(text=st.text(alphabet="0123456789 .-#e\nx", max_size=80))
def test_property_reader_never_crashes_on_junk(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("j") / "j.poly"
    path.write_text(text)
    try:
        read_poly(path)
    except FormatError:
        pass
