"""Scene configuration: defaults, validation errors that name file and field."""

import pytest

from efabric.errors import ConfigError
from efabric.garment.scene import load_scene


def test_defaults_and_overrides(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text('[simulation]\nduration = 2.0\nsolver = "implicit"\n[loads]\nwind = [1.0, 0.0, 0.0]\n')
    scene = load_scene(p)
    assert scene.simulation.duration == 2.0
    assert scene.simulation.solver == "implicit"
    assert scene.loads.wind == (1.0, 0.0, 0.0)
    assert scene.loads.gravity == (0.0, 0.0, -9.81)
    assert scene.seams.merge_distance == 1e-3


@pytest.mark.parametrize(
    "text, item",
    [
        ("[simulation]\ntime_step = -1\n", "simulation.time_step"),
        ("[simulation]\nsolver = 'rk4'\n", "simulation.solver"),
        ("[simulaton]\nduration = 1\n", "simulaton"),
        ("fixed = ['front']\n", "fixed"),
    ],
)
def test_invalid_fields_are_named(tmp_path, text, item):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_scene(p)
    assert str(p) in str(err.value) and item in str(err.value)


def test_broken_toml_and_missing_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[simulation\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scene(p)
    with pytest.raises(ConfigError, match="not found"):
        load_scene(tmp_path / "none.toml")


def _skirt():
    from efabric.garment.job import PreparedGarment
    from efabric.patterns.pipeline import prepare_garment

    return PreparedGarment(*prepare_garment("skirt", spacing=0.08))


def test_scene_names_library_fabrics_and_files_relative_to_the_scene(tmp_path, monkeypatch):
    import tomli_w

    from efabric.garment.job import scene_materials
    from efabric.lab.library import resolve_material

    garment = _skirt()
    front, back = sorted(garment.meshes)[:2]
    (tmp_path / "fabrics").mkdir()
    mine = {"name": "mine", "areal_density": 0.3, "bending_warp": 3e-6, "bending_weft": 2e-6}
    (tmp_path / "fabrics" / "mine.toml").write_text(tomli_w.dumps(mine))
    p = tmp_path / "scene.toml"
    p.write_text(f'[materials]\ndefault = "feng-l207"\npieces = {{ "{front}" = "fabrics/mine.toml" }}\n')
    monkeypatch.chdir(tmp_path / "fabrics")  # the scene's folder, not the working directory, counts
    mats = scene_materials(load_scene(p), garment, p.parent)
    assert mats[front].name == "mine" and mats[front].areal_density == 0.3
    assert mats[back] == resolve_material("feng-l207") and mats[back].areal_density == 0.2961


def test_project_piece_material_is_used_unless_the_scene_overrides_it():
    from dataclasses import replace

    from efabric.garment.job import scene_materials
    from efabric.garment.scene import Scene
    from efabric.lab.library import resolve_material

    garment = _skirt()
    names = sorted(garment.meshes)
    garment = replace(garment, materials={n: resolve_material("denim") for n in names})
    scene = Scene()
    scene.materials.pieces = {names[0]: "silk"}
    mats = scene_materials(scene, garment)
    assert mats[names[0]].name == "silk" and all(mats[n].name == "denim" for n in names[1:])


def test_unknown_piece_or_material_in_a_scene_is_named(tmp_path):
    from efabric.errors import ConfigError, MaterialError
    from efabric.garment.job import scene_materials
    from efabric.garment.scene import Scene

    garment = _skirt()
    scene = Scene()
    scene.materials.pieces = {"sleeve": "silk"}
    with pytest.raises(ConfigError, match="no such piece") as err:
        scene_materials(scene, garment)
    assert err.value.item == "materials.pieces.sleeve"
    scene.materials.pieces = {}
    scene.materials.default = "cotton-shirtin"
    with pytest.raises(MaterialError, match="did you mean cotton-shirting"):
        scene_materials(scene, garment)


def test_a_project_files_piece_material_reaches_the_cloth(tmp_path):
    """A material named in garment.toml (a file beside the project) is used for that piece."""
    import subprocess
    import sys
    import tomllib

    import tomli_w

    from efabric.garment.job import scene_garment, scene_materials
    from efabric.patterns.pipeline import bundled_garment_files

    dxf, seams = bundled_garment_files("skirt")
    efabric = [sys.executable, "-m", "efabric"]
    for args in (["pattern", "import", str(dxf), "-o", str(tmp_path / "proj"), "--seams", str(seams),
                  "--spacing", "0.08"], ["mesh", str(tmp_path / "proj")]):
        run = subprocess.run([*efabric, *args], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
    toml = tmp_path / "proj" / "garment.toml"
    config = tomllib.loads(toml.read_text())
    config["pieces"][0]["material"] = "heavy.toml"
    toml.write_text(tomli_w.dumps(config))
    heavy = {"name": "heavy", "areal_density": 0.5, "bending_warp": 4e-5, "bending_weft": 3e-5}
    (tmp_path / "proj" / "heavy.toml").write_text(tomli_w.dumps(heavy))
    scene = tmp_path / "scene.toml"
    scene.write_text('[garment]\nproject = "proj"\n[materials]\ndefault = "silk"\n')
    loaded = load_scene(scene)
    garment = scene_garment(loaded, tmp_path)
    mats = scene_materials(loaded, garment, tmp_path)
    first = config["pieces"][0]["name"]
    assert mats[first].name == "heavy" and mats[first].areal_density == 0.5
    assert all(m.name == "silk" for n, m in mats.items() if n != first)
