"""Automatic placement wraps pieces around the body with a clearance, seen from outside."""

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from efabric.garment.body_profile import enclosing_ellipse, torso_profile
from efabric.garment.placement import Placement, place_piece, wrap_around_body
from efabric.physics.grid import rectangle_mesh


def cylinder_body(radius=0.15, height=1.6):
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=64)
    mesh.apply_translation([0.0, 0.0, height / 2])
    landmarks = {"waist": np.array([0.0, 0.0, 1.0]), "hip": np.array([0.0, 0.0, 0.9])}
    return SimpleNamespace(
        vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces), landmarks=landmarks
    )


def test_enclosing_ellipse_of_a_cylinder_is_its_circle_plus_clearance():
    body = cylinder_body()
    e = enclosing_ellipse(body.vertices, body.faces, 0.5, 1.0, np.zeros(2), clearance=0.02)
    assert e.a == pytest.approx(0.17, rel=2e-3) and e.b == pytest.approx(0.17, rel=2e-3)


def test_front_piece_keeps_lengths_and_faces_outward():
    body = cylinder_body()
    v, t = rectangle_mesh(0.3, 0.5, 6, 10)
    x = place_piece(v, (0.0, 1.0), Placement("front", "waist", clearance=0.02), body)
    r = np.hypot(x[:, 0], x[:, 1])
    assert np.allclose(r, 0.17, rtol=3e-3)
    assert x[:, 2].max() == pytest.approx(1.0)
    assert x[:, 2].min() == pytest.approx(0.5)
    assert np.all(x[:, 1] < 0)  # the front is at -y
    # lengths along the arc are preserved (bending without stretching)
    e = np.array([[a, b] for a, b, _ in t] + [[b, c] for _, b, c in t])
    l2 = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    l3 = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    assert np.allclose(l3, l2, rtol=2e-2)
    # counter-clockwise triangles in 2D have outward normals in 3D
    n = np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]])
    e1, e2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    ccw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0
    c = x[t].mean(axis=1)
    outward = np.einsum("ij,ij->i", n[:, :2], c[:, :2]) > 0
    assert np.all(outward == ccw)


def test_explicit_transform_is_applied():
    body = cylinder_body()
    v = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    t = np.eye(4)
    t[:3, 3] = [1.0, 2.0, 3.0]
    x = place_piece(v, (0.0, 1.0), Placement(transform=tuple(map(tuple, t))), body)
    assert np.allclose(x, [[1, 2, 3], [2, 2, 3], [1, 3, 3]])


def test_a_band_placed_around_wraps_once_with_its_ends_meeting():
    body = cylinder_body(radius=0.15)
    length = 2 * np.pi * 0.16  # snug: smaller than the enclosing circle plus clearance
    v, _ = rectangle_mesh(length, 0.04, 40, 2)
    x = place_piece(v, (0.0, 1.0), Placement("around", "waist", offset=0.04, clearance=0.03), body)
    left, right = np.isclose(v[:, 0], 0), np.isclose(v[:, 0], length)
    assert np.allclose(x[left], x[right], atol=2e-3)
    assert np.allclose(np.hypot(x[:, 0], x[:, 1]), 0.16, rtol=1e-3)


def test_a_girth_enlarges_the_ellipse_so_front_and_back_do_not_overlap():
    body = cylinder_body()
    v, _ = rectangle_mesh(0.7, 0.3, 8, 4)  # two of these (1.4 m) would overlap on a 1.07 m circle
    girth = 1.1 * 2 * 0.7
    front = place_piece(v, (0.0, 1.0), Placement("front", "waist", clearance=0.02, girth=girth), body)
    back = place_piece(v, (0.0, 1.0), Placement("back", "waist", clearance=0.02, girth=girth), body)
    radius = np.hypot(front[:, 0], front[:, 1])
    np.testing.assert_allclose(radius, girth / (2 * np.pi), rtol=2e-3)  # a circle grown to the girth
    # the two pieces' side edges stay apart: the gap is the girth's 10 % spread over two sides
    ends = np.arctan2(front[:, 1], front[:, 0]).max(), np.arctan2(back[:, 1], back[:, 0]).min()
    assert 0.0 < ends[1] - ends[0]


def test_wrapped_panel_keeps_heights_and_row_lengths_at_the_clearance():
    # a flat 0.4 x 0.3 panel in the plane y = -0.5 in front of a cylinder of radius 0.15, bent
    # around it: every point at radius 0.15 + 0.03, heights kept, arc length along a row = its x
    body = cylinder_body()
    v, _ = rectangle_mesh(0.4, 0.3, 8, 6)
    flat = np.column_stack([v[:, 0] - 0.2, np.full(len(v), -0.5), v[:, 1] + 0.7])
    x = wrap_around_body(flat, body, clearance=0.03)
    np.testing.assert_allclose(np.hypot(x[:, 0], x[:, 1]), 0.18, rtol=2e-3)
    np.testing.assert_allclose(x[:, 2], flat[:, 2])
    angle = np.arctan2(x[:, 1], x[:, 0])
    np.testing.assert_allclose(0.18 * (angle + np.pi / 2), flat[:, 0], atol=1e-3)
    back = wrap_around_body(flat * [1, -1, 1], body, clearance=0.03)
    assert np.all(back[:, 1] > 0)  # behind the body: +y, the person's left (+x) kept on +x
    off = np.abs(flat[:, 0]) > 1e-6
    assert np.all(np.sign(back[off, 0]) == np.sign(flat[off, 0]))


def test_wrapped_pieces_wider_than_half_the_ellipse_grow_it_so_front_and_back_do_not_overlap():
    body = cylinder_body()
    v, _ = rectangle_mesh(0.8, 0.3, 16, 6)  # two of these exceed the 1.13 m circle at 3 cm clearance
    front = np.column_stack([v[:, 0] - 0.4, np.full(len(v), -0.5), v[:, 1] + 0.7])
    back = front * [1, -1, 1]
    extent = np.array([[z, -0.4, 0.4] for z in np.linspace(0.7, 1.0, 31)])
    xf = wrap_around_body(front, body, 0.03, extent)
    xb = wrap_around_body(back, body, 0.03, extent)
    radius = np.hypot(xf[:, 0], xf[:, 1])
    quarter = 0.5 * np.pi * radius.mean()
    assert quarter == pytest.approx(1.05 * 0.4, rel=1e-3)  # a quarter is the half width with 5 % ease
    # the front stays on y < 0 and the back on y > 0 (sides at y = 0): no overlap
    assert xf[:, 1].max() < 0 < xb[:, 1].min()


def test_profile_below_the_hip_holds_the_hip():
    # a wide "hip" cylinder above a narrow "leg": below the hip landmark the ellipse is the hip's
    hip = trimesh.creation.cylinder(radius=0.18, height=0.4, sections=64)
    hip.apply_translation([0.0, 0.0, 0.9])
    leg = trimesh.creation.cylinder(radius=0.06, height=0.7, sections=32)
    leg.apply_translation([0.0, 0.0, 0.35])
    body = trimesh.util.concatenate([hip, leg])
    profile = torso_profile(np.asarray(body.vertices), np.asarray(body.faces), np.zeros(2), 0.2, 1.0, 0.02,
                            hold_below=0.8)
    low = profile.z < 0.65
    np.testing.assert_allclose(profile.a[low], 0.2, rtol=5e-3)
    free = torso_profile(np.asarray(body.vertices), np.asarray(body.faces), np.zeros(2), 0.2, 1.0, 0.02)
    assert free.a[low].max() < 0.1  # without the hold it follows the leg
