"""ASTM D1388 / FAST-2 bending length: heavy-elastica reference and the simulated rig."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab.bending_length import bending_length_test, elastica_load_for_chord, heavy_elastica
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.library import resolve_fabric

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
