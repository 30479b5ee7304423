"""The pattern command line: import, piece operations, seams, mesh; --json; bad input -> exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from efabric.cli.main import run as cli_run
from efabric.patterns.mesh import triangle_angles
from efabric.patterns.pipeline import bundled_garment_files
from efabric.patterns.project import load_project
from efabric.patterns.samples import Measurements
from efabric.patterns.seams import BoundaryRange, parse_range

GARMENTS = bundled_garment_files("skirt")[0].parent


def run(capsys, *args) -> tuple[int, str, str]:
    """`efabric ARGS` in this process: (exit status, stdout, stderr)."""
    code = cli_run([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def import_skirt(capsys, out: Path, *options: str) -> tuple[int, str, str]:
    """`efabric pattern import <bundled skirt.dxf> -o OUT OPTIONS... --json`."""
    return run(capsys, "pattern", "import", GARMENTS / "skirt.dxf", "-o", out, *options, "--json")


@pytest.fixture
def skirt(tmp_path, capsys) -> Path:
    code, _, err = import_skirt(capsys, tmp_path / "skirt")
    assert code == 0, err
    return tmp_path / "skirt"


def test_import_json_figures(tmp_path, capsys):
    code, out, _ = import_skirt(
        capsys, tmp_path / "s", "--seams", str(GARMENTS / "skirt.seam"), "--spacing", "0.03"
    )
    assert code == 0
    data = json.loads(out)
    assert [p["name"] for p in data["pieces"]] == ["skirt_front", "skirt_back", "waistband"]
    assert data["seams"] == 5
    band = data["pieces"][2]
    assert set(band) == {"name", "area_m2", "perimeter_m", "vertices", "holes", "grain_deg", "quantity"}
    m = Measurements()  # the band is the skirt's waist (with ease) by the band's height
    assert band["area_m2"] == pytest.approx((m.waist + m.ease_waist) * m.waistband_height, rel=1e-9)
    assert band["grain_deg"] == pytest.approx(90.0)
    project = load_project(tmp_path / "s")
    assert project.config.regularise.spacing == 0.03
    band_piece = project.pattern.piece("waistband")
    top = np.flatnonzero(np.isclose(band_piece.outline[:, 1], band_piece.outline[:, 1].max()))
    assert sorted(band_piece.belt_points) == top.tolist()  # the whole top edge, regularised


def test_points_per_side_gives_that_many_points_on_each_side(tmp_path, capsys):
    code, out, _ = import_skirt(capsys, tmp_path / "s", "--points-per-side", "3")
    assert code == 0
    # the waistband is a rectangle with 5 side ends (one on its lower edge): 5 sides x 4 segments
    assert json.loads(out)["pieces"][2]["vertices"] == 20


def test_piece_operations(skirt, capsys):
    text = (skirt / "garment.toml").read_text()
    (skirt / "garment.toml").write_text(text.replace('material = ""', 'material = "denim"', 1))
    code, out, _ = run(capsys, "pattern", "copy", skirt, "skirt_front", "pocket", "--json")
    assert code == 0 and [p["name"] for p in json.loads(out)["pieces"]][-1] == "pocket"
    assert run(capsys, "pattern", "mirror", skirt, "pocket", "--as", "pocket_left")[0] == 0
    assert run(capsys, "pattern", "rename", skirt, "pocket_left", "left")[0] == 0
    code, out, _ = run(capsys, "pattern", "delete", skirt, "pocket", "--json")
    names = [p["name"] for p in json.loads(out)["pieces"]]
    assert names == ["skirt_front", "skirt_back", "waistband", "left"]
    project = load_project(skirt)
    front, left = project.pattern.piece("skirt_front"), project.pattern.piece("left")
    # the skirt panel is symmetric about its grain line: the mirror image has the same area and extent
    assert left.area == pytest.approx(front.area, rel=1e-12)
    np.testing.assert_allclose(np.sort(left.outline[:, 1]), np.sort(front.outline[:, 1]), atol=1e-12)
    assert [o.op for o in project.config.operations] == ["copy", "mirror", "rename", "delete"]
    assert [e.material for e in project.config.pieces] == ["denim", "", "", "denim"]
    assert not (skirt / "pocket.poly").exists()


def test_parse_range_notation():
    assert parse_range("front:3-10") == BoundaryRange("front", 3, 10, 1)
    assert parse_range("a:b:10-3:rev") == BoundaryRange("a:b", 10, 3, -1)
    for bad in ("front", "front:3", ":1-2", "front:1-x"):
        with pytest.raises(Exception, match="PIECE:START-END"):
            parse_range(bad)


def test_seam_add_check_and_mesh(skirt, capsys):
    project = load_project(skirt)
    front = project.pattern.piece("skirt_front")
    c = front.corners  # hem left, hem right, waist right, waist left
    back = project.pattern.piece("skirt_back").corners
    code, out, err = run(
        capsys,
        "seam",
        "add",
        skirt,
        "--a",
        f"skirt_front:{c[1]}-{c[2]}",
        "--b",
        f"skirt_back:{back[0]}-{back[3]}:rev",
        "--name",
        "side",
        "--json",
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["length_a_m"] == pytest.approx(data["length_b_m"], rel=1e-12) and data["warnings"] == []
    code, out, _ = run(capsys, "seam", "check", skirt, "--json")
    assert code == 0 and json.loads(out) == {"seams": 1, "problems": []}
    # waist of the front (shorter count) against the whole waistband bottom: needs --resample
    code, _, err = run(
        capsys, "seam", "add", skirt, "--a", "waistband:0-36", "--b", f"skirt_front:{c[3]}-{c[2]}:rev"
    )
    assert code == 2 and "use --resample" in err and err.count("\n") == 1
    code, out, _ = run(
        capsys,
        "seam",
        "add",
        skirt,
        "--a",
        "waistband:0-36",
        "--b",
        f"skirt_front:{c[3]}-{c[2]}:rev",
        "--resample",
        "--json",
    )
    assert code == 0 and json.loads(out)["warnings"]  # lengths differ (front waist only): reported
    code, out, _ = run(capsys, "seam", "check", skirt, "--json")
    assert code == 1 and [p["kind"] for p in json.loads(out)["problems"]] == ["length"]
    assert run(capsys, "seam", "belt", skirt, "waistband", "40", "41")[0] == 0

    code, out, err = run(capsys, "mesh", skirt, "--min-angle", "25", "--edge-length", "0.03", "--json")
    assert code == 0, err
    rows = json.loads(out)["pieces"]
    assert {
        "name",
        "nodes",
        "triangles",
        "min_angle_deg",
        "sharp_corner_triangles",
        "boundary_preserved",
    } <= set(rows[0])
    assert all(r["boundary_preserved"] and r["min_angle_deg"] >= 25 for r in rows)
    project = load_project(skirt)
    assert set(project.meshes) == {"skirt_front", "skirt_back", "waistband"}
    m = project.meshes["skirt_front"]
    assert triangle_angles(m.vertices, m.triangles).min() >= 25
    assert list(m.belt) == [] and list(project.meshes["waistband"].belt) == [40, 41]
    assert (skirt / "waistband.1.ele").exists() and project.config.mesh.edge_length == 0.03


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["pattern", "import", "{missing}", "-o", "{out}"], "no such file"),
        (["pattern", "import", "{bad_dxf}", "-o", "{out}"], "bad.dxf"),
        (["pattern", "import", "{txt}", "-o", "{out}"], "unknown pattern file type"),
        (
            ["pattern", "import", "{dxf}", "-o", "{out}", "--spacing", "0.1", "--points-per-side", "2"],
            "not both",
        ),
        (["pattern", "import", "{dxf}", "-o", "{out}", "--seams", "{bad_seam}"], "no piece named 'ghost'"),
    ],
)
def test_bad_import_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, match):
    (tmp_path / "bad.dxf").write_text("0\nSECTION\n2\nENTITIES\n0\nLWPOLYLINE\n")
    (tmp_path / "x.txt").write_text("x")
    (tmp_path / "bad.seam").write_text("seam s ghost 0 1 +1 waistband 0 1 +1\n")
    names = {
        "missing": tmp_path / "nope.dxf",
        "out": tmp_path / "out",
        "bad_dxf": tmp_path / "bad.dxf",
        "txt": tmp_path / "x.txt",
        "dxf": GARMENTS / "skirt.dxf",
        "bad_seam": tmp_path / "bad.seam",
    }
    code, out, err = run(capsys, *(a.format(**names) for a in args))
    assert code == 2
    assert err.startswith("efabric: ") and err.count("\n") == 1 and match in err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.dxf", "bad.seam", "x.txt"]


def test_bad_edits_leave_the_project_untouched(skirt, capsys):
    before = {p.name: p.read_bytes() for p in skirt.iterdir()}
    for args in (
        ["pattern", "copy", skirt, "ghost", "x"],
        ["pattern", "mirror", skirt, "waistband", "--about", "mirror"],
        ["pattern", "rename", skirt, "waistband", "skirt_back"],
        ["seam", "add", skirt, "--a", "waistband:0-999", "--b", "skirt_back:0-3"],
        ["seam", "add", skirt, "--a", "ghost:0-2", "--b", "skirt_back:0-2"],
        ["mesh", skirt, "--min-angle", "40"],
        ["mesh", skirt, "--max-area", "0.01", "--edge-length", "0.1"],
    ):
        code, _, err = run(capsys, *args)
        assert code == 2 and err.count("\n") == 1, (args, err)
    assert {p.name: p.read_bytes() for p in skirt.iterdir()} == before


def test_plot_writes_a_png(skirt, tmp_path, capsys):
    code, out, _ = run(capsys, "pattern", "plot", skirt, "-o", tmp_path / "p.png", "--json")
    assert code == 0 and json.loads(out)["pieces"] == 3
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(capsys, "pattern", "plot", skirt, "-o", tmp_path / "p.svg")
    assert code == 2 and "PNG" in err and not (tmp_path / "p.svg").exists()


def test_every_command_has_help(capsys):
    for args in (
        ["pattern", "import"],
        ["pattern", "mirror"],
        ["pattern", "plot"],
        ["seam", "add"],
        ["seam", "check"],
        ["seam", "belt"],
        ["mesh"],
    ):
        code, out, _ = run(capsys, *args, "--help")
        assert code == 0 and "Usage" in out and "--json" in out


def test_real_garmentcode_shirt_through_the_command_line(real_data, tmp_path, capsys):
    spec = real_data / "garmentcode" / "shirt_mean_specification.json"
    if not spec.is_file():
        pytest.skip("shirt_mean_specification.json is not in ../shared/data/real/garmentcode")
    code, out, _ = run(
        capsys, "pattern", "import", spec, "-o", tmp_path / "shirt", "--spacing", "0.02", "--json"
    )
    assert code == 0 and json.loads(out)["seams"] == 18
    code, out, _ = run(capsys, "seam", "check", tmp_path / "shirt", "--json")
    assert code == 0 and json.loads(out)["problems"] == []  # stitches become equal-count seams
    code, out, _ = run(capsys, "mesh", tmp_path / "shirt", "--json")
    rows = json.loads(out)["pieces"]
    assert code == 0 and len(rows) == 8
    assert all(r["boundary_preserved"] and r["area_relative_error"] < 1e-9 for r in rows)
    assert all(r["min_angle_deg"] >= 28 and r["below_bound_triangles"] == 0 for r in rows)
