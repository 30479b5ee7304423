"""The garment project: garment.toml round trips, the project directory written all at once."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import ConfigError
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.project import (
    PROJECT_FILE,
    GarmentProject,
    MeshSettings,
    Operation,
    PieceEntry,
    ProjectFile,
    RegulariseSettings,
    file_stem,
    format_project,
    load_project,
    parse_project,
    save_project,
)
from efabric.patterns.seams import BoundaryRange, Seam

finite = st.floats(allow_nan=False, allow_infinity=False)
text = st.text(max_size=10)
entries = st.builds(
    PieceEntry,
    name=st.text(min_size=1, max_size=10),
    poly=text,
    mesh=text,
    grain=st.tuples(finite, finite),
    quantity=st.integers(0, 9),
    corners=st.lists(st.integers(0, 10**6), max_size=5),
    material=text,
    mirror_line=st.none() | st.lists(st.tuples(finite, finite), min_size=2, max_size=2),
)
configs = st.builds(
    ProjectFile,
    source=text,
    units=st.sampled_from(["", "mm", "cm", "inch", "m"]),
    size=text,
    regularise=st.builds(
        RegulariseSettings,
        corner_angle=finite,
        points_per_side=st.none() | st.integers(0, 50),
        spacing=st.none() | st.floats(min_value=1e-6, max_value=1.0),
    ),
    mesh=st.builds(MeshSettings, min_angle=st.floats(0, 34), max_area=st.none() | st.floats(1e-9, 1.0)),
    pieces=st.lists(entries, max_size=4),
    operations=st.lists(
        st.builds(
            Operation, op=st.sampled_from(["copy", "mirror", "delete", "rename"]), piece=text, new=text
        ),
        max_size=3,
    ),
)


@settings(max_examples=100, deadline=None)
@given(config=configs)
def test_project_file_round_trip_is_exact(config: ProjectFile):
    assert parse_project(format_project(config)) == config


@pytest.mark.parametrize(
    ("text", "item", "match"),
    [
        ("format = 'other'\n", "format", "efabric-garment"),
        ("version = 1\n[mesh]\nmin_angle = 50.0\n", "mesh.min_angle", "less than or equal"),
        ("colour = 'red'\n", "colour", "Extra inputs"),
        ("[[pieces]]\nname = 'a'\n", "pieces.0.poly", "required"),
        ("version = [\n", None, "not valid TOML"),
    ],
)
def test_bad_project_files_name_the_key(text, item, match):
    with pytest.raises(ConfigError, match=match) as err:
        parse_project(text, "g/garment.toml")
    assert err.value.item == item and err.value.path == "g/garment.toml"


def test_file_stems_are_safe_and_distinct():
    taken: set[str] = set()
    assert [file_stem(n, taken) for n in ["Front", "front", "a/b c", "..", "garment"]] == [
        "Front",
        "front_2",
        "a_b_c",
        "piece",
        "garment_2",
    ]


def sample_project() -> GarmentProject:
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    disc = np.column_stack([0.2 * np.cos(t), 0.1 * np.sin(t)])
    front = Piece(
        "Front panel",
        disc,
        grain=(1.0, 1.0),
        corners=(0, 12),
        belt_points=(3,),
        mirror_line=np.array([[0.0, -1.0], [0.0, 1.0]]),
        quantity=2,
    )
    back = Piece("back", disc + 1.0, holes=(disc[::-1] * 0.2 + 1.0,))
    seams = [Seam(BoundaryRange("Front panel", 0, 12), BoundaryRange("back", 12, 0, -1), "side")]
    pattern = Pattern([front, back], source="skirt.dxf", units="mm")
    project = GarmentProject(ProjectFile(source="skirt.dxf", units="mm"), pattern, seams)
    project.meshes["back"] = mesh_piece(back, max_area=0.002)
    return project


def test_project_directory_round_trip(tmp_path):
    project = sample_project()
    project.config = project.config.model_copy(
        update={"pieces": [PieceEntry(name="back", poly="x.poly", material="denim")]}
    )
    save_project(tmp_path / "g", project)
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == [
        "Front_panel.poly",
        "back.1.ele",
        "back.1.node",
        "back.1.poly",
        "back.poly",
        "garment.seam",
        "garment.toml",
    ]
    back = load_project(tmp_path / "g")
    assert back.config.pieces[1].material == "denim", "materials survive a rewrite"
    for a, b in zip(back.pattern.pieces, project.pattern.pieces, strict=True):
        assert a.name == b.name and a.outline.tobytes() == b.outline.tobytes()
        # Piece re-normalises its grain on construction, which may move the last bit once
        np.testing.assert_allclose(a.grain, b.grain, rtol=4e-16)
        assert a.corners == b.corners and a.belt_points == b.belt_points
        assert a.quantity == b.quantity and len(a.holes) == len(b.holes)
    np.testing.assert_array_equal(back.pattern.piece("Front panel").mirror_line, [[0.0, -1.0], [0.0, 1.0]])
    assert back.seams == project.seams
    assert back.meshes["back"].vertices.tobytes() == project.meshes["back"].vertices.tobytes()
    np.testing.assert_array_equal(back.meshes["back"].triangles, project.meshes["back"].triangles)
    # after one load (the grain's last bit settles) saving what was loaded reproduces every byte
    save_project(tmp_path / "g", back)
    before = {p.name: p.read_bytes() for p in (tmp_path / "g").iterdir()}
    save_project(tmp_path / "g", load_project(tmp_path / "g"))
    assert {p.name: p.read_bytes() for p in (tmp_path / "g").iterdir()} == before


def test_dropped_pieces_lose_their_files_and_foreign_folders_are_refused(tmp_path):
    project = sample_project()
    save_project(tmp_path / "g", project)
    (tmp_path / "g" / "notes.txt").write_text("mine")
    project.pattern = Pattern([project.pattern.pieces[0]])
    project.seams, project.meshes = [], {}
    save_project(tmp_path / "g", project)
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == [
        "Front_panel.poly",
        "garment.seam",
        "garment.toml",
        "notes.txt",
    ]
    other = tmp_path / "other"
    other.mkdir()
    (other / "x").write_text("x")
    with pytest.raises(ConfigError, match="not empty"):
        save_project(other, project)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [], "no temporary folder left"


def test_belt_points_for_unknown_piece_are_an_error(tmp_path):
    save_project(tmp_path / "g", sample_project())
    with open(tmp_path / "g" / "garment.seam", "a") as f:
        f.write("belt ghost 1 2\n")
    with pytest.raises(ConfigError, match="does not have"):
        load_project(tmp_path / "g")
    assert (tmp_path / "g" / PROJECT_FILE).exists()


def test_stale_mesh_and_duplicate_names_are_refused(tmp_path):
    save_project(tmp_path / "g", sample_project())
    poly = (tmp_path / "g" / "back.poly").read_text()
    (tmp_path / "g" / "back.poly").write_text(poly.replace("0 1.2 1.0 1", "0 1.25 1.0 1", 1))
    with pytest.raises(ConfigError, match="mesh does not match"):
        load_project(tmp_path / "g")
    save_project(tmp_path / "h", sample_project())
    text = (tmp_path / "h" / PROJECT_FILE).read_text()
    (tmp_path / "h" / PROJECT_FILE).write_text(text.replace('name = "back"', 'name = "Front panel"'))
    with pytest.raises(ConfigError, match="two pieces have this name"):
        load_project(tmp_path / "h")


@settings(max_examples=100, deadline=None)
@given(text=st.text(alphabet="[]=\"' \nabcdefmnoprstuv_.0123456789-", max_size=120))
def test_property_reader_fails_only_with_config_errors(text):
    try:
        parse_project(text)
    except ConfigError:
        pass
