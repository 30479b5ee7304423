"""The demo's checks (issue 4) on the bundled garments and on a GarmentCode pattern: every seam
closed, no cloth vertex inside the body, no intersecting cloth triangle pairs."""

import json

import numpy as np
import pytest

from efabric.avatar.loading import load_avatar
from efabric.avatar.parametric import default_avatar
from efabric.cli.main import run
from efabric.demo import demo_scene
from efabric.garment.assemble import assemble_garment, place_garment
from efabric.garment.dressing import dress
from efabric.garment.garmentcode import garmentcode_garment
from efabric.garment.job import PreparedGarment, run_dressing
from efabric.garment.seaming import seam_gaps
from efabric.lab.library import resolve_material
from efabric.patterns.pipeline import prepare_garment
from efabric.physics.collision.checks import count_inside, count_intersecting_triangle_pairs


@pytest.mark.parametrize("garment", ["skirt", "dress"])
def test_bundled_garment_is_sewn_and_dressed_without_penetration(garment, tmp_path):
    scene = demo_scene(garment, duration=2.0)
    scene.seams.closing_time = 1.2  # the seams still open then are sewn where they are
    scene.garment.spacing = 0.08  # coarse: the checks, not the drape, are under test
    pattern, seams, meshes = prepare_garment(garment, spacing=scene.garment.spacing)
    summary = run_dressing(PreparedGarment(pattern, seams, meshes), default_avatar("female"), scene,
                           tmp_path, label=garment)
    assert summary["seam_pairs"] > 10 and summary["vertices_after_seaming"] < summary["vertices"]
    assert summary["largest_seam_gap_m"] < 1e-3
    assert summary["cloth_vertices_inside_body"] == 0
    assert summary["intersecting_cloth_triangle_pairs"] == 0


def test_garmentcode_panels_are_placed_around_the_garmentcode_body(real_data):
    folder = real_data / "garmentcode"
    garment, placements = garmentcode_garment(folder / "dress_pencil_specification.json", spacing=0.06)
    body = load_avatar(folder / "mean_all.obj", units="m", up="y", recentre=False)
    positions = place_garment(garment.meshes, placements, body)
    x = np.concatenate(list(positions.values()))
    assert count_inside(x, body.vertices, body.faces) == 0
    # front panels lie in front of the body (it faces -y), back panels behind it, none below the feet
    for name, p in positions.items():
        if "front" in name or "ftorso" in name:
            assert p[:, 1].max() < body.vertices[:, 1].min()
        else:
            assert p[:, 1].min() > body.vertices[:, 1].max()
        assert p[:, 2].min() > 0.0
    # rigid placement: mesh edge lengths kept from the flat panels
    for name, mesh in garment.meshes.items():
        e = mesh.triangles[:, :2]
        flat = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
        placed = np.linalg.norm(positions[name][e[:, 0]] - positions[name][e[:, 1]], axis=1)
        np.testing.assert_allclose(placed, flat, atol=1e-9)


def _pencil_dress_on_mean_all(folder, material="cotton-shirting", body="mean_all", **options):
    garment, placements = garmentcode_garment(folder / "dress_pencil_specification.json", spacing=0.06,
                                              **options)
    body = load_avatar(folder / f"{body}.obj", units="m", up="y", recentre=False)
    positions = place_garment(garment.meshes, placements, body)
    fabric = resolve_material(material)
    cloth = assemble_garment(garment.meshes, garment.seams, {n: fabric for n in garment.meshes}, positions)
    return garment, body, positions, cloth


def test_garmentcode_panels_wrapped_around_the_body_start_nearer_their_partners(real_data):
    folder = real_data / "garmentcode"
    _, body, flat, flat_cloth = _pencil_dress_on_mean_all(folder)
    _, _, wrapped, cloth = _pencil_dress_on_mean_all(folder, wrap=0.02)
    x = np.concatenate(list(wrapped.values()))
    assert count_inside(x, body.vertices, body.faces) == 0
    axis = np.mean([body.landmarks[k][:2] for k in ("neck", "waist", "hip")], axis=0)
    for name, p in wrapped.items():
        if "front" in name or "ftorso" in name:
            assert p[:, 1].max() < axis[1]
        else:
            assert p[:, 1].min() > axis[1]
        np.testing.assert_allclose(p[:, 2], flat[name][:, 2])  # heights kept
    # GarmentCode's planes put side seams 45-55 cm apart; on the body they start within 31 cm
    before = seam_gaps(flat_cloth.positions, flat_cloth.seam_pairs)
    after = seam_gaps(cloth.positions, cloth.seam_pairs)
    assert before.max() > 0.5 and after.max() < 0.31
    assert np.quantile(after, 0.9) < 0.5 * np.quantile(before, 0.9)


@pytest.mark.slow
def test_garmentcode_dress_on_a_garmentcode_body_meets_the_demo_checks(real_data):
    # GarmentCode's own panel transforms, wrapped around the T-posed mean body, 8 cm higher so
    # that the shoulder seams meet above the shoulders; a knit (the skirt has no ease at the
    # hips); the demo's scene over 5 s. (On the A-posed mean_all 2-5 armhole vertices end in the
    # armpit creases, where that mesh crosses itself: docs/dressing.md.)
    _, body, _, cloth = _pencil_dress_on_mean_all(real_data / "garmentcode", "jersey-knit", lift=0.08,
                                                  wrap=0.02, body="mean_all_tpose")
    scene = demo_scene("dress", duration=5.0)
    result = dress(cloth, body.vertices, body.faces, scene.dressing, keep_frames=False)
    x = result.state.x
    assert x[:, 2].max() > body.landmarks["armpit"][2]  # hangs from the shoulders, not slid off
    assert result.checks["largest_seam_gap_m"] < 1e-3
    assert count_inside(x, body.vertices, body.faces) == 0
    assert count_intersecting_triangle_pairs(x, result.final_model.triangles) == 0


@pytest.mark.slow
@pytest.mark.parametrize("garment", ["skirt", "dress"])
def test_the_demo_ends_without_a_single_crossing_and_exits_0(garment, tmp_path, capsys):
    # `efabric demo` as `make demo` runs it (the skirt) and with --garment dress, over the default
    # 18 s (6 cm); two-way contact keeps the body's vertices off the cloth's triangles as well as the
    # cloth's vertices off the body, the crossing guard keeps every step from crossing, and the
    # dress's underarms lie below the arms (docs/dressing.md), so the checks pass and the exit is 0
    assert run(["demo", "--garment", garment, "-o", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["crossing_guard"]["unresolved"] == 0
    assert summary["simulated_seconds"] == pytest.approx(18.0)
    assert summary["largest_seam_gap_m"] < 1e-3 and summary["failed_checks"] == []
    kinds = ("cloth_edges_crossing_body", "body_edges_crossing_cloth", "cloth_edges_crossing_cloth",
             "cloth_vertices_inside_body")
    assert {k: summary[k] for k in kinds} == dict.fromkeys(kinds, 0)
