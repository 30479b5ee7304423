"""ASTM D1388 / FAST-2 bending length: heavy-elastica reference and the simulated rig."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab.bending_length import (
    bending_length_test,
    elastica_load_for_chord,
    heavy_elastica,
    heavy_elastica_overhang,
)
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.library import fabric_from_dict, resolve_fabric

RHO = 0.2  # kg/m^2


def strip_material(c: float, weft: float = 1.0, bias: float = 1.0):
    """A material of bending length c (m) along the warp; weft and bias rigidities as ratios."""
    b = RHO * STANDARD_GRAVITY * c**3
    return dataclasses.replace(resolve_fabric("feng-l207").material(), areal_density=RHO, bending_warp=b,
                               bending_weft=weft * b, bending_bias=bias * b)


def test_heavy_elastica_matches_the_reference_table():
    # physics-validation.md 3.1: Lambda = 2 -> chord 13.86 deg, y/L 0.2385, x/L 0.9669; 41.5 deg at 8.0042.
    r = heavy_elastica(2.0)
    assert r["chord_deg"] == pytest.approx(13.86, abs=0.005)
    assert (r["y_tip"], r["x_tip"]) == pytest.approx((0.2385, 0.9669), abs=5e-5)
    assert heavy_elastica(0.05)["y_tip"] == pytest.approx(0.05 / 8, rel=2e-3)  # small-deflection limit
    assert elastica_load_for_chord() == pytest.approx(8.0042, abs=2e-4)


@pytest.mark.parametrize("c", [0.007, 0.015, 0.027, 0.039])
def test_bending_length_recovered_over_the_feng_range(c):
    r = bending_length_test(strip_material(c))
    assert r.bending_length_m == pytest.approx(c, rel=0.01)
    assert r.overhang_m == pytest.approx(2 * r.bending_length_m)
    assert r.chord_deg == pytest.approx(41.5, abs=0.01)


@pytest.mark.parametrize("angle", [0.0, 45.0, 90.0])
def test_warp_weft_bias_rigidities_recovered(angle):
    m = strip_material(0.02, weft=0.4, bias=0.6)
    r = bending_length_test(m, angle)
    assert r.flexural_rigidity_N_m == pytest.approx(float(m.bending_rigidity(np.radians(angle))), rel=0.03)


# Feng et al. 2022 dataset.csv rows (line: density, linear warp/weft/diag x1e9, nonlinear x1e12): the
# set's extremes of anisotropy among its 251 distinct rows. l044: warp/weft 11.9; l088: bias 0.16 x
# the geometric mean of warp and weft; l090: bias 4.95 x (2.5 x B1 + B2: a bending Poisson ratio);
# l260: warp/weft 3.8 and bias 2.0 x, formerly +11.1 % in c.
FENG_ROWS = {
    44: (0.1998, 31516.0, 2644.1, 12120.2, -90423.0, -12201.8, -28007.4),
    88: (0.0500, 1752.7, 4437.2, 459.9, -2333.5, -2354.0, -1226.2),
    90: (0.0752, 3095.6, 2780.6, 14530.9, -16976.2, -14509.9, -47644.4),
    260: (0.1228, 9917.0, 2614.9, 10217.1, -16808.3, -7965.2, -12518.4),
}
FENG_COLUMNS = ("density", "linear_warp", "linear_weft", "linear_diag", "nonlinear_warp", "nonlinear_weft",
                "nonlinear_diag")


def feng_row(line: int):
    data = {"name": f"feng-l{line:03d}", "category": "feng2022", "description": "", "source": "",
            "provenance": "", "measured": {"feng": dict(zip(FENG_COLUMNS, FENG_ROWS[line], strict=True))}}
    return fabric_from_dict(data, Path(f"feng-l{line:03d}.toml"))


@pytest.mark.parametrize("line", sorted(FENG_ROWS))
def test_feng_extremes_give_back_warp_weft_and_bias_within_1_percent(line):
    """The held narrow strip's c against the heavy elastica of each direction's measured B."""
    m = feng_row(line).material()
    w = m.areal_density * STANDARD_GRAVITY
    for angle, b in ((0.0, m.bending_warp), (45.0, m.bending_bias), (90.0, m.bending_weft)):
        c = bending_length_test(m, angle).bending_length_m
        assert c == pytest.approx((8.0042 / 8 * b / w) ** (1 / 3), rel=0.01), angle


def test_feng_nonlinear_law_gives_back_each_direction():
    """Feng's M = k1 k + k2 k^2 per direction (l260) against the heavy elastica of that curve."""
    m = feng_row(260).material(nonlinear=True)
    w = m.areal_density * STANDARD_GRAVITY
    for angle, curve in ((0.0, m.moment_warp), (45.0, m.moment_bias), (90.0, m.moment_weft)):
        c = bending_length_test(m, angle).bending_length_m
        guess = 2.0 * (float(m.bending_rigidity(np.radians(angle))) / w) ** (1 / 3)
        assert 2 * c == pytest.approx(heavy_elastica_overhang(curve.inverse, w, guess), rel=0.01), angle


def test_heavy_elastica_overhang_of_a_linear_law_is_the_bending_length():
    b, w = 2e-6, 0.2 * STANDARD_GRAVITY
    o = heavy_elastica_overhang(lambda m: m / b, w, 0.05)
    assert o == pytest.approx(2 * (elastica_load_for_chord() / 8 * b / w) ** (1 / 3), rel=1e-6)


def test_mesh_rotation_changes_c_by_at_most_2_percent():
    m = strip_material(0.02)
    cs = [bending_length_test(m, nx=16, ny=10, width_m=0.025, rotation_deg=r).bending_length_m
          for r in (0.0, 15.0, 30.0, 45.0)]
    assert max(cs) / min(cs) - 1 <= 0.02
    assert cs[0] == pytest.approx(0.02, rel=0.01)


def test_bending_length_cli_json():
    result = CliRunner().invoke(app, ["lab", "bending-length", "--material", "wang-royal-target", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    expected = resolve_fabric("wang-royal-target").bending_length("warp")
    assert out["bending_length_m"] == pytest.approx(expected, rel=0.01)
    assert out["overhang_m"] == pytest.approx(2 * out["bending_length_m"])
    assert out["flexural_rigidity_N_m"] > 0


def test_bending_length_cli_nonlinear_uses_the_feng_curve():
    fabric = resolve_fabric("feng-l207")
    result = CliRunner().invoke(app, ["lab", "bending-length", "--material", "feng-l207", "--nonlinear",
                                      "--json"])
    assert result.exit_code == 0, result.output
    m = fabric.material(nonlinear=True)
    w = m.areal_density * STANDARD_GRAVITY
    reference = heavy_elastica_overhang(m.moment_warp.inverse, w, 2 * fabric.bending_length("warp"))
    assert 2 * json.loads(result.output)["bending_length_m"] == pytest.approx(reference, rel=0.01)
    assert reference < 2 * fabric.bending_length("warp") * (8.0042 / 8) ** (1 / 3)  # Feng's k2 < 0 softens
