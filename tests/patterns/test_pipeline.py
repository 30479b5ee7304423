"""The bundled garments through the whole pipeline, the demo's outputs, and the bundled .seam files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from efabric.demo import run_demo
from efabric.errors import PatternError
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


def test_demo_writes_picture_and_summary(tmp_path):
    run_demo("skirt", str(tmp_path / "out"))
    png = (tmp_path / "out" / "pattern.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [p["name"] for p in summary["pieces"]] == ["skirt_front", "skirt_back", "waistband"]
    assert all(p["boundary_preserved"] for p in summary["pieces"])
    assert len(summary["seams"]) == 5 and summary["seam_problems"] == []
