"""Rig helpers: the section hold of a narrow strip and its clamp."""

from __future__ import annotations

import numpy as np

from efabric.lab.library import resolve_fabric
from efabric.lab.rig import lift, section_clamp, section_hold
from efabric.lab.specimens import strip_mesh
from efabric.physics.model import build_cloth_model


def strip():
    p2, tris = strip_mesh(0.04, 0.002, 8, 2)
    return p2, build_cloth_model(p2, tris, resolve_fabric("feng-l207").material())


def test_section_hold_forces_are_its_energy_gradient_and_jacobian():
    p2, model = strip()
    hold = section_hold(model, p2)
    x = lift(p2) + np.random.default_rng(3).normal(scale=1e-4, size=(len(p2), 3))
    r = hold.evaluate(x, np.zeros_like(x), 0.0, jacobian=True)
    h = 1e-7
    for i in (0, 5, len(p2) - 1):
        for c in range(3):
            dx = np.zeros_like(x)
            dx[i, c] = h
            up, down = (hold.evaluate(x + s * dx, x, 0.0, jacobian=False) for s in (1.0, -1.0))
            assert abs(-(up.energy - down.energy) / (2 * h) - r.forces[i, c]) <= 1e-6 * np.abs(r.forces).max()
            column = (up.forces - down.forces).ravel() / (2 * h)
            assert np.allclose(r.dfdx[:, 3 * i + c].toarray().ravel(), column, atol=1e-6 * hold.stiffness)
    # a section turned about the strip's axis is pulled back; one curved symmetrically is not
    twisted = lift(p2) + np.outer(p2[:, 1] - 0.001, [0.0, 0.0, 1.0]) * p2[:, :1]
    assert hold.evaluate(twisted, x, 0.0).energy > 0
    curved = lift(p2) + np.outer((p2[:, 1] - 0.001) ** 2, [0.0, 0.0, 1.0])
    assert hold.evaluate(curved, x, 0.0).energy < 1e-20


def test_section_clamp_holds_the_middle_and_frees_the_sides_along_their_axis():
    p2, model = strip()
    root = np.flatnonzero(p2[:, 0] == 0.0)
    c = section_clamp(model.n_vertices, [root], p2)
    middle = root[np.isclose(p2[root, 1], 0.001)]
    sides = root[~np.isclose(p2[root, 1], 0.001)]
    dv = np.ones((model.n_vertices, 3))
    out = c.filter(dv)
    assert np.all(out[middle] == 0.0)
    assert np.allclose(out[sides], [[0.0, 0.0, 1.0]] * len(sides))
    assert np.all(out[p2[:, 0] > 0] == 1.0)
