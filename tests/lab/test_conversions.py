"""Unit converters KES <-> FAST <-> SI against hand-computed and published numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from efabric.errors import MaterialError
from efabric.lab import conversions as cv


def test_fast_worked_example():
    # FAST-2 worked example (physics-validation.md 3.1): W = 168 g/m^2, c = 15 mm -> 5.56 uN*m.
    assert cv.fast_bending_rigidity(168.0, 15.0) * 1e6 == pytest.approx(5.56, abs=0.005)
    assert cv.fast_bending_rigidity(168.0, 14.5) * 1e6 == pytest.approx(5.02, abs=0.005)


def test_kes_bending_and_shear_constants():
    assert cv.kes_bending_to_si(1.0) == pytest.approx(9.807e-5, rel=1e-4)
    assert cv.kes_shear_to_si(1.0) == pytest.approx(56.19, rel=1e-3)
    assert cv.gf_per_cm_to_n_per_m(500.0) == pytest.approx(490.3, rel=1e-4)
    assert cv.kes_energy_to_si(1.0) == pytest.approx(0.980665)
    assert cv.kes_moment_to_si(1.0) == pytest.approx(9.807e-3, rel=1e-4)
    assert cv.mg_per_cm2_to_kg_per_m2(20.0) == pytest.approx(0.2)
    assert cv.g_per_m2_to_kg_per_m2(168.0) == pytest.approx(0.168)


def test_kes_hysteresis_is_twice_the_slip_force():
    # A loop of width 2HG = 2 gf/cm comes from a slip force of 1 gf/cm = 0.980665 N/m.
    assert cv.kes_hysteresis_to_shear_friction(2.0) == pytest.approx(0.980665, rel=1e-12)


@pytest.mark.parametrize(("two_hg", "two_hg5", "f0", "f1"), [
    (2.0, 2.0, 0.980665, 0.0),  # equal widths: a constant slip force
    (0.5, 1.5, None, None),  # the common case: passes through both widths
    (0.1, 2.0, 0.0, 0.980665 / np.tan(np.radians(5.0))),  # 2HG5 > 10 2HG: through 2HG5 from zero
    (1.5, 0.5, 0.980665 / 2, 0.0),  # 2HG5 < 2HG: the mean, constant
])
def test_kes_hysteresis_pair_gives_the_slip_force_law(two_hg, two_hg5, f0, f1):
    got = cv.kes_hysteresis_to_friction_law(two_hg, two_hg5)
    assert min(got) >= 0
    if f0 is None:
        for angle, width in ((0.5, two_hg), (5.0, two_hg5)):
            force = got[0] + got[1] * np.tan(np.radians(angle))
            assert force == pytest.approx(cv.kes_hysteresis_to_shear_friction(width), rel=1e-12)
    else:
        assert got == pytest.approx((f0, f1), rel=1e-12)


def test_fast_shear_rigidity_matches_bias_derivation():
    # A bias strip under 5 gf/cm with G12h >> E: G = T / (4 eps) (section 2.1) ~ 123 / EB5.
    t5 = cv.gf_per_cm_to_n_per_m(5.0)
    eb5 = 2.0
    assert cv.fast_shear_rigidity(eb5) == pytest.approx(t5 / (4 * eb5 / 100), rel=0.005)
    assert cv.fast_eb5_from_shear(cv.fast_shear_rigidity(eb5)) == pytest.approx(eb5)
    with pytest.raises(MaterialError):
        cv.fast_shear_rigidity(0.0)


def test_formability_definition():
    # B = 5.56 uN*m, E20 - E5 = 1.47 % -> F = 0.556 mm^2.
    assert cv.fast_formability(5.56e-6, 2.47, 1.0) == pytest.approx(0.556)


def test_bending_length_round_trip():
    rho = 0.2
    c = cv.bending_length(cv.flexural_rigidity(0.02, rho), rho)
    assert c == pytest.approx(0.02)


@given(st.floats(1e-4, 1e4))
def test_inverse_pairs(value):
    pairs = [
        (cv.kes_bending_to_si, cv.si_bending_to_kes),
        (cv.kes_shear_to_si, cv.si_shear_to_kes),
        (cv.kes_moment_to_si, cv.si_moment_to_kes),
        (cv.kes_energy_to_si, cv.si_energy_to_kes),
        (cv.gf_per_cm_to_n_per_m, cv.n_per_m_to_gf_per_cm),
        (cv.mg_per_cm2_to_kg_per_m2, cv.kg_per_m2_to_mg_per_cm2),
        (cv.g_per_m2_to_kg_per_m2, cv.kg_per_m2_to_g_per_m2),
        (cv.kes_hysteresis_to_shear_friction, cv.shear_friction_to_kes_hysteresis),
    ]
    for forward, back in pairs:
        assert back(forward(value)) == pytest.approx(value, rel=1e-12)


def test_off_axis_formula_is_inverse_rotated_compliance():
    c = cv.OrthotropicConstants(400.0, 200.0, 0.3, 30.0)
    s = np.array([[1 / c.stretch_warp, -c.poisson_warp_weft / c.stretch_warp, 0],
                  [-c.poisson_warp_weft / c.stretch_warp, 1 / c.stretch_weft, 0],
                  [0, 0, 1 / c.shear]])
    for theta in np.radians([0.0, 22.5, 45.0, 67.5, 90.0]):
        cs, sn = np.cos(theta), np.sin(theta)
        # Strain along the strip under unit uniaxial stress along it.
        stress = np.array([cs * cs, sn * sn, cs * sn])
        strain = s @ stress
        along = strain[0] * cs * cs + strain[1] * sn * sn + strain[2] * cs * sn
        assert cv.off_axis_stretch(theta, c) == pytest.approx(1 / along, rel=1e-12)


# Derived table of physics-validation.md section 4.1 (E1h, E2h, nu12, G12h, B 0/45/90 uN*m).
WANG_TABLE = {
    "ivory-rib-knit": (86, 130, 0.000, 83.2, 11.6, 7.5, 8.1),
    "pink-ribbon-brown": (211, 341, 0.433, 30.3, 29.3, 21.9, 14.9),
    "11oz-black-denim": (410, 2027, 0.010, 53.4, 16.0, 18.3, 24.2),
    "tango-red-jet-set": (52, 206, 0.317, 14.3, 3.6, 5.5, 5.1),
}


@pytest.mark.parametrize("name", sorted(WANG_TABLE))
def test_arcsim_conversion_matches_reference_table(real_data, name):
    raw = json.loads((real_data / "wang2011-arcsim-materials" / f"{name}.json").read_text())
    c = cv.arcsim_stretching_to_engineering(raw["stretching"][0])
    e1, e2, nu, g, b0, b45, b90 = WANG_TABLE[name]
    assert c.stretch_warp == pytest.approx(e1, rel=0.01)
    assert c.stretch_weft == pytest.approx(e2, rel=0.01)
    assert c.poisson_warp_weft == pytest.approx(nu, abs=0.002)
    assert c.shear == pytest.approx(g, rel=0.01)
    bend = [cv.arcsim_bending_to_si(row[0]) * 1e6 for row in raw["bending"]]
    assert bend == pytest.approx([b0, b45, b90], rel=0.01)
