"""GarmentCode / Garment-Pattern-Generator JSON: real specs (panel and stitch counts, seams,
3D placement), analytic curve areas, orientation, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from efabric.errors import PatternError
from efabric.patterns.garmentcode import load_garmentcode, read_garmentcode
from efabric.patterns.pieces import polygon_area
from efabric.patterns.seams import range_length
from efabric.patterns.validate import segment_crossings

TOL = 0.5e-3

# file -> (panels, stitches); counts from the pattern-data-sources table
REAL = {
    "garmentcode/shirt_mean_specification.json": (8, 18),
    "garmentcode/hoody_mean_specification.json": (6, 12),
    "garmentcode/dress_pencil_specification.json": (6, 23),
    "garmentcode/js_mean_all_specification.json": (12, 57),
    "garment-pattern-generator/tee.json": (6, 12),
    "garment-pattern-generator/skirt_4_panels.json": (4, 8),
    "garment-pattern-generator/pants_straight_sides.json": (4, 6),
    "garment-pattern-generator/dress_sleeveless.json": (4, 10),
}
# specs whose stitched edges are drafted to equal length (the others gather or ease on purpose)
EQUAL_LENGTH = {
    "garmentcode/shirt_mean_specification.json",
    "garmentcode/hoody_mean_specification.json",
    "garment-pattern-generator/tee.json",
    "garment-pattern-generator/pants_straight_sides.json",
    "garment-pattern-generator/dress_sleeveless.json",
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_specs(real_data, name):
    spec = load_garmentcode(real_data / name)
    n_panels, n_stitches = REAL[name]
    assert len(spec.pattern.pieces) == n_panels and len(spec.seams) == n_stitches
    raw = json.loads((real_data / name).read_text())["pattern"]["panels"]
    for piece in spec.pattern.pieces:
        assert polygon_area(piece.outline) > 0 and not segment_crossings(piece.outline)
        assert len(piece.corners) == len(raw[piece.name]["edges"])
        # every panel vertex is an outline vertex
        scale = 1.0 / json.loads((real_data / name).read_text())["properties"]["units_in_meter"]
        verts = np.asarray(raw[piece.name]["vertices"]) * scale
        d = np.hypot(*(verts[:, None, :] - piece.outline[None]).transpose(2, 0, 1)).min(axis=1)
        used = {i for e in raw[piece.name]["edges"] for i in e["endpoints"]}
        assert np.all(d[sorted(used)] < 1e-12)
    for seam in spec.seams:
        a, b = spec.pattern.piece(seam.a.piece), spec.pattern.piece(seam.b.piece)
        assert len(seam.a.indices(len(a.outline))) == len(seam.b.indices(len(b.outline)))
        if name in EQUAL_LENGTH:
            assert range_length(a, seam.a) == pytest.approx(range_length(b, seam.b), abs=1e-3)


@pytest.mark.parametrize("name", [n for n in sorted(REAL) if n.startswith("garmentcode/")])
def test_stitch_orientation_agrees_with_3d_placement(real_data, name):
    # GarmentCode's default (end of edge 1 meets start of edge 2) should put sewn vertex pairs nearer
    # each other in the 3D placement than the opposite pairing does
    spec = load_garmentcode(real_data / name)
    agree = 0
    for seam in spec.seams:
        a, b = spec.pattern.piece(seam.a.piece), spec.pattern.piece(seam.b.piece)
        xa = spec.placements[a.name].to_3d(a.outline[seam.a.indices(len(a.outline))])
        xb = spec.placements[b.name].to_3d(b.outline[seam.b.indices(len(b.outline))])
        agree += np.linalg.norm(xa - xb, axis=1).mean() <= np.linalg.norm(xa - xb[::-1], axis=1).mean()
    assert agree >= 0.8 * len(spec.seams)


def test_commented_template_spec(real_data):
    pattern, seams = read_garmentcode(
        real_data / "garment-pattern-generator" / "template_spec_with_comments.json"
    )
    assert pattern.names() == ["front", "back"] and len(seams) == 2
    # units_in_meter 300: the back trapezoid is (110 + 264) / 2 x 180 units
    assert pattern.piece("back").area == pytest.approx((110 + 264) / 2 * 180 / 300**2, rel=1e-12)


def spec_file(tmp_path, panels, stitches=(), units=100, name="spec.json"):
    path = tmp_path / name
    data = {
        "pattern": {"panels": panels, "stitches": list(stitches)},
        "properties": {"units_in_meter": units},
    }
    path.write_text(json.dumps(data))
    return path


def square(curvature=None, flip=False):
    """A 100 x 100 unit square panel whose edge 0 (bottom, left to right) may be curved."""
    verts = [[0, 0], [100, 0], [100, 100], [0, 100]]
    edges = [{"endpoints": [0, 1]}, {"endpoints": [1, 2]}, {"endpoints": [2, 3]}, {"endpoints": [3, 0]}]
    if curvature is not None:
        edges[0]["curvature"] = curvature
    if flip:  # clockwise traversal
        edges = [{**e, "endpoints": e["endpoints"][::-1]} for e in reversed(edges)]
    return {"vertices": verts, "edges": edges, "translation": [0, 0, 0], "rotation": [0, 0, 0]}


def test_quadratic_edge_area(tmp_path):
    # control point at relative (0.5, -0.3): 30 units below the middle of the bottom edge; the
    # parabola's bulge below the chord has 2/3 of the control triangle's area
    pattern, _ = read_garmentcode(
        spec_file(tmp_path, {"p": square({"type": "quadratic", "params": [[0.5, -0.3]]})})
    )
    exact = 1.0 + 2 / 3 * 0.5 * 1.0 * 0.3
    assert exact - 2 * TOL <= pattern.pieces[0].area <= exact


def test_old_format_bare_control_point(tmp_path):
    pattern, _ = read_garmentcode(spec_file(tmp_path, {"p": square([0.5, 0.3])}))  # bulges inwards
    exact = 1.0 - 2 / 3 * 0.5 * 1.0 * 0.3
    assert exact <= pattern.pieces[0].area <= exact + 2 * TOL


def test_cubic_edge_equals_degree_elevated_quadratic(tmp_path):
    # a cubic with controls 2/3 of the way to the quadratic control point traces the same parabola
    cubic = {"type": "cubic", "params": [[1 / 3, -0.2], [2 / 3, -0.2]]}
    quad = {"type": "quadratic", "params": [[0.5, -0.3]]}
    a = read_garmentcode(spec_file(tmp_path, {"p": square(cubic)}, name="c.json"))[0].pieces[0]
    b = read_garmentcode(spec_file(tmp_path, {"p": square(quad)}, name="q.json"))[0].pieces[0]
    assert a.area == pytest.approx(b.area, abs=2 * TOL)
    assert a.outline[:, 1].min() == pytest.approx(-0.15, abs=TOL)


@pytest.mark.parametrize(("right", "large", "sign"), [(1, 0, 1), (0, 0, -1), (1, 1, 1)])
def test_circle_edge_side_and_size(tmp_path, right, large, sign):
    # radius 100 on a 100 long chord: the minor arc's segment or the rest of the disk
    r = 100.0
    circle = {"type": "circle", "params": [r, large, right]}
    piece = read_garmentcode(spec_file(tmp_path, {"p": square(circle)}))[0].pieces[0]
    rm = r / 100
    segment = rm**2 / 2 * (math.pi / 3 - math.sin(math.pi / 3))
    bulge = math.pi * rm**2 - segment if large else segment
    exact = 1.0 + sign * bulge
    assert piece.area == pytest.approx(exact, abs=2 * math.pi * rm * TOL)
    # right of the bottom edge (walking +x) is below it
    assert (piece.outline[:, 1].min() < -1e-3) == bool(right)


def test_clockwise_panel_is_reversed_and_stitch_ranges_follow(tmp_path):
    panels = {"a": square(), "b": square([0.5, 0.2], flip=True)}
    # b's edge 3 is the reversed bottom edge (from (100, 0) to (0, 0)), curved
    path = spec_file(tmp_path, panels, [[{"panel": "a", "edge": 2}, {"panel": "b", "edge": 3}]])
    spec = load_garmentcode(path)
    b = spec.pattern.piece("b")
    assert polygon_area(b.outline) > 0
    rng = spec.edges["b"][3]
    pts = b.outline[rng.indices(len(b.outline))]
    assert np.allclose(pts[0], [1.0, 0.0]) and np.allclose(pts[-1], [0.0, 0.0]) and len(pts) > 2
    seam = spec.seams[0]
    a = spec.pattern.piece("a")
    ia, ib = seam.a.indices(len(a.outline)), seam.b.indices(len(b.outline))
    assert len(ia) == len(ib)
    # end of edge a.2 (at (0, 1)) meets the start of edge b.3 (at (1, 0))
    assert np.allclose(a.outline[ia[-1]], [0.0, 1.0]) and np.allclose(b.outline[ib[-1]], [1.0, 0.0])


@pytest.mark.parametrize("flag", [None, "right_wrong"])
def test_stitch_pairs_end_to_start_unless_right_wrong(tmp_path, flag):
    # GarmentCode's mesher reverses the first edge's vertex range unless the stitch's third entry
    # is "right_wrong": by default the end of the first edge meets the start of the second
    b = square()
    b["vertices"] = [[x + 200, y] for x, y in b["vertices"]]
    stitch = [{"panel": "a", "edge": 1}, {"panel": "b", "edge": 3}] + ([flag] if flag else [])
    spec = load_garmentcode(spec_file(tmp_path, {"a": square(), "b": b}, [stitch]))
    seam = spec.seams[0]
    pa, pb = spec.pattern.piece("a"), spec.pattern.piece("b")
    ia, ib = np.asarray(seam.a.indices(len(pa.outline))), np.asarray(seam.b.indices(len(pb.outline)))
    # a's edge 1 runs (1, 0) -> (1, 1); b's edge 3 runs (2, 1) -> (2, 0)
    assert np.allclose(pa.outline[ia[[0, -1]]], [[1.0, 0.0], [1.0, 1.0]])
    partners = [[2.0, 0.0], [2.0, 1.0]] if flag is None else [[2.0, 1.0], [2.0, 0.0]]
    assert np.allclose(pb.outline[ib[[0, -1]]], partners)


def test_unknown_stitch_flag_is_an_error(tmp_path):
    stitch = [{"panel": "p", "edge": 0}, {"panel": "p", "edge": 2}, "inside_out"]
    with pytest.raises(PatternError, match=r"spec\.json: stitch 0: unknown stitch flag 'inside_out'"):
        read_garmentcode(spec_file(tmp_path, {"p": square()}, [stitch]))


def test_placement(tmp_path):
    panel = square()
    panel["translation"], panel["rotation"] = [10, 20, 30], [0, 90, 0]
    spec = load_garmentcode(spec_file(tmp_path, {"p": panel}))
    x3 = spec.placements["p"].to_3d(np.array([[1.0, 0.0], [0.0, 1.0]]))
    # 90 degrees about y maps +x to -z
    assert np.allclose(x3, [[0.1, 0.2, -0.7], [0.1, 1.2, 0.3]])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", "not JSON"),
        ('{"pattern": 3}', "no `pattern` object"),
        ('{"pattern": {"panels": {}}}', "missing or empty"),
        ('{"pattern": {"panels": {"p": {}}}, "properties": [100]}', "`properties` must be an object"),
        ('{"pattern": {"panels": {"p": {}}}, "properties": {"units_in_meter": -1}}', "positive number"),
        ('{"pattern": {"panels": {"p": {"vertices": [[0, NaN], [1, 0], [1, 1]], "edges": []}}}}', "finite"),
        ('{"pattern": {"panels": {"p": {"vertices": [[0, 0]], "edges": [{"endpoints": [0, 5]}]}}}}', "p"),
    ],
)
def test_bad_input(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(PatternError, match=rf"bad\.json.*{match}"):
        read_garmentcode(path)


def test_open_loop_and_bad_stitch(tmp_path):
    broken = square()
    broken["edges"][2]["endpoints"] = [2, 0]
    with pytest.raises(PatternError, match=r"spec\.json: p: edge 2 does not end where edge 3 starts"):
        read_garmentcode(spec_file(tmp_path, {"p": broken}))
    stitches = [[{"panel": "p", "edge": 0}, {"panel": "q", "edge": 1}]]
    with pytest.raises(PatternError, match=r"spec\.json: stitch 0: no panel named 'q'"):
        read_garmentcode(spec_file(tmp_path, {"p": square()}, stitches))
    with pytest.raises(PatternError, match=r"unsupported curvature"):
        read_garmentcode(spec_file(tmp_path, {"p": square({"type": "nurbs", "params": []})}))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=500))
def test_random_bytes_raise_pattern_error_only(tmp_path, data):
    path = tmp_path / "junk.json"
    path.write_bytes(data)
    with pytest.raises(PatternError, match=r"junk\.json"):
        read_garmentcode(path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    value=st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(max_size=5),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
    ),
    where=st.sampled_from(["vertices", "edges", "translation", "rotation", "curvature"]),
)
def test_malformed_fields_raise_pattern_error_only(tmp_path, value, where):
    panel = square([0.5, 0.2])
    if where == "curvature":
        panel["edges"][0]["curvature"] = value
    else:
        panel[where] = value
    try:
        read_garmentcode(spec_file(tmp_path, {"p": panel}))
    except PatternError as exc:
        assert "spec.json" in str(exc)


def test_placements_put_panels_around_the_body(real_data):
    # GarmentCode's mean body (metres, y up, facing +z): fronts in front of it, backs behind it,
    # torso panels at chest height, every panel centre within the body's height (sleeves and hoods
    # hang beside the arms and head)
    gc = real_data / "garmentcode"
    with open(gc / "mean_all.obj") as fh:
        body = np.array([line.split()[1:4] for line in fh if line.startswith("v ")], dtype=float)
    lo, hi = body.min(axis=0), body.max(axis=0)
    for name in ("shirt_mean", "hoody_mean", "dress_pencil", "js_mean_all"):
        spec = load_garmentcode(gc / f"{name}_specification.json")
        for piece in spec.pattern.pieces:
            centre = spec.placements[piece.name].to_3d(piece.outline).mean(axis=0)
            assert lo[1] < centre[1] < hi[1]
            if "sleeve" in piece.name or "hood" in piece.name:
                continue  # beside the arms and around the head
            if "ftorso" in piece.name or piece.name.endswith(("_front", "_f", "_f_r", "_f_l")):
                assert centre[2] > hi[2], piece.name
            if "btorso" in piece.name or piece.name.endswith(("_back", "_b", "_b_r", "_b_l")):
                assert centre[2] < lo[2], piece.name
            if "torso" in piece.name:
                assert 0.65 * hi[1] < centre[1] < 0.85 * hi[1], piece.name
