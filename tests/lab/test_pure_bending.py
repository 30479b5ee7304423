"""KES-FB2 pure bending rig against the input bending laws."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.errors import ConfigError
from efabric.lab.library import resolve_fabric
from efabric.lab.pure_bending import arc, pure_bending_test


def test_arc_is_isometric_and_continues_along_the_tangent():
    s = np.column_stack([np.linspace(-0.002, 0.012, 15), np.zeros(15)])
    x = arc(s, 200.0)
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    assert np.all(seg <= 0.001 + 1e-12) and seg.min() > 0.001 * (1 - 1e-2)


@pytest.mark.parametrize("angle,key", [(0.0, "bending_warp"), (90.0, "bending_weft"), (45.0, "bending_bias")])
def test_linear_rigidity_recovered_within_2_percent(angle, key):
    m = resolve_fabric("wang-pink-ribbon-brown").material()
    r = pure_bending_test(m, angle, steps=6)
    assert r.bending_rigidity_N_m == pytest.approx(getattr(m, key), rel=0.02)


def test_nonlinear_feng_law_matches_at_full_curvature():
    m = resolve_fabric("feng-l207").material(nonlinear=True)
    r = pure_bending_test(m, 0.0, curvatures=[-250.0, 50.0, 150.0, 250.0])
    law = float(m.moment_warp.value(250.0))
    assert r.moment[-1] == pytest.approx(law, rel=0.02)
    assert r.moment[0] == pytest.approx(-law, rel=0.02)
    # The slope B is the input law's secant over 0.5..1.5 1/cm.
    secant = float(np.diff(m.moment_warp.value(np.array([50.0, 150.0])))[0]) / 100.0
    assert r.bending_rigidity_N_m == pytest.approx(secant, rel=0.02)


def test_too_few_curvatures_in_the_slope_range_is_an_error():
    with pytest.raises(ConfigError, match="curvatures"):
        pure_bending_test(resolve_fabric("feng-l207").material(), curvatures=[100.0, 250.0])


def test_pure_bending_cli(tmp_path):
    png = tmp_path / "m.png"
    result = CliRunner().invoke(app, ["lab", "pure-bending", "-m", "silk-crepe-de-chine", "--json",
                                      "--plot", str(png)])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    b = resolve_fabric("silk-crepe-de-chine").values["bending_warp"]
    assert out["B_kes_gf_cm2_per_cm"] == pytest.approx(0.025, rel=0.02)
    assert out["bending_rigidity_N_m"] == pytest.approx(b, rel=0.02)
    assert png.stat().st_size > 1000
