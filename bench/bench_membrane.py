"""Speed of the strain-rosette membrane and the static solver: prints figures, asserts nothing.

Membrane: forces, forces + exact Jacobian, forces + PSD Jacobian on square sheets (sheet-bench
material, randomly perturbed). Static: a sheet clamped on its border sagging under gravity.
"""

from __future__ import annotations

import time

import numpy as np

from efabric.lab.library import resolve_material
from efabric.physics.forces.loads import Gravity
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers.static import solve_static


def _sheet(n: int):
    verts, tris = rectangle_mesh(1.0, 1.0, n - 1, n - 1)
    model = build_cloth_model(verts, tris, resolve_material("sheet-bench"))
    x = np.column_stack([verts, np.zeros(len(verts))])
    return model, x


def _time(fn, repeat: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def main() -> None:
    for n in (25, 100):
        model, x = _sheet(n)
        x = x + np.random.default_rng(0).normal(scale=1e-3, size=x.shape)
        v = np.zeros_like(x)
        exact, psd = MembraneForce(model), MembraneForce(model, projected=True)
        f = _time(lambda: exact.evaluate(x, v, 0.0), 20)  # noqa: B023
        j = _time(lambda: exact.evaluate(x, v, 0.0, jacobian=True), 5)  # noqa: B023
        p = _time(lambda: psd.evaluate(x, v, 0.0, jacobian=True), 5)  # noqa: B023
        print(f"membrane {n * n:6d} vertices {model.n_triangles:6d} triangles: forces {1e3 * f:7.2f} ms, "
              f"+ Jacobian {1e3 * j:7.2f} ms, + PSD Jacobian {1e3 * p:7.2f} ms")
    for n in (11, 31):
        model, x = _sheet(n)
        border = np.zeros(model.n_vertices, dtype=bool)
        border[model.edges[model.edge_triangles[:, 1] < 0].ravel()] = True
        t0 = time.perf_counter()
        res = solve_static(model, [MembraneForce(model)], x, loads=[Gravity(model)], constraints=border,
                           load_steps=2, max_iter=100)
        wall = time.perf_counter() - t0
        print(f"static sag {n * n:5d} vertices: converged {res.converged}, {res.iterations} Newton "
              f"iterations, {wall:.2f} s, centre sag {-res.x[:, 2].min() * 1e3:.2f} mm")


if __name__ == "__main__":
    main()
