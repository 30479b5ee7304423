"""Tensile rig: off-axis modulus, KES-FB1 EMT/LT/WT/RT against the input curve, command line."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from efabric.cli.main import main
from efabric.lab.tensile import KES_MAX_FORCE, tensile_test
from efabric.physics.material import Material, PiecewiseLinearCurve


def _material(**kw) -> Material:
    base = dict(name="ortho", areal_density=0.2, thickness=5e-4, stretch_warp=1200.0, stretch_weft=500.0,
                shear=45.0, poisson_warp_weft=0.3, bending_warp=1e-6, bending_weft=1e-6, bending_bias=1e-6)
    base.update(kw)
    return Material(**base)


def _rotated_modulus(m: Material, angle_deg: float) -> float:
    """Independent reference: rotate a unit uniaxial stress into the material frame, apply S, rotate back."""
    t = np.radians(angle_deg)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])  # material axes in the pull frame
    sigma = rot.T @ np.diag([1.0, 0.0]) @ rot
    e1, e2, g, nu = m.stretch_warp, m.stretch_weft, m.shear, m.poisson_warp_weft
    eps11 = sigma[0, 0] / e1 - nu * sigma[1, 1] / e1
    eps22 = sigma[1, 1] / e2 - nu * sigma[0, 0] / e1
    half_gamma = sigma[0, 1] / (2 * g)
    strain = rot @ np.array([[eps11, half_gamma], [half_gamma, eps22]]) @ rot.T
    return 1.0 / strain[0, 0]


@pytest.mark.parametrize("angle", [0.0, 22.5, 45.0, 67.5, 90.0, 37.0])
def test_off_axis_modulus_of_narrow_strips(angle):
    m = _material()
    result = tensile_test(m, angle, max_strain=1e-3, steps=1, narrow=True)
    assert result.modulus == pytest.approx(_rotated_modulus(m, angle), rel=1e-3)  # issue target: 1 %


WARP = PiecewiseLinearCurve((-0.02, 0.0, 0.02, 0.04, 0.06), (-4.0, 0.0, 40.0, 200.0, 700.0))
WEFT = PiecewiseLinearCurve((0.0, 0.05, 0.12), (0.0, 60.0, 600.0))


def _kes_reference(curve: PiecewiseLinearCurve) -> tuple[float, float, float]:
    """EMT (%), LT, WT (J/m^2) of the curve itself: eps_m where it reaches F_m, exact integral."""
    x, y = curve.arrays()
    eps_m = float(np.interp(KES_MAX_FORCE, y, x))
    xs = np.append(x[(x > 0) & (x < eps_m)], eps_m)
    xs = np.concatenate([[0.0], xs])
    wt = float(np.trapezoid(curve.value(xs), xs))  # exact for a piecewise-linear curve on its breaks
    return 100 * eps_m, wt / (0.5 * KES_MAX_FORCE * eps_m), wt


@pytest.mark.parametrize(("angle", "narrow"), [(0.0, True), (0.0, False), (90.0, False)])
def test_kes_values_match_the_input_curve(angle, narrow):
    m = _material(poisson_warp_weft=0.0, curve_warp=WARP, curve_weft=WEFT)
    result = tensile_test(m, angle, narrow=narrow, steps=24)
    emt, lt, wt = _kes_reference(WARP if angle == 0 else WEFT)
    kes = result.kes()
    assert kes["EMT_percent"] == pytest.approx(emt, rel=2e-2)
    assert kes["LT"] == pytest.approx(lt, rel=2e-2)
    assert kes["WT_J_per_m2"] == pytest.approx(wt, rel=2e-2)
    assert kes["RT_percent"] == pytest.approx(100.0, abs=1e-6)
    assert result.stress[-1] == pytest.approx(KES_MAX_FORCE, rel=1e-8)
    curve = WARP if angle == 0 else WEFT
    assert np.allclose(result.stress, curve.value(result.strain), rtol=1e-2, atol=1e-6)
    assert result.modulus == pytest.approx(float(curve.slope(0.0)), rel=1e-3)


def _run_cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["efabric", "lab", "tensile", *args])
    try:
        main()
        code = 0
    except SystemExit as ex:
        code = ex.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_and_plot(monkeypatch, capsys, tmp_path):
    png = tmp_path / "curve.png"
    code, out, _ = _run_cli(monkeypatch, capsys, "--material", "sheet-bench", "--angle", "30", "--narrow",
                            "--max-strain", "0.002", "--steps", "2", "--plot", str(png), "--json")
    assert code == 0
    figures = json.loads(out)
    assert figures["angle_deg"] == 30.0 and len(figures["strain"]) == len(figures["stress_N_per_m"]) == 3
    assert figures["modulus_N_per_m"] == pytest.approx(1000.0, rel=1e-3)  # isotropic E h
    assert png.read_bytes()[:4] == b"\x89PNG"
    code, out, _ = _run_cli(monkeypatch, capsys, "--material", "wool-suiting", "--narrow", "--steps", "8",
                            "--json")
    kes = json.loads(out)
    assert {"EMT_percent", "LT", "WT_gf_cm_per_cm2", "RT_percent"} <= kes.keys()
    assert kes["stress_N_per_m"][-1] == pytest.approx(490.3325, rel=1e-6)


def test_cli_takes_fabric_library_names(monkeypatch, capsys):
    from efabric.lab.library import resolve_fabric

    code, out, _ = _run_cli(monkeypatch, capsys, "--material", "shirting-cotton-poplin", "--angle", "45",
                            "--narrow", "--max-strain", "0.001", "--steps", "1", "--json")
    assert code == 0
    expected = _rotated_modulus(resolve_fabric("shirting-cotton-poplin").material(), 45.0)
    assert json.loads(out)["modulus_N_per_m"] == pytest.approx(expected, rel=1e-3)


def test_cli_bad_material_and_strain_exit_2(monkeypatch, capsys, tmp_path):
    code, _, err = _run_cli(monkeypatch, capsys, "--material", "no-such-cloth", "--json")
    assert code == 2 and err.startswith("efabric: no-such-cloth: unknown material")
    code, _, err = _run_cli(monkeypatch, capsys, "--material", "denim", "--max-strain", "-1")
    assert code == 2 and "--max-strain" in err
    missing = str(tmp_path / "no" / "a.png")
    code, _, err = _run_cli(monkeypatch, capsys, "--material", "denim", "--plot", missing)
    assert code == 2 and "--out" in err
    assert list(tmp_path.iterdir()) == []


def test_fast_bias_extension_gives_the_shear_rigidity():
    """FAST-3: a 45 deg strip at 5 gf/cm; G = 123 / EB5 within 5 % of G12 h when E1, E2 >> G12."""
    m = _material(stretch_warp=2000.0, stretch_weft=1800.0, shear=40.0, poisson_warp_weft=0.2)
    result = tensile_test(m, 45.0, narrow=True, max_force=4.903325, steps=4)
    eb5 = result.kes()["EMT_percent"]
    assert 123.0 / eb5 == pytest.approx(m.shear, rel=5e-2)
