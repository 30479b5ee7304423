"""Eischen tip-loaded cantilever against the elastica; pure bending to a quarter circle; CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab.cantilever import pure_bending, tip_loaded_cantilever


def errors(lam, n):
    r = tip_loaded_cantilever(lam, n)
    return (abs(r.dx_over_L / r.reference_dx_over_L - 1), abs(r.dy_over_L / r.reference_dy_over_L - 1))


@pytest.mark.parametrize("lam", [1.0, 5.0, 12.0])
def test_tip_within_tolerance_and_second_order(lam):
    e16, e32 = errors(lam, 16), errors(lam, 32)
    assert max(e16) < 0.01
    assert max(e32) < 0.003
    assert e16[0] / e32[0] >= 3.5
    assert e16[1] / e32[1] >= 3.5


def test_zero_load_leaves_the_strip_straight():
    r = tip_loaded_cantilever(0.0, 8)
    assert r.dx_over_L == pytest.approx(0.0, abs=1e-12)
    assert r.dy_over_L == pytest.approx(0.0, abs=1e-12)


def test_end_moment_bends_a_quarter_circle():
    tip, ref = pure_bending(16)
    assert np.abs(tip / ref - 1).max() < 0.005


def test_cli_json_and_bad_lambda():
    runner = CliRunner()
    out = runner.invoke(app, ["lab", "cantilever", "--lambda", "2", "--elements", "8", "--json"])
    assert out.exit_code == 0, out.output
    fig = json.loads(out.stdout)
    assert set(fig) == {"lambda", "elements", "dx_over_L", "dy_over_L", "reference_dx_over_L",
                        "reference_dy_over_L"}
    assert fig["reference_dy_over_L"] == pytest.approx(0.49346, abs=1e-5)
    assert abs(fig["dy_over_L"] / fig["reference_dy_over_L"] - 1) < 0.01
    bad = subprocess.run([sys.executable, "-m", "efabric", "lab", "cantilever",
                          "--lambda", "-1"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip() == "efabric: --lambda: must lie in [0, 20], got -1.0"
