"""Scene settings and materials are finite and within physical bounds; a run's cost is estimated
and checked against limits before any work (issue 20)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from efabric.errors import ConfigError, MaterialError
from efabric.garment.job import (
    GB,
    RunEstimate,
    RunLimits,
    check_fixed,
    check_limits,
    check_scene,
    run_estimate,
    schedule_estimate,
    validated_scene,
)
from efabric.garment.scene import Scene, load_scene
from efabric.io.animation import Topology
from efabric.lab.library import library_files, resolve_material
from efabric.physics.forces.bending.force import BendingForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import BOUNDS
from efabric.physics.model import build_cloth_model

SHIRTING = next(p for p in library_files() if p.stem == "cotton-shirting")

BAD_SETTINGS = [  # (TOML, dotted field named in the error)
    ("[simulation]\nduration = inf\n", "simulation.duration"),
    ("[simulation]\nduration = nan\n", "simulation.duration"),
    ("[simulation]\nduration = 1e9\n", "simulation.duration"),
    ("[simulation]\ntime_step = 1e-9\n", "simulation.time_step"),
    ("[simulation]\ntime_step = 10\n", "simulation.time_step"),
    ("[simulation]\ntime_step = 0\n", "simulation.time_step"),
    ("[simulation]\ndrape_time_step = 0.5\n", "simulation.drape_time_step"),
    ("[simulation]\nframe_rate = inf\n", "simulation.frame_rate"),
    ("[simulation]\nframe_rate = 1e6\n", "simulation.frame_rate"),
    ("[simulation]\nprecision = 1e-30\n", "simulation.precision"),
    ("[simulation]\nnewton_iterations = 1000000\n", "simulation.newton_iterations"),
    ("[loads]\ngravity = [0, 0, -inf]\n", "loads.gravity"),
    ("[loads]\ngravity = [0, 0, 1e300]\n", "loads.gravity"),
    ("[loads]\nwind = [1e5, 0, 0]\n", "loads.wind"),
    ("[loads]\ndamping = 1e30\n", "loads.damping"),
    ("[loads]\nwind_drag = nan\n", "loads.wind_drag"),
    ("[seams]\nstiffness = 1e30\n", "seams.stiffness"),
    ("[seams]\ndamping = 1e30\n", "seams.damping"),
    ("[seams]\nreach = inf\n", "seams.reach"),
    ("[seams]\nmerge_distance = 5.0\n", "seams.merge_distance"),
    ("[seams]\nsew_distance = nan\n", "seams.sew_distance"),
    ("[seams]\nclosing_time = inf\n", "seams.closing_time"),
    ("[collision]\nthickness = 1e-9\n", "collision.thickness"),
    ("[collision]\nthickness = 1.0\n", "collision.thickness"),
    ("[collision]\nfriction = 1e30\n", "collision.friction"),
    ("[garment]\nspacing = 1e-7\n", "garment.spacing"),
    ("[garment]\nspacing = inf\n", "garment.spacing"),
]


@pytest.mark.parametrize("text, field", BAD_SETTINGS, ids=[b[0].split("\n")[1] for b in BAD_SETTINGS])
def test_bad_setting_is_one_line_naming_the_field(tmp_path, text, field):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way to the error
        with pytest.raises(ConfigError) as err:
            load_scene(path)
    message = str(err.value)
    assert "\n" not in message and "scene.toml" in message
    assert f"{field}:" in message or f"{field}." in message  # the field, or one element of it


def test_defaults_and_library_fabrics_are_within_bounds():
    scene = Scene()
    assert validated_scene(scene) == scene
    for path in library_files():
        resolve_material(path)  # no MaterialError


def test_values_assigned_after_loading_are_checked_again():
    scene = Scene()
    scene.simulation.duration = math.inf  # as the demo assigns its settings
    with pytest.raises(ConfigError, match="simulation.duration"):
        validated_scene(scene)


def flat_material(tmp_path: Path, key: str, value: float) -> Path:
    """The shipped cotton shirting with one scalar replaced (a flat material TOML)."""
    lines = [f"{key} = {value!r}" if line.startswith(f"{key} =") else line
             for line in SHIRTING.read_text().splitlines()]
    if not any(line.startswith(f"{key} =") for line in lines):
        lines.insert(lines.index("") if "" in lines else len(lines), f"{key} = {value!r}")
    path = tmp_path / f"{key}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("key, value", [
    ("areal_density", 1e30), ("areal_density", 1e-9), ("damping_strain", 1e30), ("damping_mass", 1e30),
    ("stretch_warp", 1e30), ("bending_warp", 1e30), ("thickness", 1e30), ("friction", 1e30),
    ("areal_density", math.inf), ("damping_mass", -1.0),
])
def test_material_beyond_bounds_names_the_field(tmp_path, key, value):
    path = flat_material(tmp_path, key, value)
    with pytest.raises(MaterialError) as err:
        resolve_material(path)
    message = str(err.value)
    assert "\n" not in message and f"{path}: {key}:" in message


def test_bounds_hold_the_shipped_extremes():
    low, high = BOUNDS["areal_density"]
    assert (low, high) == (1e-3, 10.0)
    for key, (lo, hi) in BOUNDS.items():
        assert 0 <= lo < hi < math.inf, key


def bending_sheet(material):
    verts, tris = rectangle_mesh(0.3, 0.2, 3, 3)
    model = build_cloth_model(verts, tris, material)
    return BendingForce(model), np.column_stack([verts, np.zeros(len(verts))])


def test_collapsed_hinge_gives_non_finite_forces_not_zero_division():
    """A diverging trial step (damping or density of 1e30 before the bounds) collapsed hinges, and the
    Numba kernel's ZeroDivisionError escaped as an internal error; now the solver sees NaN forces."""
    term, x = bending_sheet(resolve_material(SHIRTING))
    assert np.all(np.isfinite(term.evaluate(x, 0 * x, 0.0, jacobian=True).forces))
    collapsed = np.zeros_like(x)  # every edge of zero length
    result = term.evaluate(collapsed, 0 * x, 0.0, jacobian=True)
    assert not np.all(np.isfinite(result.forces))
    assert not np.all(np.isfinite(term.curvatures(collapsed)))


def test_schedule_estimate_and_step_limit():
    scene = Scene.model_validate({"simulation": {"duration": 3600.0, "time_step": 1e-3}})
    estimate = schedule_estimate(scene)
    assert estimate.steps == 3_600_000 and estimate.frames == 108_001
    with pytest.raises(ConfigError) as err:
        check_limits(estimate)
    assert "3,600,000 steps" in str(err.value) and "--max-steps" in str(err.value)
    assert err.value.item == "simulation.time_step"
    check_limits(estimate, RunLimits(max_steps=4_000_000, max_frames=200_000))


def test_drape_step_counts_when_smaller():
    scene = Scene.model_validate({"simulation": {"duration": 10.0, "time_step": 0.01,
                                                 "drape_time_step": 1e-3}})
    assert schedule_estimate(scene).steps == 10_000


def test_frame_limit():
    scene = Scene.model_validate({"simulation": {"duration": 200.0, "time_step": 1e-3, "frame_rate": 1000}})
    estimate = schedule_estimate(scene)
    assert estimate.frames == 200_001
    with pytest.raises(ConfigError, match="--max-frames") as err:
        check_limits(estimate)
    assert err.value.item == "simulation.frame_rate"
    check_limits(estimate, RunLimits(max_frames=300_000))


def tiny_topology(n_side: int = 5) -> Topology:
    verts, tris = rectangle_mesh(0.3, 0.3, n_side, n_side)
    n = len(verts)
    return Topology(tris.astype(np.int64), np.zeros(n, np.int64), verts.astype(np.float32), np.arange(n))


def test_trajectory_size_is_header_plus_frames_of_float32_positions(tmp_path):
    from efabric.io.trj import TrajectoryWriter

    scene = Scene.model_validate({"simulation": {"duration": 0.2, "time_step": 0.01, "frame_rate": 30}})
    topology = tiny_topology()
    estimate = run_estimate(scene, topology, 100)
    assert estimate.vertices == len(topology.survivor) and estimate.frames == 7
    path = tmp_path / "t.trj"
    with TrajectoryWriter(path, topology) as writer:
        for k in range(estimate.frames):
            writer.write(k / 30, np.zeros((estimate.vertices, 3), np.float32))
    assert path.stat().st_size == estimate.trajectory_bytes
    assert estimate.trajectory_bytes > estimate.frames * estimate.vertices * 12


def test_trajectory_and_memory_limits():
    estimate = RunEstimate(steps=10, frames=10, vertices=1000, trajectory_bytes=int(3 * GB),
                           memory_bytes=int(20 * GB))
    with pytest.raises(ConfigError, match="--max-trajectory-gb") as err:
        check_limits(estimate)
    assert "3 GB of trajectory" in str(err.value) and "1,000 vertices" in str(err.value)
    with pytest.raises(ConfigError, match="--max-memory-gb"):
        check_limits(estimate, RunLimits(max_trajectory_bytes=4 * GB))
    check_limits(estimate, RunLimits(max_trajectory_bytes=4 * GB, max_memory_bytes=32 * GB))


def test_check_scene_resolves_materials_before_meshing(tmp_path):
    scene = Scene.model_validate({"materials": {"default": "no-such-fabric"}})
    with pytest.raises(ConfigError, match="no-such-fabric: unknown material") as err:
        check_scene(scene, tmp_path)
    assert err.value.item == "materials.default"
    bad = flat_material(tmp_path, "areal_density", 1e30)
    scene = Scene.model_validate({"materials": {"pieces": {"front": bad.name}}})
    with pytest.raises(MaterialError, match="areal_density"):
        check_scene(scene, tmp_path)


def test_fixed_vertices_must_exist():
    from efabric.garment.job import PreparedGarment
    from efabric.patterns.pipeline import prepare_garment

    garment = PreparedGarment(*prepare_garment("skirt", spacing=0.08))
    piece = next(iter(garment.meshes))
    n = len(garment.meshes[piece].vertices)
    ok = Scene.model_validate({"fixed": [f"{piece}:0", f"{piece}:{n - 1}"]})
    assert check_fixed(ok, garment) == [(piece, 0), (piece, n - 1)]
    for spec in (f"{piece}:{n}", "nosuchpiece:0"):
        with pytest.raises(ConfigError) as err:
            check_fixed(Scene.model_validate({"fixed": [f"{piece}:0", spec]}), garment)
        assert err.value.item == "fixed.1" and spec in str(err.value)
