"""Avatar loading: formats, units, axes, repairs, refusals, and landmarks on real bodies."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from efabric.avatar.body import AvatarError
from efabric.avatar.loading import guess_units, load_avatar


def capsule(height=1.7, radius=0.15):
    m = trimesh.creation.capsule(height=height - 2 * radius, radius=radius, count=[24, 24])
    m.apply_translation([0, 0, height / 2])
    return m


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".glb", ".gltf"])
def test_every_format_round_trips(tmp_path, suffix):
    m = capsule()
    path = tmp_path / f"body{suffix}"
    m.export(path)
    a = load_avatar(path, up="z")
    assert a.n_triangles == len(m.faces)
    assert np.isclose(a.height, 1.7, rtol=1e-6)
    assert a.info["boundary_edges"] == 0
    assert np.isclose(trimesh.Trimesh(a.vertices, a.faces).volume, m.volume, rtol=1e-6)


def test_units_are_guessed_or_given(tmp_path):
    m = capsule()
    m.apply_scale(100.0)  # a body in centimetres
    m.export(tmp_path / "cm.obj")
    a = load_avatar(tmp_path / "cm.obj", up="z")
    assert a.info["units_guessed"] == "cm" and np.isclose(a.height, 1.7)
    b = load_avatar(tmp_path / "cm.obj", units="mm", up="z")
    assert np.isclose(b.height, 0.17)
    assert guess_units(1700.0) == "mm" and guess_units(67.0) == "cm" and guess_units(1e5) is None
    with pytest.raises(AvatarError, match="unknown units"):
        load_avatar(tmp_path / "cm.obj", units="furlong")


def test_y_up_becomes_z_up_and_inside_out_is_fixed(tmp_path):
    m = capsule()
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z up -> y up
    m.invert()
    m.export(tmp_path / "yup.ply")
    a = load_avatar(tmp_path / "yup.ply")
    assert np.isclose(a.height, 1.7) and a.info.get("inverted")
    assert np.isclose(a.vertices[:, 2].min(), 0.0)
    assert trimesh.Trimesh(a.vertices, a.faces).volume > 0


def test_bad_meshes_are_refused_with_the_file_named(tmp_path):
    m = capsule()
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[: len(m.faces) * 9 // 10])
    open_mesh.export(tmp_path / "open.obj")
    with pytest.raises(AvatarError, match=r"open\.obj: mesh is not closed: \d+ boundary edges"):
        load_avatar(tmp_path / "open.obj")
    (tmp_path / "junk.stl").write_bytes(b"solid x\n facet garbage\n")
    with pytest.raises(AvatarError, match="junk.stl"):
        load_avatar(tmp_path / "junk.stl")
    with pytest.raises(AvatarError, match="unsupported mesh format"):
        load_avatar(tmp_path / "body.fbx")
    with pytest.raises(AvatarError, match="file not found"):
        load_avatar(tmp_path / "missing.obj")
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    flat.export(tmp_path / "flat.obj")
    with pytest.raises(AvatarError, match="flat"):
        load_avatar(tmp_path / "flat.obj")


def _yaml_cm(path, key):
    for line in path.read_text().splitlines():
        if line.strip().startswith(key + ":"):
            return float(line.split(":")[1]) / 100.0
    raise KeyError(key)


@pytest.mark.parametrize("name", ["mean_all", "mean_female", "mean_male"])
def test_garmentcode_bodies_landmarks_match_their_measurements(real_data, name):
    folder = real_data / "garmentcode"
    a = load_avatar(folder / f"{name}.obj")
    assert a.info["units_guessed"] == "m" and a.info["boundary_edges"] == 0
    assert np.isclose(a.height, _yaml_cm(folder / f"{name}.yaml", "height"), rtol=0.01)
    # the yaml girths were measured independently (GarmentCode's body measurement tool)
    for section, key in (("waist", "waist"), ("hip", "hips"), ("bust", "bust")):
        assert np.isclose(a.sections[section].girth, _yaml_cm(folder / f"{name}.yaml", key), rtol=0.03)
    z = {k: p[2] for k, p in a.landmarks.items()}
    assert z["ankle_left"] < z["crotch"] < z["hip"] < z["waist"] < z["bust"] < z["armpit"] < z["neck"]
    assert z["armpit"] < z["shoulder_left"] < z["neck"] and z["wrist_left"] < z["shoulder_left"]
    assert a.landmarks["shoulder_left"][0] > 0 > a.landmarks["shoulder_right"][0]


def test_makehuman_bodies_load(real_data):
    folder = real_data / "makehuman-mpfb2-anny"
    a = load_avatar(folder / "notoes_collapse3pc.obj")
    assert a.n_triangles == 734 and {"waist", "hip", "bust", "neck"} <= set(a.landmarks)
    with pytest.raises(AvatarError, match="not closed"):  # the base mesh carries open helper geometry
        load_avatar(folder / "base.obj")


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), suffix=st.sampled_from([".obj", ".ply", ".stl", ".glb"]),
       units=st.sampled_from(["m", "cm", "mm"]), flip=st.booleans())
def test_any_closed_mesh_round_trips_in_any_format_and_unit(tmp_path, seed, suffix, units, flip):
    """A random closed body (convex hull of random points, 1.5 m tall) comes back in metres, z up,
    outward, with its volume, whatever the format, unit and winding it was written with."""
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(60, 3)) * [0.15, 0.1, 0.4]
    hull = trimesh.convex.convex_hull(pts)
    hull.apply_scale(1.5 / np.ptp(hull.vertices[:, 2]))
    volume = hull.volume
    if flip:
        hull.invert()
    hull.apply_scale({"m": 1.0, "cm": 100.0, "mm": 1000.0}[units])
    path = tmp_path / f"b{seed}{suffix}"
    hull.export(path)
    a = load_avatar(path, up="z")
    assert np.isclose(a.height, 1.5, rtol=1e-5)
    assert a.info["units_guessed"] == units
    assert np.isclose(trimesh.Trimesh(a.vertices, a.faces).volume, volume, rtol=1e-4)
    assert bool(a.info.get("inverted")) == flip


def test_gltf_scene_parts_are_merged_with_their_transforms(tmp_path):
    body = capsule(1.5)
    head = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    scene = trimesh.Scene()
    scene.add_geometry(body, node_name="body")
    lift = trimesh.transformations.translation_matrix([0, 0, 1.65])
    scene.add_geometry(head, node_name="head", transform=lift)
    scene.export(tmp_path / "parts.glb")
    a = load_avatar(tmp_path / "parts.glb", up="z")
    assert a.n_triangles == len(body.faces) + len(head.faces)
    assert np.isclose(a.height, 1.75)  # the head's node transform was applied
