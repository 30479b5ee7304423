"""The bundled garments through the whole pipeline, the demo's outputs, and the bundled .seam files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from efabric.demo import run_demo
from efabric.errors import PatternError
from efabric.io.trj import TrajectoryReader
from efabric.patterns import samples
from efabric.patterns.dxf import read_dxf
from efabric.patterns.mesh import mesh_quality
from efabric.patterns.pipeline import bundled_garment_files, prepare_garment
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seams import check_seams, range_points


@pytest.mark.parametrize("name", ["skirt", "dress"])
def test_bundled_seam_file_matches_the_parametric_sample_and_the_dxf(name):
    pattern, seams = getattr(samples, name)()
    dxf, seam_file = bundled_garment_files(name)
    data = read_seam_file(seam_file)
    assert data.seams == seams
    assert data.belt == {p.name: p.belt_points for p in pattern.pieces if p.belt_points}
    imported = read_dxf(dxf)
    for s in seams:  # the indices address the same points in the DXF as imported
        for r in (s.a, s.b):
            np.testing.assert_allclose(
                range_points(imported.piece(r.piece), r), range_points(pattern.piece(r.piece), r), atol=1e-9
            )


@pytest.mark.parametrize("name", ["skirt", "dress"])
def test_prepared_garment_is_seamed_and_meshed_to_the_bounds(name):
    dxf, _ = bundled_garment_files(name)
    raw = read_dxf(dxf)
    pattern, seams, meshes = prepare_garment(name, spacing=0.03)
    assert check_seams(pattern, seams) == []
    for p in pattern.pieces:
        q = mesh_quality(meshes[p.name], p, 28.0)
        assert q.boundary_preserved and q.area_relative_error < 1e-9
        assert q.min_angle_deg >= 28.0 and q.below_bound_triangles == 0
        assert p.area == pytest.approx(raw.piece(p.name).area, rel=2e-3)  # resampling curved sides


def test_unknown_bundled_garment():
    with pytest.raises(PatternError, match="no bundled garment"):
        prepare_garment("kilt")


def test_demo_writes_pictures_trajectory_and_summary(tmp_path):
    out = tmp_path / "out"
    run_demo("skirt", str(out), duration=0.1)
    png = (out / "pattern.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert (out / "skirt.png").read_bytes()[:8] == png[:8]
    summary = json.loads((out / "summary.json").read_text())
    patterns = summary["pattern"]
    assert [p["name"] for p in patterns["pieces"]] == ["skirt_front", "skirt_back", "waistband"]
    assert all(p["boundary_preserved"] for p in patterns["pieces"])
    assert len(patterns["seams"]) == 5 and patterns["seam_problems"] == []
    frames = TrajectoryReader(out / "skirt.trj")
    assert len(frames) >= 2 and frames[0].shape == (summary["vertices"], 3)
    assert summary["simulated_seconds"] == pytest.approx(0.1, abs=0.02)
    for key in ("avatar_triangles", "wall_seconds", "largest_seam_gap_m", "cloth_vertices_inside_body",
                "intersecting_cloth_triangle_pairs"):
        assert key in summary
