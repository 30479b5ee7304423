"""The demo's checks (issue 4) on the bundled garments and on a GarmentCode pattern: every seam
closed, no cloth vertex inside the body, no intersecting cloth triangle pairs."""

import numpy as np
import pytest

from efabric.avatar.loading import load_avatar
from efabric.avatar.parametric import default_avatar
from efabric.demo import demo_scene
from efabric.garment.assemble import place_garment
from efabric.garment.garmentcode import garmentcode_garment
from efabric.garment.job import PreparedGarment, run_dressing
from efabric.patterns.pipeline import prepare_garment
from efabric.physics.collision.checks import count_inside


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
