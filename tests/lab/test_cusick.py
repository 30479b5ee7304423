"""Cusick drape: shadow area and node counting invariants; robustness and trend (slow)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.stats import spearmanr
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.cusick import (
    MESH_SIZE,
    _Drape,
    count_nodes,
    cusick_test,
    pedestal_mesh,
    shadow_area,
    smooth_perturbation,
)
from efabric.lab.library import library
from efabric.lab.rig import fixed_constraints, lift
from efabric.lab.specimens import annulus_mesh
from efabric.patterns.pieces import polygon_area
from efabric.physics.collision.checks import count_inside, count_intersecting_triangle_pairs
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.model import State, build_cloth_model
from efabric.physics.simulation import Simulation, simulate
from efabric.physics.solvers import BackwardEuler, Control


def _circle_polygon(p2: np.ndarray, radius: float) -> np.ndarray:
    on = np.flatnonzero(np.abs(np.hypot(*p2.T) - radius) < 1e-9 * radius)
    return p2[on[np.argsort(np.arctan2(p2[on, 1], p2[on, 0]))]]


def test_shadow_of_the_flat_specimen_is_its_area():
    p2, tris = annulus_mesh(0.15, 0.09, 0.02)
    outer, inner = polygon_area(_circle_polygon(p2, 0.15)), polygon_area(_circle_polygon(p2, 0.09))
    assert shadow_area(lift(p2), tris, 0.16, pixel=2.5e-4) == pytest.approx(outer - inner, rel=3e-3)
    assert shadow_area(lift(p2), tris, 0.16, pixel=2.5e-4, disc_radius=0.09) == pytest.approx(outer, rel=2e-3)
    # Hanging straight down at the disc edge, the ring casts no shadow beyond the disc.
    r = np.hypot(*p2.T)
    x = lift(p2)
    x[:, :2] *= (0.09 / r)[:, None]
    x[:, 2] = -(r - 0.09)
    assert shadow_area(x, tris, 0.16, pixel=2.5e-4) < 0.02 * np.pi * 0.09**2
    disc = shadow_area(x, tris, 0.16, pixel=2.5e-4, disc_radius=0.09)
    assert disc == pytest.approx(np.pi * 0.09**2, rel=0.01)


@pytest.mark.parametrize("n", [4, 7, 11])
def test_count_nodes_of_a_lobed_rim(n):
    phi = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    r = 0.12 + 0.01 * np.cos(n * phi + 0.3) + 0.001 * np.cos(3 * n * phi)
    x = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(phi)])
    assert count_nodes(x, np.arange(len(phi)))[0] == n


def test_smooth_perturbation_is_the_same_field_on_every_mesh():
    coarse, fine = annulus_mesh(0.15, 0.09, 0.03)[0], annulus_mesh(0.15, 0.09, 0.01, edge_size=0.002)[0]
    both = np.concatenate([coarse, fine])
    z = smooth_perturbation(both, 0.09, 0.15, 1e-3, seed=4)
    zc = smooth_perturbation(coarse, 0.09, 0.15, 1e-3, seed=4)
    assert np.array_equal(z[: len(coarse)], zc)  # a function of position only, not of the vertex set
    r = np.hypot(*both.T)
    assert np.all(z[r <= 0.09] == 0) and np.abs(z).max() <= 1e-3 + 1e-15
    assert np.abs(z[r > 0.15 - 1e-9]).max() > 0.9e-3  # the rim reaches the amplitude
    assert not np.allclose(z, smooth_perturbation(both, 0.09, 0.15, 1e-3, seed=5))


@pytest.mark.parametrize("n", [5, 8])
def test_mode_start_has_n_lobes(n):
    p2 = annulus_mesh(0.15, 0.09, 0.01)[0]
    rim = np.flatnonzero(np.hypot(*p2.T) > 0.15 - 1e-9)
    z = smooth_perturbation(p2, 0.09, 0.15, 1e-3, seed=1, mode=n)
    x = lift(p2)
    x[:, :2] *= (1 + 10 * z / 0.15)[:, None]  # the heights as a radial wave of the rim
    assert count_nodes(x, rim)[0] == n


def test_annulus_mesh_grades_from_the_clamp_edge():
    p2, tris = annulus_mesh(0.15, 0.09, 0.015, edge_size=0.003)
    r = np.hypot(*p2.T)
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    length = np.linalg.norm(p2[e[:, 0]] - p2[e[:, 1]], axis=1)
    on_edge = (np.abs(r[e[:, 0]] - 0.09) < 1e-9) & (np.abs(r[e[:, 1]] - 0.09) < 1e-9)
    chord = 2 * 0.09 * np.sin(np.pi / np.ceil(2 * np.pi * 0.09 / 0.003))  # vertices every 3 mm
    assert np.allclose(length[on_edge], chord, rtol=1e-9)
    outside = (r[e[:, 0]] > 0.125) & (r[e[:, 1]] > 0.125)
    assert 0.5 * 0.015 < np.median(length[outside]) < 1.2 * 0.015
    area = sum(polygon_area(p2[t]) for t in tris)
    assert area == pytest.approx(np.pi * (0.15**2 - 0.09**2), rel=5e-3)
    assert r.min() == pytest.approx(0.09, rel=1e-9)  # the disc itself is not meshed


@pytest.mark.slow
def test_drape_coefficient_robust_to_the_perturbation():
    # Five seeds: the smooth starts settle into 7 or 8 folds, the fold search into the
    # lowest-energy drape of its n-fold starts.
    m = library()["feng-l207"].material()
    results = [cusick_test(m, h=0.02, seed=s) for s in range(5)]
    dcs = [r.drape_coefficient for r in results]
    assert max(dcs) - min(dcs) <= 3.0
    assert 15 < np.mean(dcs) < 95
    for r in results:
        kept = [s for s in r.starts if s.polished]
        assert r.polished and r.energy_J == min(s.energy_J for s in kept)
        assert r.drape_coefficient == next(s.drape_coefficient for s in kept if s.energy_J == r.energy_J)


@pytest.mark.slow
def test_drape_coefficient_stable_under_mesh_refinement():
    # The fold search keeps 6 folds for this fabric on every mesh tried, so the 6-fold start alone
    # (a fraction of the search's cost) checks the mechanics' convergence at the rig's default h.
    m = library()["feng-l207"].material()
    coarse, fine = (cusick_test(m, h=h, mode=6) for h in (MESH_SIZE, MESH_SIZE / 2))
    assert coarse.nodes == fine.nodes == 6
    assert abs(fine.drape_coefficient - coarse.drape_coefficient) <= 2.0
    assert coarse.polished and fine.polished


@pytest.mark.slow
def test_drape_coefficient_grows_with_bending_length():
    fabrics = [f for f in library().values() if f.category == "feng2022"]
    fabrics.sort(key=lambda f: f.bending_length())
    pick = [fabrics[i] for i in np.linspace(0, len(fabrics) - 1, 6).round().astype(int)]
    c = [np.sqrt(f.bending_length("warp") * f.bending_length("weft")) for f in pick]
    # One start per fabric (a quarter of the fold search's time): the search moves a DC by a few
    # points, not the ranking (the full rig over 24 Feng fabrics: 0.928, bench/bench_lab_cusick.py).
    dc = [cusick_test(f.material(), h=0.02, max_starts=1).drape_coefficient for f in pick]
    assert spearmanr(c, dc).statistic >= 0.9
    assert all(15 < d < 95 for d in dc)


def test_cusick_cli_json(tmp_path):
    png = tmp_path / "top.png"
    args = ["lab", "cusick", "-m", "wang-royal-target", "--mesh-size", "0.03", "--max-starts", "1", "--json",
            "--plot", str(png)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert {"drape_coefficient", "nodes", "specimen_diameter_m", "disc_diameter_m", "inside_pedestal",
            "crossing_pairs"} <= out.keys()
    assert 0 < out["drape_coefficient"] <= 100 and out["disc_diameter_m"] == 0.18
    assert png.stat().st_size > 1000


def test_pedestal_is_a_closed_outward_cylinder():
    v, f = pedestal_mesh(0.09, -1e-3, height=0.2, segments=64)
    a, b, c = (v[f[:, k]] for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0  # > 0 only for outward faces
    polygon = 0.5 * 64 * 0.09**2 * np.sin(2 * np.pi / 64)
    assert volume == pytest.approx(polygon * 0.2, rel=1e-9)
    pts = np.array([[0.0, 0.0, -0.1], [0.085, 0.0, -0.15], [0.095, 0.0, -0.1], [0.0, 0.0, 1e-4]])
    assert count_inside(pts, v, f) == 2


def test_drape_stays_out_of_the_pedestal_and_itself():
    # A limp fabric (feng-l126, c = 0.9 cm) folds under the disc edge: without collisions some of
    # its vertices end inside the pedestal, with them none, and no triangles cross.
    m = library()["feng-l126"].material()
    free = cusick_test(m, h=0.03, collisions=False, max_starts=1)
    held = cusick_test(m, h=0.03, max_starts=1)
    assert free.inside_pedestal > 0
    v, f = pedestal_mesh(0.09, -max(m.thickness, 1e-3))
    assert held.inside_pedestal == 0 == count_inside(held.positions, v, f)
    assert held.crossing_pairs == 0 == count_intersecting_triangle_pairs(held.positions, held.triangles)


def test_stiffening_continuation_ends_at_the_real_material_equilibrium():
    # The polish's last resort for stiff membranes: from the relaxed (100 N/m) shape, static
    # solves at 300, 900, 2700, 8100 N/m, after which the real fabric (10,433 N/m) polishes.
    m = library()["suiting-wool-plain"].material()
    drape = _Drape(m, 0.15, 0.09, 0.04, 0.004, 100.0, 6.0, False)
    start = lift(drape.p2)
    start[:, 2] += smooth_perturbation(drape.p2, 0.09, 0.15, 1e-3, seed=0, mode=6)
    held = fixed_constraints(len(start), drape.held)
    relaxed = simulate(Simulation(BackwardEuler(drape.relax, drape.dynamic), State(start, 0 * start),
                                  Control(held)), 1.5, 0.02).x
    stiff = drape._stiffened(relaxed)
    rung = dataclasses.replace(m, stretch_warp=8100.0, stretch_weft=8100.0)
    model = build_cloth_model(drape.p2, drape.model.triangles, rung)
    terms = [MembraneForce(model), drape.terms[1]]
    weight = STANDARD_GRAVITY * drape.model.mass.sum()
    free = drape.free
    f = sum(t.evaluate(stiff, 0 * stiff, 0.0).forces for t in terms + [drape.gravity])
    assert np.abs(f[free]).max() <= 1e-6 * weight  # an equilibrium of the last rung
    final = drape._polish(stiff, held, drape.terms)
    assert np.abs(final - stiff).max() < 2e-3  # the real fabric is a small step further
    assert np.abs(final - relaxed).max() > 1e-4  # and not where the soft fabric was
