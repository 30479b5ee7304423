"""KES-FB1 shear rig against simple shear of the membrane under the clamp tension."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab import conversions as cv
from efabric.lab.library import resolve_fabric
from efabric.lab.shear import TENSION, shear_test
from efabric.physics.forces.hysteresis import STICK_STRAIN, ShearFrictionForce, jenkins_law
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model


@pytest.mark.parametrize("name", ["suiting-wool-plain", "wang-royal-target", "shirting-cotton-poplin"])
def test_shear_stiffness_of_wovens(name):
    m = resolve_fabric(name).material(shear_friction=0.0)
    r = shear_test(m, steps=10)
    assert r.shear_modulus_N_m == pytest.approx(m.shear, rel=0.03)
    # The instrument's G includes the tension: (G12 h + T) per radian, in gf/cm/deg.
    assert r.G_kes_gf_cm_deg == pytest.approx(cv.si_shear_to_kes(m.shear + TENSION), rel=0.03)
    assert r.shear_force_N_m[0] == pytest.approx(0.0, abs=1e-9)


def test_shear_cli_json(tmp_path):
    png = tmp_path / "s.png"
    args = ["lab", "shear", "-m", "suiting-wool-plain", "--json", "--plot", str(png)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["G_kes_gf_cm_deg"] == pytest.approx(0.575, rel=0.03)  # the fabric's measured KES G
    assert len(out["shear_angle_deg"]) == len(out["shear_force_N_m"])
    assert png.stat().st_size > 1000


def jenkins_loop(gamma, force, stick):
    """The friction element's force along a strain path, by its 1-D return mapping."""
    k, slip, out = force / stick, 0.0, []
    for g in gamma:
        tau = float(np.clip(k * (g - slip), -force, force))
        slip = g - tau / k
        out.append(tau)
    return np.array(out)


def test_friction_loop_matches_the_jenkins_element():
    elastic = resolve_fabric("suiting-wool-plain").material(shear_friction=0.0)
    friction = cv.kes_hysteresis_to_shear_friction(1.2)
    m = dataclasses.replace(elastic, shear_friction=friction)
    free, r = shear_test(elastic, steps=8), shear_test(m, steps=8)
    a = r.loop_angle_deg
    assert a[0] == 0 and a.max() == 8 and a.min() == -8 and a[-1] == 8
    # the elastic response is odd: the frictionless sweep gives it at every angle of the loop
    el = np.sign(a) * np.interp(np.abs(a), free.shear_angle_deg, free.shear_force_N_m)
    ref = jenkins_loop(np.tan(np.radians(a)), friction, STICK_STRAIN)
    assert np.max(np.abs(r.loop_force_N_m - el - ref)) < 0.01 * friction
    assert r.two_hg_gf_cm == pytest.approx(1.2, rel=0.01)
    assert r.two_hg5_gf_cm == pytest.approx(1.2, rel=0.01)
    assert r.G_kes_gf_cm_deg == pytest.approx(free.G_kes_gf_cm_deg, rel=0.01)
    assert free.two_hg_gf_cm == 0.0 and len(free.loop_angle_deg) == 0


def test_growing_slip_force_gives_the_measured_2hg_and_2hg5():
    # KES widths 2HG 0.6 and 2HG5 1.4 gf/cm: F = F0 + F1 |gamma| through 2HG / 2 at 0.5 deg, 2HG5 / 2 at 5 deg
    f0, f1 = cv.kes_hysteresis_to_friction_law(0.6, 1.4)
    elastic = resolve_fabric("suiting-wool-plain").material(shear_friction=0.0)
    r = shear_test(dataclasses.replace(elastic, shear_friction=f0, shear_friction_growth=f1), steps=8)
    assert r.two_hg_gf_cm == pytest.approx(0.6, rel=0.02)
    assert r.two_hg5_gf_cm == pytest.approx(1.4, rel=0.02)
    assert r.G_kes_gf_cm_deg == pytest.approx(shear_test(elastic, steps=8).G_kes_gf_cm_deg, rel=0.05)


def test_friction_element_energy_is_its_force_potential():
    # tau = d psi / d gamma across stick and slip (a central difference straddles the kinks)
    gamma = np.linspace(-0.01, 0.01, 41)
    slip, limit = np.full_like(gamma, 2e-3), np.full_like(gamma, 0.5)
    tau, tangent, psi = jenkins_law(gamma, slip, limit)
    h = 1e-7
    dpsi = (jenkins_law(gamma + h, slip, limit)[2] - jenkins_law(gamma - h, slip, limit)[2]) / (2 * h)
    assert np.allclose(dpsi, tau, atol=1e-4)
    assert np.all(np.abs(tau) <= 0.5 + 1e-12) and set(np.unique(tangent)) == {0.0, 0.5 / STICK_STRAIN}


@pytest.mark.parametrize("limit", [0.3, 0.0])
@pytest.mark.parametrize("slip", [-0.03, 0.0, 0.02])
def test_growing_slip_force_is_continuous_with_its_potential_and_tangent(limit, slip):
    # F = F0 + F1 |gamma| with F1 = 8 N/m per unit shear: stick range [lo, hi], then |tau| = F(gamma)
    gamma = np.linspace(-0.15, 0.15, 601) + 1.3e-5
    args = (np.full_like(gamma, slip), np.full_like(gamma, limit), 8.0)
    tau, tangent, psi = jenkins_law(gamma, *args)
    h = 1e-7
    plus, minus = jenkins_law(gamma + h, *args), jenkins_law(gamma - h, *args)
    assert np.allclose((plus[2] - minus[2]) / (2 * h), tau, atol=1e-5)
    smooth = np.abs(np.diff(tangent, prepend=tangent[0])) == 0  # away from the two kinks
    assert np.allclose(((plus[0] - minus[0]) / (2 * h))[smooth], tangent[smooth], rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(tau) <= limit + 8.0 * np.abs(gamma) + 1e-12)
    sticking = np.abs(tau) < 0.999 * (limit + 8.0 * np.abs(gamma))
    k = (limit + 8.0 * np.tan(np.radians(0.5))) / STICK_STRAIN
    assert np.allclose(tau[sticking], k * (gamma - slip)[sticking])
    assert sticking.sum() >= (0 if limit == slip == 0 else 2)  # F(0) = 0 and s = 0: no stick range
    assert np.all(np.abs(np.diff(tau)) < 0.2)  # no jump where stick meets slip


@pytest.mark.parametrize("growth", [0.0, 6.0])
def test_friction_force_is_the_energy_gradient_with_its_jacobian(growth):
    m = resolve_fabric("suiting-wool-plain").material(shear_friction=0.5, shear_friction_growth=growth)
    p2, tris = rectangle_mesh(0.02, 0.01, 3, 2)
    model = build_cloth_model(p2, tris, m, warp=(0.6, 0.8))
    rng = np.random.default_rng(1)
    x = np.column_stack([p2, np.zeros(len(p2))]) + 2e-4 * rng.standard_normal((len(p2), 3))
    term = ShearFrictionForce(model, slip=2e-2 * rng.standard_normal(len(tris)))
    r = term.evaluate(x, 0 * x, 0.0, jacobian=True)
    k = r.dfdx.toarray()
    h = 1e-7
    for i in range(x.size):
        d = np.zeros(x.size)
        d[i] = h
        plus, minus = (term.evaluate(x + s * d.reshape(-1, 3), 0 * x, 0.0) for s in (1, -1))
        assert -(plus.energy - minus.energy) / (2 * h) == pytest.approx(r.forces.ravel()[i], abs=1e-9)
        assert np.allclose((plus.forces - minus.forces).ravel() / (2 * h), k[:, i], atol=1e-6)
