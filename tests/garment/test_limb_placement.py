"""Sleeves around the arms and trouser legs around the legs (limb slots): outside the body, lengths
along the grain kept, the edges of a whole sleeve meeting under the arm, the axis along the limb."""

from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import ValidationError

from efabric.avatar.limbs import find_limb
from efabric.avatar.parametric import default_avatar
from efabric.errors import ConfigError
from efabric.garment.assemble import place_garment
from efabric.garment.job import PreparedGarment, scene_placements
from efabric.garment.placement import Placement, place_piece, placement_toml
from efabric.garment.scene import Scene, load_scene
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.pieces import Piece
from efabric.patterns.pipeline import prepare_garment
from efabric.physics.collision.checks import count_inside, crossing_counts


def _dense(corners: list, spacing: float = 0.02) -> np.ndarray:
    """A polygon's outline with points every `spacing` m or closer."""
    c = np.asarray(corners, dtype=float)
    out = []
    for a, b in zip(c, np.roll(c, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out += [a + (b - a) * k / n for k in range(n)]
    return np.array(out)


def sleeve(width=0.40, cap=0.13, length=0.25, cuff=0.36):
    """A one-piece short sleeve, counter-clockwise: the cuff at y = 0, a symmetric cap on top."""
    t = np.linspace(0.0, 1.0, 25)[1:-1]
    top = length - cap
    cap_points = np.column_stack([width / 2 - width * t, top + cap * np.sin(np.pi * t) ** 1.2])
    return mesh_piece(Piece("sleeve", _dense([[-cuff / 2, 0.0], [cuff / 2, 0.0], [width / 2, top],
                                              *cap_points, [-width / 2, top]])), edge_length=0.035)


def trouser_front(hip=0.27, knee=0.24, hem=0.21, rise=0.27, inseam=0.62, crotch=0.05):
    """A trouser front for a right leg (the crotch extension on the piece's +x, medial)."""
    knee_y = 0.45 * inseam
    corners = [[-hem / 2, 0.0], [hem / 2, 0.0], [knee / 2, knee_y], [hip / 2 + crotch, inseam],
               [hip / 2, inseam + 0.6 * rise], [hip / 2 - 0.01, inseam + rise], [-hip / 2, inseam + rise],
               [-hip / 2 - 0.01, inseam + 0.4 * rise], [-knee / 2, knee_y]]
    return mesh_piece(Piece("trouser_front", _dense(corners)), edge_length=0.035)


@pytest.fixture(scope="module")
def avatar():
    return default_avatar("female")


def _edges(mesh):
    t = mesh.triangles
    return np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1), axis=0)


def _grain_ratios(mesh, x, below: float = np.inf):
    """Placed / flat length of the edges running along the grain (within 37 deg), below height `below`."""
    e = _edges(mesh)
    d = mesh.vertices[e[:, 1]] - mesh.vertices[e[:, 0]]
    flat = np.linalg.norm(d, axis=1)
    along = (np.abs(d[:, 1]) > 0.8 * flat) & (mesh.vertices[e, 1].max(axis=1) < below)
    return np.linalg.norm(x[e[along, 1]] - x[e[along, 0]], axis=1) / flat[along]


def _limb_direction(avatar, side: float, z_low: float, z_high: float, lateral: float) -> np.ndarray:
    """An independent reference for a limb's direction: from the centre of the body's vertices
    beyond `lateral` m on one side in a 2 cm slab at z_high to that at z_low (a tilted tube's
    horizontal sections are centred on its axis)."""
    v = avatar.vertices
    own = v[side * v[:, 0] > lateral]
    low, high = (own[np.abs(own[:, 2] - z) < 0.01].mean(axis=0) for z in (z_low, z_high))
    return low - high


def _angle(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b), 0, 1))))


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_sleeve_wraps_around_its_arm(avatar, side):
    mesh = sleeve()
    x = place_piece(mesh.vertices, mesh.grain, Placement(f"{side}_arm", f"shoulder_{side}", clearance=0.02),
                    avatar)
    assert count_inside(x, avatar.vertices, avatar.faces) == 0
    ratios = _grain_ratios(mesh, x)
    # the rows where the cap meets the underarm go from a closed ring to an open one: up to 1.4
    assert np.percentile(np.abs(ratios - 1.0), 90) < 0.1 and np.all(np.abs(ratios - 1.0) < 0.4)
    # the underarm edges (the outline's x extremes at each height below the cap) meet under the arm
    v = mesh.vertices[mesh.boundary]
    xb = x[mesh.boundary]
    for y in (0.02, 0.06, 0.10):
        row = np.flatnonzero(np.abs(v[:, 1] - y) < 0.012)
        lo, hi = row[np.argmin(v[row, 0])], row[np.argmax(v[row, 0])]
        assert np.linalg.norm(xb[lo] - xb[hi]) < 0.03
    # the sleeve's axis (cuff centre to underarm centre) follows the arm's vertices
    sign = 1.0 if side == "left" else -1.0
    marks = avatar.landmarks
    arm = _limb_direction(avatar, sign, marks[f"wrist_{side}"][2] + 0.08, marks["armpit"][2] - 0.05, 0.2)
    ends = [x[np.abs(mesh.vertices[:, 1] - y) < 0.02].mean(axis=0) for y in (0.0, 0.1)]
    assert _angle(ends[0] - ends[1], arm) < 6.0
    assert _angle(find_limb(avatar, f"{side}_arm").axis, arm) < 4.0
    # the cap's crown sits over the shoulder, the outside faces away from the arm
    crown = x[np.argmax(mesh.vertices[:, 1])]
    assert np.linalg.norm(crown - marks[f"shoulder_{side}"]) < 0.05
    t = mesh.triangles
    normal = np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]])
    limb = find_limb(avatar, f"{side}_arm")
    local = limb.local(x[t].mean(axis=1))
    radial = local[:, :2] @ np.array([limb.u, limb.v])
    assert np.all(np.einsum("ij,ij->i", normal, radial) > 0)


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_trouser_front_wraps_around_its_leg(avatar, side):
    mesh = trouser_front()
    flip = side == "left"  # the crotch extension goes to the middle of the body
    x = place_piece(mesh.vertices, mesh.grain, Placement(f"{side}_leg_front", "waist", clearance=0.02,
                                                         flip=flip), avatar)
    assert count_inside(x, avatar.vertices, avatar.faces) == 0
    marks = avatar.landmarks
    assert x[:, 2].max() == pytest.approx(marks["waist"][2], abs=0.01)
    sign = 1.0 if side == "left" else -1.0
    assert np.all(sign * x[:, 0] > -0.01)  # on its own side of the crotch
    assert np.median(x[:, 1]) < 0.0  # in front
    below_crotch = _grain_ratios(mesh, x, below=0.6)
    assert np.percentile(np.abs(below_crotch - 1.0), 90) < 0.1 and np.all(np.abs(below_crotch - 1.0) < 0.3)
    leg = _limb_direction(avatar, sign, marks[f"ankle_{side}"][2] + 0.2, marks["crotch"][2] - 0.1, 0.01)
    ends = [x[np.abs(mesh.vertices[:, 1] - y) < 0.02].mean(axis=0) for y in (0.05, 0.5)]
    assert _angle(ends[0] - ends[1], leg) < 6.0
    assert _angle(find_limb(avatar, f"{side}_leg").axis, leg) < 4.0


def test_offset_moves_along_the_axis_and_rotation_turns_about_it(avatar):
    mesh = sleeve()
    base = Placement("left_arm", "shoulder_left", clearance=0.02)
    x0 = place_piece(mesh.vertices, mesh.grain, base, avatar)
    limb = find_limb(avatar, "left_arm")
    x1 = place_piece(mesh.vertices, mesh.grain, Placement("left_arm", "shoulder_left", offset=-0.05,
                                                          clearance=0.02), avatar)
    np.testing.assert_allclose(limb.local(x1)[:, 2] - limb.local(x0)[:, 2], 0.05, atol=1e-9)
    x2 = place_piece(mesh.vertices, mesh.grain, Placement("left_arm", "shoulder_left", rotation=90.0,
                                                          clearance=0.02), avatar)
    crown0, crown2 = (limb.local(x)[np.argmax(mesh.vertices[:, 1])] for x in (x0, x2))
    turn = np.degrees(np.arctan2(crown2[1], crown2[0]) - np.arctan2(crown0[1], crown0[0]))
    assert (turn + 180) % 360 - 180 == pytest.approx(90.0, abs=10.0)


def test_limb_slots_round_trip_through_the_written_placement(tmp_path):
    garment = PreparedGarment(*prepare_garment("skirt", spacing=0.08))
    avatar = default_avatar("male")
    path = tmp_path / "scene.toml"
    path.write_text('[placement.skirt_front]\nslot = "right_leg_front"\nclearance = 0.025\n'
                    '[placement.skirt_back]\nslot = "left_arm"\noffset = -0.02\nrotation = 12.5\n'
                    'flip = true\n')
    placements = scene_placements(load_scene(path), garment, avatar)
    assert placements["skirt_front"].slot == "right_leg_front" and placements["skirt_front"].height == "waist"
    assert placements["skirt_back"].height == "shoulder_left"
    text = placement_toml(placements)
    path.write_text(text)
    again = scene_placements(load_scene(path), garment, avatar)
    assert again == placements
    first, second = (place_garment(garment.meshes, p, avatar) for p in (placements, again))
    for name in first:
        np.testing.assert_array_equal(first[name], second[name])


def test_a_limb_slot_needs_the_limb_landmarks():
    body = default_avatar("female")
    bare = SimpleNamespace(vertices=body.vertices, faces=body.faces,
                           landmarks={k: body.landmarks[k] for k in ("waist", "hip", "neck")})
    mesh = sleeve()
    for slot, missing in (("left_arm", "shoulder_left"), ("right_leg_back", "crotch")):
        with pytest.raises(ConfigError) as err:
            place_piece(mesh.vertices, mesh.grain, Placement(slot, "waist"), bare)
        assert missing in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValidationError, match="unknown slot"):
        Scene.model_validate({"placement": {"sleeve": {"slot": "left_arm_side"}}})


def _arm_direction(avatar, side: str) -> np.ndarray:
    """An independent reference for an arm's direction: between the centres of the body's vertices
    within 1 cm of the planes across the shoulder-to-wrist line at 40 % and 80 % of the way (and
    within 8 cm of it)."""
    start, end = avatar.landmarks[f"shoulder_{side}"], avatar.landmarks[f"wrist_{side}"]
    d = (end - start) / np.linalg.norm(end - start)
    rel = avatar.vertices - start
    along = rel @ d
    off = np.linalg.norm(rel - along[:, None] * d, axis=1)
    length = float((end - start) @ d)
    centres = [avatar.vertices[(np.abs(along - f * length) < 0.01) & (off < 0.08)].mean(axis=0)
               for f in (0.4, 0.8)]
    return centres[1] - centres[0]


@pytest.mark.parametrize("body", ["mean_all", "mean_all_tpose"])
def test_sleeves_on_a_garmentcode_body_in_a_and_t_pose(real_data, body):
    from efabric.avatar.loading import load_avatar

    avatar = load_avatar(real_data / "garmentcode" / f"{body}.obj", units="m", up="y", recentre=False)
    mesh = sleeve()
    for side, sign in (("left", 1.0), ("right", -1.0)):
        # the shoulder lies between the neck and the wrist (in a T-pose too)
        shoulder, wrist = avatar.landmarks[f"shoulder_{side}"], avatar.landmarks[f"wrist_{side}"]
        assert 0.1 < sign * shoulder[0] < 0.5 * sign * wrist[0]
        # the axis is fitted to 40-90 % of the way; the A-posed mean body's elbow is bent by 6 deg
        limb = find_limb(avatar, f"{side}_arm")
        assert _angle(limb.axis, _arm_direction(avatar, side)) < 8.0
        placement = Placement(f"{side}_arm", f"shoulder_{side}", clearance=0.02)
        x = place_piece(mesh.vertices, mesh.grain, placement, avatar)
        assert count_inside(x, avatar.vertices, avatar.faces) == 0
        ratios = _grain_ratios(mesh, x)
        assert np.percentile(np.abs(ratios - 1.0), 90) < 0.2


def _row_end(mesh, x, y: float, medial: bool) -> np.ndarray:
    """The placed position of the boundary node at grain height y (within 2 cm) on the piece's
    crotch side (max x, as trouser_front draws it) or its outer side (min x)."""
    b = mesh.boundary
    row = b[np.abs(mesh.vertices[b, 1] - y) < 0.02]
    return x[row[np.argmax(mesh.vertices[row, 0]) if medial else np.argmin(mesh.vertices[row, 0])]]


def _trouser_halves(avatar, front, back) -> dict:
    """Both legs' front and back (trouser_front shapes, mirrored where the crotch must go to the
    other side) placed in their leg slots: (side, face) -> placed nodes."""
    placed = {}
    for side in ("left", "right"):
        for face, mesh, flip in (("front", front, side == "left"), ("back", back, side == "right")):
            placed[side, face] = place_piece(mesh.vertices, mesh.grain, Placement(
                f"{side}_leg_{face}", "waist", clearance=0.02, flip=flip), avatar)
    return placed


def test_trouser_halves_meet_at_the_sides_and_on_the_mid_line(avatar):
    front = trouser_front()
    back = trouser_front(hip=0.30, knee=0.26, hem=0.23, crotch=0.09)  # a back is wider, its crotch deeper
    placed = _trouser_halves(avatar, front, back)
    for x in placed.values():
        assert count_inside(x, avatar.vertices, avatar.faces) == 0
    for side in ("left", "right"):
        f, b = placed[side, "front"], placed[side, "back"]
        # the side seams meet down the whole leg, over the hip too (where the wider back grows its
        # ellipse a little more), the inseams below the crotch
        for y in (0.05, 0.3, 0.55, 0.7, 0.8):
            assert np.linalg.norm(_row_end(front, f, y, False) - _row_end(back, b, y, False)) < 0.04
        for y in (0.05, 0.3, 0.55):
            assert np.linalg.norm(_row_end(front, f, y, True) - _row_end(back, b, y, True)) < 0.025
    # above the crotch the centre front and centre back of the two legs meet on the mid line
    for face, mesh in (("front", front), ("back", back)):
        for y in (0.75, 0.82):
            left, right = (_row_end(mesh, placed[s, face], y, True) for s in ("left", "right"))
            assert np.linalg.norm(left - right) < 0.015
            assert (left[1] - avatar.landmarks["crotch"][1]) * (1 if face == "back" else -1) > 0.05


def test_a_trouser_hem_at_the_floor_goes_round_the_foot(avatar):
    mesh = trouser_front(inseam=0.76)  # the hem 1 cm above the floor, beside the foot
    x = place_piece(mesh.vertices, mesh.grain, Placement("right_leg_front", "waist", clearance=0.02), avatar)
    assert x[:, 2].min() < 0.03
    counts = crossing_counts(x, mesh.triangles, avatar.vertices, avatar.faces)
    assert counts["cloth_edges_crossing_body"] == 0 and counts["body_edges_crossing_cloth"] == 0
    assert counts["cloth_vertices_inside_body"] == 0
