"""Compression buckling against Euler and the elastica; shear-buckling onset trend."""

from __future__ import annotations

import dataclasses
import json

import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.errors import ConfigError
from efabric.lab.buckling import compression_buckling, elastica_load_ratio, euler_load, shear_buckling
from efabric.lab.library import resolve_fabric


@pytest.mark.parametrize("case", ["clamped-free", "clamped-clamped"])
def test_critical_load_within_2_percent_of_euler(case):
    m = resolve_fabric("wang-royal-target").material()
    r = compression_buckling(m, case)
    assert r.critical_load_N_m == pytest.approx(euler_load(m.bending_warp, 0.05, case), rel=0.02)


def test_weft_strip_uses_the_weft_rigidity():
    m = resolve_fabric("wang-11oz-black-denim").material()
    r = compression_buckling(m, "clamped-free", 90.0)
    assert r.critical_load_N_m == pytest.approx(euler_load(m.bending_weft, 0.05, "clamped-free"), rel=0.02)


def test_post_buckled_cantilever_follows_the_elastica():
    r = compression_buckling(resolve_fabric("wang-royal-target").material(), "clamped-free", post_factor=1.2)
    assert elastica_load_ratio(r.tip_rotation_deg) == pytest.approx(
        r.post_load_N_m / r.critical_load_N_m, rel=0.02)
    assert elastica_load_ratio(0.0) == pytest.approx(1.0)


def test_unknown_case_is_an_error():
    with pytest.raises(ConfigError):
        compression_buckling(resolve_fabric("wang-royal-target").material(), "pinned")


def test_shear_wrinkling_onset_grows_with_bending_rigidity():
    m = resolve_fabric("suiting-wool-plain").material()
    stiff = dataclasses.replace(m, bending_warp=8 * m.bending_warp, bending_weft=8 * m.bending_weft,
                                bending_bias=8 * m.bending_bias)
    soft_onset = shear_buckling(m, nx=16, ny=4, steps=8).onset_angle_deg
    stiff_onset = shear_buckling(stiff, nx=16, ny=4, steps=8).onset_angle_deg
    assert soft_onset is not None and 0 < soft_onset < 8
    assert stiff_onset is None or stiff_onset > soft_onset


def test_buckling_cli_json():
    result = CliRunner().invoke(app, ["lab", "buckling", "-m", "wang-royal-target", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["ratio_to_euler"] == pytest.approx(1.0, abs=0.02)
