"""FAST-3 extension meter against the exact uniaxial solution of the membrane law and FAST's G = 123/EB5."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab import conversions as cv
from efabric.lab.fast import end_loads, extension, fast_test
from efabric.lab.library import resolve_fabric


def uniaxial_strain(line_load: float, modulus: float) -> float:
    """Green-strain linear law, uniaxial stress: T = lam * E * (lam^2 - 1) / 2 (nominal, per rest width)."""
    return brentq(lambda e: (1 + e) * modulus * ((1 + e) ** 2 - 1) / 2 - line_load, 0.0, 1.0, xtol=1e-14)


def test_end_loads_sum_to_the_line_load():
    p2 = np.column_stack([np.zeros(5), [0.0, 0.01, 0.02, 0.035, 0.05]])
    f = end_loads(p2, np.arange(5), 10.0)
    assert f.sum() == pytest.approx(0.5)
    assert f[0] == pytest.approx(0.05)


@pytest.mark.parametrize("angle,key", [(0.0, "stretch_warp"), (90.0, "stretch_weft")])
def test_warp_and_weft_extensions_match_the_uniaxial_solution(angle, key):
    m = resolve_fabric("wang-11oz-black-denim").material()
    t = np.array([cv.gf_per_cm_to_n_per_m(v) for v in (5.0, 20.0, 100.0)])
    sim = extension(m, angle, t)
    # Uniaxial stress with free lateral contraction: the modulus is E_i itself (section 2.1).
    exact = [uniaxial_strain(v, getattr(m, key)) for v in t]
    assert sim == pytest.approx(exact, rel=0.005)


def test_off_axis_extension_matches_the_orthotropic_formula():
    m = resolve_fabric("wang-royal-target").material()
    c = cv.OrthotropicConstants(m.stretch_warp, m.stretch_weft, m.poisson_warp_weft, m.shear)
    for angle in (22.5, 45.0, 67.5):
        e = extension(m, angle, np.array([0.5]))[0]  # small strain: linear theory
        assert 0.5 / e == pytest.approx(cv.off_axis_stretch(np.radians(angle), c), rel=0.01)


@pytest.mark.parametrize("name", ["wang-royal-target", "shirting-cotton-poplin", "denim-cotton-heavy"])
def test_bias_shear_rigidity_within_5_percent_for_wovens(name):
    m = resolve_fabric(name).material()
    r = fast_test(m)
    assert r.shear_rigidity_N_m == pytest.approx(m.shear, rel=0.05)
    assert r.formability_warp_mm2 == pytest.approx(
        m.bending_warp * 1e6 * (r.E20_warp - r.E5_warp) / 14.7)


def test_fast_cli_json():
    result = CliRunner().invoke(app, ["lab", "fast", "-m", "wang-royal-target", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["E100_warp"] > out["E20_warp"] > out["E5_warp"] > 0
    assert out["shear_rigidity_N_m"] == pytest.approx(123.0 / out["EB5"])
