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
