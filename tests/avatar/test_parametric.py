"""The parametric default avatar: closed, within the triangle budget, girths as measured by an
independent slicer (trimesh), landmarks in anatomical order, bundled copy reproducible."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from efabric.avatar.landmarks import detect_landmarks
from efabric.avatar.parametric import bundled_path, default_avatar, female, generate_body, male
from efabric.avatar.sections import slice_segments

ORDER = ["ankle_left", "crotch", "hip", "waist", "bust", "armpit", "shoulder_left", "neck", "head_top"]


@pytest.fixture(scope="module", params=["female", "male"])
def body(request):
    m = female() if request.param == "female" else male()
    return m, generate_body(m)


def trimesh_girth(avatar, z, half_width):
    """Convex hull perimeter of the slice points within the torso's half-width."""
    path = trimesh.Trimesh(avatar.vertices, avatar.faces).section(plane_normal=[0.0, 0.0, 1.0],
                                                                  plane_origin=[0.0, 0.0, z])
    pts = path.vertices[:, :2]
    return ConvexHull(pts[np.abs(pts[:, 0]) < half_width]).area


def test_closed_and_within_the_triangle_budget(body):
    m, a = body
    mesh = trimesh.Trimesh(a.vertices, a.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.euler_number == 2  # one closed surface of genus 0
    assert 4000 <= a.n_triangles <= 20000
    assert np.isclose(a.height, m.height, rtol=0.005)
    assert 0.009 < mesh.volume / m.height**3 < 0.018  # 60-75 litres for these statures


def test_girths_match_the_measurements(body):
    m, a = body
    for name, target in (("waist", m.waist), ("hip", m.hip), ("bust", m.bust)):
        s = a.sections[name]
        assert abs(s.girth / target - 1) < 0.02, name
        # an independent slicer agrees with the section the generator measured
        assert np.isclose(trimesh_girth(a, s.z, s.semi_axes[0] + 0.02), s.girth, rtol=0.01), name


def test_landmarks_are_in_anatomical_order_and_detected_alike(body):
    _, a = body
    z = [a.landmarks[k][2] for k in ORDER]
    assert np.all(np.diff(z) > 0), dict(zip(ORDER, np.round(z, 3), strict=True))
    for side, sign in (("left", 1), ("right", -1)):
        assert sign * a.landmarks[f"wrist_{side}"][0] > sign * a.landmarks[f"shoulder_{side}"][0] > 0
        assert a.landmarks[f"wrist_{side}"][2] < a.landmarks[f"shoulder_{side}"][2]
    found, _ = detect_landmarks(a.vertices, a.faces)  # the slicing detector used on real bodies
    for name, tol in (("waist", 0.02), ("neck", 0.02), ("crotch", 0.03), ("bust", 0.06)):
        assert abs(found[name][2] - a.landmarks[name][2]) < tol, name


def test_arms_leave_room_beside_the_torso(body):
    _, a = body
    s = a.sections["bust"]
    x = np.abs(slice_segments(a.vertices, a.faces, s.z)[:, :, 0].ravel())
    assert np.any(x > s.semi_axes[0] + 0.04)  # the arms are cut by this slice...
    assert not np.any((x > s.semi_axes[0] + 0.005) & (x < s.semi_axes[0] + 0.04))  # ...4 cm away


def test_bundled_avatar_is_the_generated_one(body):
    m, b = body
    preset = "female" if m.female else "male"
    path = bundled_path(preset)
    assert path.stat().st_size < 1_000_000
    a = default_avatar(preset)
    assert np.array_equal(a.faces, b.faces)
    assert np.allclose(a.vertices, b.vertices, atol=1e-5)
    a.vertices[:] = 0.0  # callers get copies
    assert default_avatar(preset).vertices.any()
    with pytest.raises(ValueError, match="preset"):
        default_avatar("child")
