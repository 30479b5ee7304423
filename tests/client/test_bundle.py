"""The scene bundler: every referenced file travels, the unpacked scene loads and checks."""

import sys
import tomllib
import zipfile
from io import BytesIO
from pathlib import Path

import pytest
import tomli_w

from efabric.cli.main import run
from efabric.client.bundle import SCENE_NAME, bundle_scene
from efabric.errors import ConfigError
from efabric.garment.job import check_scene, scene_garment
from efabric.garment.scene import load_scene
from efabric.patterns.pipeline import bundled_garment_files

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCENES = sorted(EXAMPLES.glob("*/scene*.toml"))
sys.path.insert(0, str(EXAMPLES))
from scenes import load_example  # noqa: E402


def _unpack(archive: bytes, folder: Path) -> Path:
    with zipfile.ZipFile(BytesIO(archive)) as zf:
        zf.extractall(folder)
    return folder / SCENE_NAME


def _example(scene_file: Path, real_data: Path, folder: Path) -> Path:
    """The example scene as a file in `folder` that reaches the shared data wherever it is (the
    shipped scenes name it as ../../../shared, beside the checkout; EFABRIC_SHARED may differ)."""
    scene = load_example(scene_file, real_data.parents[1])
    if scene.garment.seams:
        scene.garment.seams = str(scene_file.parent / scene.garment.seams)
    out = folder / "example" / scene_file.name
    out.parent.mkdir(parents=True)
    out.write_text(tomli_w.dumps(scene.model_dump(exclude_none=True)))
    return out


def _source_files(scene_file: Path) -> list[tuple[Path, str]]:
    """(file, key) of every pattern, seam and avatar file the scene names."""
    scene = load_scene(scene_file)
    named = [(p, "pattern") for p in scene.garment.pattern_files]
    named += [(scene.garment.seams, "seams")] if scene.garment.seams else []
    named += [] if scene.avatar.source in ("default", "female", "male") else [(scene.avatar.source, "avatar")]
    return [(scene_file.parent / p, key) for p, key in named]


@pytest.mark.parametrize("scene_file", SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_an_example_scene_unpacks_to_a_scene_that_loads_with_identical_files(scene_file, real_data, tmp_path):
    scene_file = _example(scene_file, real_data, tmp_path)
    unpacked = _unpack(bundle_scene(scene_file), tmp_path / "unpacked")
    scene = load_scene(unpacked)
    check_scene(scene, unpacked.parent)
    original = _source_files(scene_file)
    copied = _source_files(unpacked)
    assert len(copied) == len(original) > 0
    for (a, _), (b, _) in zip(original, copied, strict=True):
        assert b.resolve().is_relative_to(tmp_path / "unpacked") and b.read_bytes() == a.read_bytes()
    assert scene.model_dump() | {"garment": None, "avatar": None} == \
        load_scene(scene_file).model_dump() | {"garment": None, "avatar": None}


@pytest.fixture(scope="module")
def checking_server(tmp_path_factory):
    """The server's API without workers: bundles are unpacked, their scenes checked and queued."""
    from fastapi.testclient import TestClient

    from efabric.server.app import create_app
    from efabric.server.settings import ServerConfig

    config = ServerConfig(data=tmp_path_factory.mktemp("server") / "data", run_jobs=False)
    with TestClient(create_app(config)) as client:
        client.headers["Authorization"] = f"Bearer {client.app.state.store.create_token('alice')}"
        yield client


@pytest.mark.parametrize("scene_file", SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_server_accepts_the_bundle_of_an_example_scene(scene_file, real_data, checking_server, tmp_path):
    scene_file = _example(scene_file, real_data, tmp_path)
    response = checking_server.post("/api/v1/jobs", files={"bundle": ("b.zip", bundle_scene(scene_file))},
                                    data={"label": scene_file.parent.name})
    assert response.status_code == 201, response.text
    assert response.json()["status"] == "queued"


def test_the_same_scene_bundles_to_the_same_bytes_and_a_shared_file_travels_once(tmp_path):
    dxf, seams = bundled_garment_files("skirt")
    (tmp_path / "fabric.toml").write_text(tomli_w.dumps({"name": "mine", "areal_density": 0.3,
                                                         "bending_warp": 3e-6, "bending_weft": 2e-6}))
    scene_file = tmp_path / "scenes" / "my.toml"
    scene_file.parent.mkdir()
    scene_file.write_text(f'[garment]\npattern = ["{dxf}", "{dxf}"]\nseams = "{seams}"\n'
                          '[materials]\ndefault = "../fabric.toml"\npieces = { front = "silk" }\n')
    archive = bundle_scene(scene_file)
    assert bundle_scene(scene_file) == archive
    with zipfile.ZipFile(BytesIO(archive)) as zf:
        names = zf.namelist()
        raw = tomllib.loads(zf.read(SCENE_NAME).decode())
    assert names[0] == SCENE_NAME and len(names) == 4  # the scene, the DXF once, the seams, the fabric
    first, second = raw["garment"]["pattern"]
    assert first == second and first in names and raw["garment"]["seams"] in names
    assert raw["materials"]["default"] in names and raw["materials"]["pieces"] == {"front": "silk"}
    unpacked = _unpack(archive, tmp_path / "unpacked")
    check_scene(load_scene(unpacked), unpacked.parent)


def test_a_project_folder_travels_with_its_layout_and_its_own_material_files(tmp_path):
    dxf, seams = bundled_garment_files("skirt")
    project = tmp_path / "proj"
    imported = ["pattern", "import", str(dxf), "-o", str(project), "--seams", str(seams), "--spacing", "0.1"]
    for args in (imported, ["mesh", str(project)]):
        assert run(args) == 0
    config = tomllib.loads((project / "garment.toml").read_text())
    config["pieces"][0]["material"] = "fabrics/heavy.toml"
    (project / "garment.toml").write_text(tomli_w.dumps(config))
    (project / "fabrics").mkdir()
    (project / "fabrics" / "heavy.toml").write_text(tomli_w.dumps(
        {"name": "heavy", "areal_density": 0.5, "bending_warp": 4e-5, "bending_weft": 3e-5}))
    scene_file = tmp_path / "scene" / "scene.toml"
    scene_file.parent.mkdir()
    scene_file.write_text('[garment]\nproject = "../proj"\n')
    unpacked = _unpack(bundle_scene(scene_file), tmp_path / "unpacked")
    scene = load_scene(unpacked)
    garment = scene_garment(scene, unpacked.parent)
    reference = scene_garment(load_scene(scene_file), scene_file.parent)
    assert sorted(garment.meshes) == sorted(reference.meshes) and garment.seams == reference.seams
    assert garment.materials[config["pieces"][0]["name"]].name == "heavy"
    copied = unpacked.parent / scene.garment.project
    for path in project.rglob("*"):
        if path.is_file():
            assert (copied / path.relative_to(project)).read_bytes() == path.read_bytes()


@pytest.mark.parametrize("garment, key", [
    ('[garment]\npattern = "missing.dxf"', "garment.pattern"),
    ('[garment]\npattern = ["{dxf}", "gone.dxf"]', "garment.pattern.1"),
    ('[garment]\npattern = "{dxf}"\nseams = "missing.seam"', "garment.seams"),
    ('[garment]\nproject = "nowhere"', "garment.project"),
    ('[avatar]\nsource = "body.obj"', "avatar.source"),
    ('[materials]\ndefault = "fabrics/missing.toml"', "materials.default"),
    ('[materials]\npieces = {{ front = "missing.toml" }}', "materials.pieces.front"),
])
def test_a_missing_reference_is_one_line_naming_the_scene_and_the_key(tmp_path, garment, key):
    dxf, _ = bundled_garment_files("skirt")
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(garment.format(dxf=dxf) + "\n")
    with pytest.raises(ConfigError) as err:
        bundle_scene(scene_file)
    assert err.value.path == str(scene_file) and err.value.item == key
    assert "no such" in err.value.problem and "\n" not in err.value.message()
