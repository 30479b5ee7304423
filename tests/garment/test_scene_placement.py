"""A scene's [placement] section: slots with options or explicit transforms, written out and read back."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from efabric.avatar.parametric import default_avatar
from efabric.errors import ConfigError
from efabric.garment.assemble import place_garment
from efabric.garment.job import PreparedGarment, default_placements, run_dressing, scene_placements
from efabric.garment.placement import UPRIGHT, _body_axis, grain_frame, placement_toml
from efabric.garment.scene import Scene, load_scene
from efabric.patterns.pipeline import prepare_garment


@pytest.fixture(scope="module")
def garment():
    return PreparedGarment(*prepare_garment("skirt", spacing=0.08))


@pytest.fixture(scope="module")
def avatar():
    return default_avatar("female")


def _scene(tmp_path, text: str) -> Scene:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return load_scene(path)


def _positions(scene, garment, avatar):
    return place_garment(garment.meshes, scene_placements(scene, garment, avatar), avatar)


def test_no_section_is_the_automatic_placement(garment, avatar):
    assert scene_placements(Scene(), garment, avatar) == default_placements(garment)


def test_written_placement_read_back_gives_the_same_positions(tmp_path, garment, avatar):
    edited = _scene(tmp_path, """
[placement.skirt_front]
rotation = 7.5
flip = true
clearance = 0.041
[placement.skirt_back]
axis = [0.0, 0.0, 1.0]
angle = 180.0
translation = [0.01, 0.3, 0.72]
""")
    for scene in (Scene(), edited):
        placements = scene_placements(scene, garment, avatar)
        text = placement_toml(placements)
        again = _scene(tmp_path, "[garment]\nspacing = 0.08\n" + text)
        assert scene_placements(again, garment, avatar) == placements
        before = place_garment(garment.meshes, placements, avatar)
        after = _positions(again, garment, avatar)
        for name in garment.meshes:
            np.testing.assert_allclose(after[name], before[name], rtol=0, atol=1e-12)
    assert "[placement.waistband]" in text and "anchor = " in text


def test_offset_raises_every_vertex_by_the_offset(tmp_path, garment, avatar):
    base = _positions(Scene(), garment, avatar)
    moved = _positions(_scene(tmp_path, "[placement.skirt_front]\noffset = 0.05\n"), garment, avatar)
    rise = moved["skirt_front"][:, 2] - base["skirt_front"][:, 2]
    np.testing.assert_allclose(rise, 0.05, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(moved["skirt_back"], base["skirt_back"])


def test_rotation_turns_the_piece_about_the_body_axis(tmp_path, garment, avatar):
    base = _positions(Scene(), garment, avatar)["skirt_front"]
    turned = _positions(_scene(tmp_path, "[placement.skirt_front]\nrotation = 30.0\n"), garment, avatar)
    x = turned["skirt_front"]
    c = _body_axis(avatar, 1.0)
    a = np.deg2rad(30.0)
    d = base[:, :2] - c
    expected = c + np.column_stack([np.cos(a) * d[:, 0] - np.sin(a) * d[:, 1],
                                    np.sin(a) * d[:, 0] + np.cos(a) * d[:, 1]])
    np.testing.assert_allclose(x[:, :2], expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x[:, 2], base[:, 2])


def test_flip_mirrors_the_piece(tmp_path, garment, avatar):
    base = _positions(Scene(), garment, avatar)["skirt_front"]
    x = _positions(_scene(tmp_path, "[placement.skirt_front]\nflip = true\n"), garment, avatar)["skirt_front"]
    c = _body_axis(avatar, 1.0)
    mirrored = np.column_stack([2 * c[0] - base[:, 0], base[:, 1:]])
    np.testing.assert_allclose(x, mirrored, rtol=0, atol=1e-9)
    assert not np.allclose(x, base, atol=1e-3)  # the skirt front is not symmetric in its vertex order


def test_clearance_moves_the_piece_out(tmp_path, garment, avatar):
    # (the default girth, 1.1 x the summed widths, is larger than the ellipse: girth 0 lets it fit)
    fitted = _scene(tmp_path, "[placement.skirt_front]\ngirth = 0.0\n")
    base = _positions(fitted, garment, avatar)["skirt_front"]
    text = "[placement.skirt_front]\ngirth = 0.0\nclearance = 0.06\n"
    x = _positions(_scene(tmp_path, text), garment, avatar)["skirt_front"]
    c = _body_axis(avatar, 1.0)
    gained = np.linalg.norm(x[:, :2] - c, axis=1) - np.linalg.norm(base[:, :2] - c, axis=1)
    assert np.all(gained > 0.0) and np.median(gained) == pytest.approx(0.03, abs=0.01)


def test_collar_and_waistband_slots_wrap_around_at_their_landmarks(tmp_path, garment, avatar):
    x = _positions(_scene(tmp_path, '[placement.waistband]\nslot = "collar"\n'), garment, avatar)["waistband"]
    assert x[:, 2].min() == pytest.approx(avatar.landmarks["neck"][2], abs=1e-12)
    same = _positions(_scene(tmp_path, '[placement.waistband]\nslot = "waistband"\n'), garment, avatar)
    np.testing.assert_array_equal(same["waistband"], _positions(Scene(), garment, avatar)["waistband"])
    left = _scene(tmp_path, '[placement.skirt_back]\nslot = "left"\n')
    side = _positions(left, garment, avatar)["skirt_back"]
    assert side[:, 0].mean() > _body_axis(avatar, 1.0)[0] + 0.1  # the person's left is +x


def test_explicit_transform_places_the_flat_piece_exactly(tmp_path, garment, avatar):
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 degrees about z
    t = np.array([0.1, -0.4, 0.8])
    scene = _scene(tmp_path, f"[placement.skirt_front]\nmatrix = {r.tolist()}\ntranslation = {t.tolist()}\n")
    mesh = garment.meshes["skirt_front"]
    p = grain_frame(mesh.vertices, mesh.grain)
    flat = np.column_stack([p, np.zeros(len(p))])
    x = _positions(scene, garment, avatar)["skirt_front"]
    np.testing.assert_allclose(x, flat @ (r @ UPRIGHT).T + t, rtol=0, atol=1e-12)
    # the identity stands the piece up: grain-frame x -> world x, y -> world z
    upright = _scene(tmp_path, "[placement.skirt_front]\ntranslation = [0.0, 0.0, 0.0]\n")
    up = _positions(upright, garment, avatar)
    np.testing.assert_allclose(up["skirt_front"], np.column_stack([p[:, 0], np.zeros(len(p)), p[:, 1]]),
                               rtol=0, atol=1e-15)
    # axis and angle give the same rotation
    turned = _scene(tmp_path, "[placement.skirt_front]\naxis = [0.0, 0.0, 2.0]\nangle = 90.0\n"
                              f"translation = {t.tolist()}\n")
    np.testing.assert_allclose(_positions(turned, garment, avatar)["skirt_front"], x, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("text", "key", "words"), [
    ("offset = nan", "placement.skirt_front.offset", "finite"),
    ("translation = [0.0, inf, 1.0]", "placement.skirt_front.translation.1", "finite"),
    ("matrix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.1, 1.0]]", "placement.skirt_front.matrix",
     "orthonormal"),
    ("matrix = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]", "placement.skirt_front.matrix", "flip"),
    ("matrix = [[1.0, 0.0], [0.0, 1.0]]", "placement.skirt_front.matrix", "3 rows"),
    ("axis = [0.0, 0.0, 0.0]\nangle = 10.0", "placement.skirt_front.axis", "length"),
    ('slot = "sideways"', "placement.skirt_front.slot", "unknown slot"),
    ('slot = "left_arm_side"', "placement.skirt_front.slot", "unknown slot"),
    ('slot = "right_leg_knee"', "placement.skirt_front.slot", "unknown slot"),
    ('slot = "front"\ntranslation = [0.0, 0.0, 1.0]', "placement.skirt_front", "do not go together"),
    ("rotation = 400.0", "placement.skirt_front.rotation", "360"),
    ("height = 1.0", "placement.skirt_front.height", "Extra"),
])
def test_bad_values_are_one_line_errors_naming_the_key(tmp_path, text, key, words):
    with pytest.raises(ConfigError) as err:
        _scene(tmp_path, f"[placement.skirt_front]\n{text}\n")
    message = str(err.value)
    assert "\n" not in message and f": {key}: " in message and words in message, message


def test_unknown_piece_and_landmark_name_the_key(tmp_path, garment, avatar):
    with pytest.raises(ConfigError) as err:
        scene_placements(_scene(tmp_path, "[placement.sleeve]\noffset = 0.1\n"), garment, avatar)
    assert err.value.item == "placement.sleeve"
    assert "skirt_front, skirt_back, waistband" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ConfigError) as err:
        scene_placements(_scene(tmp_path, '[placement.skirt_back]\nlandmark = "knee"\n'), garment, avatar)
    assert err.value.item == "placement.skirt_back.landmark" and "hip" in str(err.value)


def test_a_placement_equal_to_the_default_dresses_the_same(tmp_path, garment, avatar):
    text = "[simulation]\nduration = 0.1\n[garment]\nspacing = 0.08\n"
    plain = _scene(tmp_path, text)
    explicit = _scene(tmp_path, text + placement_toml(default_placements(garment)))
    assert explicit.placement
    a = run_dressing(garment, avatar, plain, tmp_path / "plain")
    b = run_dressing(garment, avatar, explicit, tmp_path / "explicit")
    for key in ("steps", "newton_iterations", "vertices", "largest_seam_gap_m"):
        assert a[key] == b[key], key
    assert json.loads((tmp_path / "explicit" / "summary.json").read_text())["steps"] == a["steps"]


EFABRIC = [sys.executable, "-m", "efabric"]


def test_simulate_writes_the_placement_it_used(tmp_path, garment, avatar):
    scene = tmp_path / "scene.toml"
    scene.write_text("[simulation]\nduration = 0.05\n[garment]\nspacing = 0.08\n"
                     "[placement.skirt_front]\nrotation = 5.0\n")
    written = tmp_path / "placement.toml"
    run = subprocess.run([*EFABRIC, "simulate", str(scene), "-o", str(tmp_path / "out"), "--json",
                          "--write-placement", str(written), "--allow-crossings"], capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr  # 0.05 s leaves the seams open: --allow-crossings warns only
    again = _scene(tmp_path, "[garment]\nspacing = 0.08\n" + written.read_text())
    assert scene_placements(again, garment, avatar) == scene_placements(load_scene(scene), garment, avatar)
    assert again.placement["skirt_front"].rotation == 5.0


def test_simulate_refuses_an_unknown_piece_in_one_line(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text("[garment]\nspacing = 0.08\n[placement.sleeve]\noffset = 0.1\n")
    run = subprocess.run([*EFABRIC, "simulate", str(scene), "-o", str(tmp_path / "out")], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 2
    line = run.stderr.strip()
    assert "\n" not in line and "scene.toml: placement.sleeve: no such piece" in line, run.stderr
    assert not (tmp_path / "out").exists()


def test_the_documented_scene_example_is_valid(garment, avatar):
    text = (Path(__file__).parents[2] / "docs" / "formats.md").read_text(encoding="utf-8")
    block = text.split("## Scene configuration TOML")[1].split("```toml")[1].split("```")[0]
    data = tomllib.loads(block)
    del data["garment"]["project"]  # the example names both; a scene uses one
    scene = Scene.model_validate(data)
    placed = scene_placements(scene, garment, avatar)
    assert placed["skirt_front"].anchor == 0.205 and placed["skirt_back"].transform is not None
