"""Pieces laid out in 3D bent around the body part they lie over: sleeves around the arm (a cylinder
about the arm's axis), bodices around the torso."""

import functools
import tomllib

import numpy as np
import pytest
from scipy.spatial import cKDTree

from efabric.avatar.limbs import find_limb
from efabric.avatar.loading import load_avatar
from efabric.avatar.parametric import default_avatar
from efabric.garment.assemble import assemble_garment, place_garment
from efabric.garment.garmentcode import garmentcode_garment
from efabric.garment.placement import placement_from_entry, placement_toml
from efabric.garment.scene import PlacementEntry
from efabric.garment.wrapping import arm_of, wrap_around_limb, wrap_pieces
from efabric.lab.library import resolve_material
from efabric.physics.collision.checks import count_inside


@pytest.fixture(scope="module")
def avatar():
    return default_avatar("female")


def _sleeve_half(limb, side: float, half_width: float = 0.1, stations=(0.1, 0.4), rows: int = 13,
                 columns: int = 11):
    """A flat grid in the vertical plane y = side * 0.15 along the arm: stations s (projected on
    the plane) by offsets across the arm in its crown direction u; (rows, columns, 3)."""
    s, u = np.meshgrid(np.linspace(*stations, rows), np.linspace(-half_width, half_width, columns),
                       indexing="ij")
    x = limb.root + s[..., None] * limb.axis + u[..., None] * limb.u
    x[..., 1] = side * 0.15
    return x


def test_a_sleeve_half_keeps_its_stations_and_row_lengths_on_its_side_of_the_arm(avatar):
    limb = find_limb(avatar, "left_arm")
    flat = _sleeve_half(limb, -1.0)
    wrapped = wrap_around_limb(flat.reshape(-1, 3), avatar, limb, clearance=0.02).reshape(flat.shape)
    # stations along the arm kept; each row across the arm as long as it was flat (arc length kept,
    # chords of at most 20 degrees: within 0.5 %)
    local, flat_local = limb.local(wrapped.reshape(-1, 3)), limb.local(flat.reshape(-1, 3))
    np.testing.assert_allclose(local[:, 2], flat_local[:, 2], atol=1e-9)
    row = lambda p: np.linalg.norm(np.diff(p, axis=1), axis=2).sum(axis=1)  # noqa: E731
    np.testing.assert_allclose(row(wrapped), row(flat), rtol=5e-3)
    # the whole half in front of the arm's axis (the side it was laid on)
    assert np.all(np.sign(local[:, 1]) == np.sign(flat_local[:, 1].mean()))
    # the cylinder's underside near the armpit cuts into the chest; wrap_pieces moves it out onto
    # the torso's ellipse: none of it in the body, every point over 1 cm from the body's vertices
    assert count_inside(wrapped.reshape(-1, 3), avatar.vertices, avatar.faces) > 0
    kept = wrap_pieces({"sleeve": flat.reshape(-1, 3)}, {"sleeve": 0.02}, avatar)["sleeve"]
    assert count_inside(kept, avatar.vertices, avatar.faces) == 0
    assert cKDTree(avatar.vertices).query(kept)[0].min() > 0.01


def test_front_and_back_sleeve_halves_meet_edge_to_edge_round_the_arm(avatar):
    # two halves 10 cm wide either side of the arm: a quarter turn is 1.05 x the half width, so
    # their edges end 2 x 5 % of a half apart (0.01 m) at the crown and under the arm, not 30 cm
    # (under the arm by the chest up to 2.5 cm: moved off the torso there)
    limb = find_limb(avatar, "left_arm")
    front, back = (_sleeve_half(limb, side).reshape(-1, 3) for side in (-1.0, 1.0))
    out = wrap_pieces({"front": front, "back": back}, {"front": 0.02, "back": 0.02}, avatar)
    edge = np.isclose(np.abs(limb.local(front)[:, 0]), np.abs(limb.local(front)[:, 0]).max())
    before = np.linalg.norm(front[edge] - back[edge], axis=1)
    after = np.linalg.norm(out["front"][edge] - out["back"][edge], axis=1)
    assert before.min() > 0.29
    assert np.median(after) == pytest.approx(0.01, abs=1e-3) and after.max() < 0.03
    assert count_inside(np.concatenate(list(out.values())), avatar.vertices, avatar.faces) == 0


def test_pieces_beyond_the_shoulder_are_arm_pieces_and_the_bodice_is_not(avatar):
    limb = find_limb(avatar, "left_arm")
    sleeve = _sleeve_half(limb, -1.0).reshape(-1, 3)
    assert arm_of(sleeve, avatar) == "left_arm"
    assert arm_of(sleeve * [-1, 1, 1], avatar) == "right_arm"
    bodice = np.column_stack([np.linspace(-0.15, 0.2, 20), np.full(20, -0.2), np.linspace(1.0, 1.35, 20)])
    assert arm_of(bodice, avatar) is None


def _sleeve_seam_offsets(garment, positions, side: str) -> np.ndarray:
    """Offsets (k, 3) m between partners of the seams joining one side's front and back sleeves."""
    fabric = resolve_material("jersey-knit")
    cloth = assemble_garment(garment.meshes, garment.seams, dict.fromkeys(garment.meshes, fabric), positions)
    first = np.array([cloth.offsets[n] for n in garment.meshes])
    names = np.array(list(garment.meshes))
    piece = names[np.searchsorted(first, cloth.seam_pairs, side="right") - 1]
    a, b = cloth.seam_pairs[np.isin(piece, [f"{side}_sleeve_f", f"{side}_sleeve_b"]).all(axis=1)].T
    return cloth.positions[a] - cloth.positions[b]


@pytest.fixture
def shirt(real_data):
    return _shirt(real_data / "garmentcode")


@functools.cache
def _shirt(folder):
    """The GarmentCode shirt at 6 cm lifted 10 cm on mean_all: garment, wrapped placements, body,
    wrapped and flat (GarmentCode's planes) positions."""
    spec = folder / "shirt_mean_specification.json"
    garment, placements = garmentcode_garment(spec, spacing=0.06, lift=0.1, wrap=0.02)
    body = load_avatar(folder / "mean_all.obj", units="m", up="y", recentre=False)
    flat = place_garment(garment.meshes, garmentcode_garment(spec, spacing=0.06, lift=0.1)[1], body)
    return garment, placements, body, place_garment(garment.meshes, placements, body), flat


def test_garmentcode_shirt_sleeves_are_wrapped_round_the_arms_and_their_seams_start_close(shirt):
    garment, _, body, placed, flat = shirt
    sleeves = [x for name, x in placed.items() if "sleeve" in name]
    assert count_inside(np.concatenate(sleeves), body.vertices, body.faces) == 0
    for side in ("left", "right"):
        limb = find_limb(body, f"{side}_arm")
        for half in ("f", "b"):
            name = f"{side}_sleeve_{half}"
            assert arm_of(flat[name], body) == f"{side}_arm"
            # GarmentCode's planes lie 10-29 cm from the arm's axis (median over 14 cm); wrapped
            # round it, within 5-14 cm, the median under 9 cm
            assert np.median(np.hypot(*limb.local(flat[name])[:, :2].T)) > 0.14
            assert np.median(np.hypot(*limb.local(placed[name])[:, :2].T)) < 0.09
        # the sleeve's own seams (over the arm and under it): GarmentCode lays the partners 30 cm
        # apart in depth (y), some also up to 11 cm apart along the sleeve; wrapped, the depth is
        # gone: most partners are no farther apart than along the sleeve plus the 5 % ease (1 cm)
        flat_offset = _sleeve_seam_offsets(garment, flat, side)
        along = np.hypot(flat_offset[:, 0], flat_offset[:, 2])
        gap = np.linalg.norm(_sleeve_seam_offsets(garment, placed, side), axis=1)
        assert np.abs(flat_offset[:, 1]).min() > 0.29
        assert np.quantile(gap - along, 0.75) < 0.015
    for name in ("left_ftorso", "right_btorso"):
        assert arm_of(flat[name], body) is None


def test_a_wrapped_garmentcode_placement_is_written_and_read_back_to_the_same_positions(shirt):
    # with the sleeves and the bodice wrapped at placing time (no precomputed extent), GarmentCode's
    # placement can be written in the scene's [placement] syntax and pasted back
    garment, placements, body, placed, _ = shirt
    entries = tomllib.loads(placement_toml(placements))["placement"]
    read = {n: placement_from_entry(PlacementEntry.model_validate(e).model_dump(exclude_none=True),
                                    placements[n], garment.meshes[n].vertices, garment.meshes[n].grain)
            for n, e in entries.items()}
    after = place_garment(garment.meshes, read, body)
    for name in garment.meshes:
        np.testing.assert_allclose(after[name], placed[name], atol=1e-9)


def test_the_wrapped_placement_is_the_same_whatever_the_hash_seed(real_data):
    # the pieces wrapped together were once a set of names, whose order (and so the wrap) changed
    # from run to run with Python's string hash seed: the shirt example failed one run in two
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np\n"
        "from efabric.avatar.loading import load_avatar\n"
        "from efabric.garment.assemble import place_garment\n"
        "from efabric.garment.garmentcode import garmentcode_garment\n"
        f"folder = {str(real_data / 'garmentcode')!r}\n"
        "g, p = garmentcode_garment(folder + '/shirt_mean_specification.json', spacing=0.08, lift=0.1,\n"
        "                           wrap=0.02)\n"
        "body = load_avatar(folder + '/mean_all.obj', units='m', up='y', recentre=False)\n"
        "x = place_garment(g.meshes, p, body)\n"
        "print(hashlib.md5(np.concatenate([x[n] for n in g.meshes]).tobytes()).hexdigest())\n"
    )
    digests = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                              env={**os.environ, "PYTHONHASHSEED": seed}).stdout
               for seed in ("1", "2", "3")}
    assert len(digests) == 1, digests
