"""Calibration recovers the parameters behind synthetic measurements."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest
import tomli_w
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from efabric.cli.main import app, main
from efabric.errors import ConfigError, FormatError
from efabric.lab import conversions as cv
from efabric.lab.bending_length import bending_length_test
from efabric.lab.fast import fast_test
from efabric.lab.fit import fit_curves, fit_material, simulate_curve, targets_from_measured
from efabric.lab.library import quadratic_moment_curve, resolve_fabric
from efabric.lab.measured_curves import read_curve, write_curve
from efabric.lab.shear import shear_test
from efabric.physics.material import PiecewiseLinearCurve


def synthetic_fast(truth):
    f = fast_test(truth)
    return {"fast": {"c_warp": 1e3 * bending_length_test(truth, 0.0, tol_deg=1e-4).bending_length_m,
                     "c_weft": 1e3 * bending_length_test(truth, 90.0, tol_deg=1e-4).bending_length_m,
                     "EB5": f.EB5, "E100_warp": f.E100_warp}}


def test_parameters_recovered_within_2_percent():
    truth = resolve_fabric("suiting-wool-plain").material()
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
    fitted = resolve_fabric(str(out))
    assert fitted.values["shear"] == pytest.approx(fig["parameters"]["shear"])


def test_hysteresis_recovered_from_measured_2hg():
    truth = resolve_fabric("suiting-wool-plain").material(shear_friction=0.4)
    two_hg = shear_test(truth, steps=10).two_hg_gf_cm
    start = dataclasses.replace(truth, shear_friction=0.0)
    r = fit_material(start, targets_from_measured({"kes": {"2HG": two_hg}}))
    assert r.material.shear_friction == pytest.approx(0.4, rel=0.02)
    assert abs(r.rows[0]["relative_residual"]) < 2e-3


def test_growing_hysteresis_recovered_from_2hg_and_2hg5():
    truth = resolve_fabric("suiting-wool-plain").material(shear_friction=0.25, shear_friction_growth=5.0)
    r = shear_test(truth, steps=10)
    start = dataclasses.replace(truth, shear_friction=0.0, shear_friction_growth=0.0)
    measured = {"kes": {"2HG": r.two_hg_gf_cm, "2HG5": r.two_hg5_gf_cm}}
    fit = fit_material(start, targets_from_measured(measured))
    assert fit.material.shear_friction == pytest.approx(0.25, rel=0.02)
    assert fit.material.shear_friction_growth == pytest.approx(5.0, rel=0.02)
    assert max(abs(row["relative_residual"]) for row in fit.rows) < 2e-3


def _write(path, kind, x_name, y_name, x, y):
    write_curve(path, kind, x_name, y_name, np.asarray(x), np.asarray(y))
    return read_curve(path)


def test_curves_recovered_from_synthetic_rig_curves(tmp_path):
    base = resolve_fabric("shirting-cotton-poplin").material()
    strain = np.array([0.0, 0.01, 0.02, 0.03, 0.04])
    angle = np.array([0.0, 2.0, 4.0, 6.0, 8.0])
    gamma = np.tan(np.radians(angle))
    kappa = np.linspace(0.0, 250.0, 6)
    truth = dataclasses.replace(
        base, stretch_warp=6000.0, shear=1.0 / gamma[1],
        curve_warp=PiecewiseLinearCurve(tuple(strain), (0.0, 60.0, 160.0, 330.0, 600.0)),
        curve_shear=PiecewiseLinearCurve(tuple(gamma), (0.0, 1.0, 2.5, 4.5, 7.0)),
        moment_warp=quadratic_moment_curve(base.bending_warp, 2e-8, 250.0, 6))
    gf = cv.gf_per_cm_to_n_per_m(1.0)
    curves = [
        _write(tmp_path / "w.csv", "tensile-warp", "strain_percent", "force_gf_per_cm", 100 * strain,
               simulate_curve(truth, "tensile-warp", strain) / gf),
        _write(tmp_path / "s.csv", "shear", "angle_deg", "force_N_per_m", angle,
               simulate_curve(truth, "shear", angle)),
        _write(tmp_path / "b.csv", "bending-warp", "curvature_per_cm", "moment_gf_cm_per_cm", kappa / 100,
               cv.si_moment_to_kes(simulate_curve(truth, "bending-warp", kappa))),
    ]
    r = fit_curves(base, curves)
    for key in ("curve_warp", "curve_shear", "moment_warp"):
        got, want = getattr(r.material, key), getattr(truth, key)
        assert got.x == pytest.approx(want.x, rel=1e-9), key
        assert got.y == pytest.approx(want.y, rel=0.02), key
    assert all(row["relative_rms"] < 1e-3 for row in r.rows)


def test_linear_constants_recovered_from_synthetic_curves(tmp_path):
    truth = resolve_fabric("suiting-wool-plain").material(shear_friction=0.0)
    strain = np.linspace(0.0, 0.03, 7)
    curves = [_write(tmp_path / f"{d}.csv", f"tensile-{d}", "strain", "force_N_per_m", strain,
                     simulate_curve(truth, f"tensile-{d}", strain)) for d in ("weft", "bias")]
    start = dataclasses.replace(truth, stretch_weft=0.6 * truth.stretch_weft, shear=1.5 * truth.shear)
    r = fit_curves(start, curves, mode="linear")
    assert r.material.stretch_weft == pytest.approx(truth.stretch_weft, rel=0.02)
    assert r.material.shear == pytest.approx(truth.shear, rel=0.02)


@pytest.mark.parametrize("text, line, match", [
    ("# test: shear\nangle_deg,force_N_per_m\n0,0\n1,abc\n", 4, "not a number"),
    ("# test: shear\nstrain,force_N_per_m\n0,0\n", 2, "x column"),
    ("# test: tensile-warp\nstrain,moment_N\n0,0\n", 2, "y column"),
    ("# test: tensile-warp\nstrain,force_N_per_m\n0,0\n0.02,1\n0.01,2\n", 5, "increase"),
    ("# test: creep\n", 1, "unknown test"),
    ("# test: shear\nangle_deg,force_N_per_m,extra\n", 2, "two comma-separated"),
])
def test_bad_curve_csv_is_a_one_line_error_naming_file_and_line(tmp_path, monkeypatch, capsys, text, line,
                                                                 match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(FormatError, match=match) as info:
        read_curve(path)
    assert info.value.path == str(path) and info.value.item == f"line {line}"
    monkeypatch.setattr(sys, "argv", ["efabric", "lab", "fit", "--curve", str(path), "--start",
                                      "suiting-wool-plain", "-o", str(tmp_path / "fitted.toml")])
    with pytest.raises(SystemExit) as ex:
        main()
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"efabric: {path}: line {line}: {info.value.problem}"]
    assert list(tmp_path.iterdir()) == [path]  # nothing written


@given(st.lists(st.tuples(st.floats(1e-6, 1.0), st.floats(-1e3, 1e3)), min_size=3, max_size=20,
                unique_by=lambda p: p[0]))
def test_curve_csv_round_trip(points):
    import tempfile

    pts = sorted(points)
    x, y = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    with tempfile.TemporaryDirectory() as d:
        c = _write(f"{d}/c.csv", "tensile-weft", "strain_percent", "force_gf_per_cm", x, y)
    assert c.kind == "tensile-weft" and c.direction == "weft"
    assert c.x == pytest.approx(x / 100, rel=1e-9)
    assert c.y == pytest.approx(y * cv.gf_per_cm_to_n_per_m(1.0), rel=1e-9, abs=1e-12)


@given(st.text(max_size=200))
def test_curve_reader_fails_only_with_format_errors(text):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = f"{d}/c.csv"
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        try:
            read_curve(path)
        except FormatError:
            pass


def test_fit_cli_with_curves_writes_a_loadable_fabric(tmp_path):
    truth = resolve_fabric("suiting-wool-plain").material(stretch_weft=900.0)
    strain = np.linspace(0.0, 0.04, 5)
    csv = tmp_path / "weft.csv"
    write_curve(csv, "tensile-weft", "strain", "force_N_per_m", strain,
                simulate_curve(truth, "tensile-weft", strain))
    out = tmp_path / "fitted.toml"
    result = CliRunner().invoke(app, ["lab", "fit", "--curve", str(csv), "--start", "suiting-wool-plain",
                                      "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    fig = json.loads(result.output)
    assert fig["curves"][0]["parameter"] == "curve_weft" and fig["curves"][0]["relative_rms"] < 1e-3
    fitted = resolve_fabric(str(out)).material()
    assert fitted.curve_weft is not None
    assert fitted.curve_weft.value(0.04) == pytest.approx(fig["fitted_curves"]["curve_weft"]["stress"][-1])
    assert fitted.shear_friction == pytest.approx(truth.shear_friction)
