"""Calibration recovers the parameters behind synthetic measurements."""

from __future__ import annotations

import dataclasses
import json

import pytest
import tomli_w
from typer.testing import CliRunner

from efabric.cli import app
from efabric.errors import ConfigError
from efabric.lab.bending_length import bending_length_test
from efabric.lab.fast import fast_test
from efabric.lab.fit import fit_material, targets_from_measured
from efabric.lab.library import get_fabric


def synthetic_fast(truth):
    f = fast_test(truth)
    return {"fast": {"c_warp": 1e3 * bending_length_test(truth, 0.0, tol_deg=1e-4).bending_length_m,
                     "c_weft": 1e3 * bending_length_test(truth, 90.0, tol_deg=1e-4).bending_length_m,
                     "EB5": f.EB5, "E100_warp": f.E100_warp}}


def test_parameters_recovered_within_2_percent():
    truth = get_fabric("suiting-wool-plain").material()
    start = dataclasses.replace(truth, bending_warp=1.6 * truth.bending_warp,
                                bending_weft=0.6 * truth.bending_weft, shear=1.4 * truth.shear,
                                stretch_warp=0.7 * truth.stretch_warp)
    r = fit_material(start, targets_from_measured(synthetic_fast(truth)))
    for key in ("bending_warp", "bending_weft", "shear", "stretch_warp"):
        assert getattr(r.material, key) == pytest.approx(getattr(truth, key), rel=0.02), key
    assert all(abs(row["relative_residual"]) < 2e-3 for row in r.rows)


def test_conflicting_or_empty_measurements_are_errors():
    with pytest.raises(ConfigError, match="bending_warp"):
        targets_from_measured({"fast": {"c_warp": 15.0}, "kes": {"B_warp": 0.1}})
    with pytest.raises(ConfigError, match="no fittable"):
        targets_from_measured({"fast": {"W": 168.0}})


def test_fit_cli_writes_a_fabric_file(tmp_path):
    src = tmp_path / "measured.toml"
    src.write_text(tomli_w.dumps({"name": "m", "measured": {"fast": {"W": 168.0, "EB5": 3.0}}}))
    out = tmp_path / "fitted.toml"
    result = CliRunner().invoke(app, ["lab", "fit", "--measured", str(src), "--start", "suiting-wool-plain",
                                      "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    fig = json.loads(result.output)
    assert abs(fig["quantities"][0]["relative_residual"]) < 2e-3
    fitted = get_fabric(str(out))
    assert fitted.values["shear"] == pytest.approx(fig["parameters"]["shear"])
