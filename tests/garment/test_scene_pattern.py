"""A scene's [garment] naming pattern files directly: DXF (+ seams file, unfold) or GarmentCode JSON."""

import shutil

import numpy as np
import pytest

from efabric.cli.main import run
from efabric.errors import ConfigError, PatternError
from efabric.garment.job import scene_garment, scene_placements
from efabric.garment.scene import load_scene
from efabric.patterns.pipeline import bundled_garment_files, prepare_garment, read_pattern_files


def _scene(tmp_path, garment: str):
    path = tmp_path / "scene.toml"
    path.write_text(f"[garment]\n{garment}\n", encoding="utf-8")
    return load_scene(path)


def test_a_dxf_and_seam_file_named_by_the_scene_give_the_bundled_garment(tmp_path):
    dxf, seams = bundled_garment_files("skirt")
    shutil.copy(dxf, tmp_path / "my skirt.dxf")
    shutil.copy(seams, tmp_path / "skirt.seam")
    scene = _scene(tmp_path, 'pattern = "my skirt.dxf"\nseams = "skirt.seam"\nspacing = 0.06')
    garment = scene_garment(scene, tmp_path)
    pattern, reference, meshes = prepare_garment("skirt", spacing=0.06)
    assert garment.pattern.names() == pattern.names()
    assert garment.seams == reference and len(reference) > 2
    for name, mesh in meshes.items():
        np.testing.assert_array_equal(garment.meshes[name].vertices, mesh.vertices)
    assert garment.placements == {}


@pytest.mark.parametrize("garment, problem", [
    ('project = "p"\npattern = "a.dxf"', "a project folder or a pattern file, not both"),
    ('seams = "a.seam"', "seams goes with a pattern file"),
    ("unfold = true", "unfold goes with a pattern file"),
    ("pattern = []", "empty list"),
    ('pattern = "a.dxf"\nunits = "furlong"', "garment.units"),
])
def test_inconsistent_garment_sources_are_refused_on_load(tmp_path, garment, problem):
    with pytest.raises(ConfigError, match=problem) as err:
        _scene(tmp_path, garment)
    assert "scene.toml" in str(err.value)


def test_pattern_files_are_joined_and_a_repeated_piece_name_names_the_file(tmp_path):
    skirt, _ = bundled_garment_files("skirt")
    dress, _ = bundled_garment_files("dress")
    both, _ = read_pattern_files([skirt, dress])
    names = read_pattern_files(skirt)[0].names() + read_pattern_files(dress)[0].names()
    assert both.names() == names
    shutil.copy(skirt, tmp_path / "again.dxf")
    with pytest.raises(PatternError, match="also in skirt.dxf") as err:
        read_pattern_files([skirt, tmp_path / "again.dxf"])
    assert "again.dxf" in str(err.value)
    shutil.copy(dress, tmp_path / "dress again.dxf")
    with pytest.raises(PatternError, match="also in dress.dxf") as err:  # the file it came from
        read_pattern_files([skirt, dress, tmp_path / "dress again.dxf"])
    assert "dress again.dxf" in str(err.value)


def test_a_garmentcode_pattern_brings_its_own_placement_and_refuses_a_seam_file(real_data, tmp_path):
    spec = real_data / "garmentcode" / "dress_pencil_specification.json"
    shutil.copy(spec, tmp_path / "dress.json")
    garment = scene_garment(_scene(tmp_path, 'pattern = "dress.json"\nspacing = 0.08\nlift = 0.1'), tmp_path)
    assert set(garment.placements) == set(garment.meshes) and garment.seams
    placed = scene_placements(load_scene(tmp_path / "scene.toml"), garment, None)
    # GarmentCode's transforms, lifted by 0.1 m, win over the name-based slots
    assert all(p.transform is not None for p in placed.values())
    assert all(p.transform[2][3] > 0.1 for p in placed.values())
    with pytest.raises(ConfigError, match="comes alone"):
        scene_garment(_scene(tmp_path, 'pattern = "dress.json"\nseams = "x.seam"'), tmp_path)


def test_the_scene_unfolds_half_pieces_of_an_accumark_file(real_data, tmp_path):
    tank = real_data / "ksons-astm-parser" / "WM SLIM TANK.DXF"
    half = scene_garment(_scene(tmp_path, f'pattern = "{tank.as_posix()}"\nspacing = 0.06'), tmp_path)
    whole = scene_garment(_scene(tmp_path, f'pattern = "{tank.as_posix()}"\nspacing = 0.06\nunfold = true'),
                          tmp_path)
    for piece in half.pattern.pieces:
        assert whole.pattern.piece(piece.name).area == pytest.approx(2 * piece.area, rel=1e-4)  # resampled


def test_pattern_plot_draws_a_pattern_file_as_read(real_data, tmp_path, capsys):
    tank = real_data / "ksons-astm-parser" / "WM SLIM TANK.DXF"
    out = tmp_path / "tank.png"
    assert run(["pattern", "plot", str(tank), "-o", str(out), "--indices", "--json"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert '"notches": 6' in capsys.readouterr().out  # 3 a half piece, as the DXF's layer 4 holds


def test_a_scene_dresses_a_parametric_body_of_its_own_measurements(tmp_path):
    from efabric.garment.job import scene_avatar

    path = tmp_path / "scene.toml"
    path.write_text('[avatar]\nsource = "female"\nmeasurements = { waist = 0.72, hip = 0.99 }\n',
                    encoding="utf-8")
    body = scene_avatar(load_scene(path), tmp_path)
    # generate_body calibrates the mesh's tape-measure girths to the targets; the bust stays the preset's
    assert body.sections["waist"].girth == pytest.approx(0.72, rel=0.01)
    assert body.sections["hip"].girth == pytest.approx(0.99, rel=0.01)
    assert body.sections["bust"].girth == pytest.approx(0.92, rel=0.01)
    path.write_text('[avatar]\nsource = "female"\nmeasurements = { waist = 1.2 }\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="avatar.measurements: the waist must be smaller"):
        scene_avatar(load_scene(path), tmp_path)
    path.write_text('[avatar]\nsource = "body.obj"\nmeasurements = { hip = 1.0 }\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="source must be default, female or male"):
        load_scene(path)
