"""What every rig shares: the cloth's force terms, static equilibrium with clamps, reactions."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from efabric.errors import SolverDivergence
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult, ForceTerm, sum_forces
from efabric.physics.forces.bending import mirror_points
from efabric.physics.forces.cloth import cloth_forces
from efabric.physics.model import ClothModel
from efabric.physics.solvers.static import StaticSolver, solve_static


def specimen_forces(model: ClothModel, clamped_edges: np.ndarray | None = None,
                    x_clamp: np.ndarray | None = None) -> list[ForceTerm]:
    """Membrane and bending of a specimen for static equilibrium (cloth_forces with the static
    solver's exact Jacobians); clamped_edges are held in their plane in x_clamp."""
    clamp = None
    if clamped_edges is not None and len(clamped_edges):
        clamp = {"clamped_edges": clamped_edges, "clamp_points": mirror_points(model, clamped_edges, x_clamp)}
    return cloth_forces(model, StaticSolver.jacobian, gravity=None, damping=0.0, clamp=clamp)


def fixed_constraints(n: int, vertices: np.ndarray, axes: tuple[int, ...] = (0, 1, 2)) -> VertexConstraints:
    """Constraints holding the given coordinate axes of `vertices` (all three: a clamp)."""
    c = VertexConstraints.free(n)
    if len(axes) == 3:
        c.fix(np.asarray(vertices))
        return c
    normals = np.zeros((len(vertices), 3))
    for axis in axes:
        normals[:] = 0.0
        normals[:, axis] = 1.0
        c.slide(np.asarray(vertices), normals)
    return c


class SectionHold:
    """Holds a narrow strip's sections against twisting (ForceTerm): a zero-length spring in x and z
    between the two side vertices of each section, as the chucks and the platform of the bending
    instruments do; its force is a penalty, `stiffness` N/m per pair (docs/lab.md, "Strip width")."""

    def __init__(self, pairs: np.ndarray, stiffness: float, n_vertices: int):
        self.pairs = np.asarray(pairs, dtype=np.int64)
        self.stiffness = stiffness
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        rows, cols, vals = [], [], []
        for axis in (0, 2):
            ia, ib = 3 * a + axis, 3 * b + axis
            rows += [ia, ia, ib, ib]
            cols += [ia, ib, ia, ib]
            k = np.full(len(a), stiffness)
            vals += [-k, k, k, -k]
        self.dfdx = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                  shape=(3 * n_vertices, 3 * n_vertices))

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        gap = (x[a] - x[b]) * np.array([1.0, 0.0, 1.0])
        forces = np.zeros_like(x)
        np.add.at(forces, a, -self.stiffness * gap)
        np.add.at(forces, b, self.stiffness * gap)
        return ForceResult(forces, self.dfdx if jacobian else None, None,
                           0.5 * self.stiffness * float(np.sum(gap * gap)))


def section_hold(model: ClothModel, p2: np.ndarray) -> SectionHold:
    """SectionHold of a narrow strip p2 (x along, y across, a structured grid from y = 0 to its width),
    10^4 times stiffer than twisting one cell by the pair's height difference."""
    width = float(p2[:, 1].max())
    low = np.flatnonzero(p2[:, 1] < 1e-9 * width)
    high = np.flatnonzero(p2[:, 1] > width * (1 - 1e-9))
    low, high = low[np.argsort(p2[low, 0])], high[np.argsort(p2[high, 0])]
    cell = float(np.diff(p2[low, 0]).max())
    rigidity = max(max(m.bending_warp, m.bending_weft, m.bending_bias) for m in model.materials)
    return SectionHold(np.column_stack([low, high]), 1e4 * rigidity / (width * cell), model.n_vertices)


def section_clamp(n: int, sections: list[np.ndarray], p2: np.ndarray, free_axis: np.ndarray | None = None
                  ) -> VertexConstraints:
    """A clamp of a narrow strip's end sections (each an array of vertices) that holds each section's
    middle vertex and lets the others move along their free axis (unit, normal to y; (n, 3) per
    vertex, default z) so that the section may curve anticlastically: a full clamp would stiffen
    the strip over a whole cell rather than over its width."""
    c = VertexConstraints.free(n)
    axis = np.tile([0.0, 0.0, 1.0], (n, 1)) if free_axis is None else np.asarray(free_axis, dtype=float)
    for vertices in sections:
        vertices = np.asarray(vertices)
        ys = p2[vertices, 1]
        middle = vertices[np.argmin(np.abs(ys - 0.5 * (ys.min() + ys.max())))]
        others = vertices[vertices != middle]
        across = np.tile([0.0, 1.0, 0.0], (len(others), 1))
        c.fix(np.array([middle]))
        c.slide(others, across)
        c.slide(others, np.cross(axis[others], across))
    return c


def equilibrium(model: ClothModel, terms: list[ForceTerm], x0: np.ndarray, constraints: VertexConstraints,
                loads: list[ForceTerm] = (), load_steps: int = 1, what: str = "rig", max_iter: int = 300,
                force_scale: float = 0.0) -> np.ndarray:
    """Static equilibrium positions from x0 (constrained coordinates keep x0's values).

    `loads` are ramped over `load_steps`; converged at max|f| <= 1e-8 force_scale (N, e.g. the
    specimen's weight) or the solver's own relative test. Raises SolverDivergence naming the rig.
    """
    try:
        result = solve_static(model, terms, x0, loads=loads, constraints=constraints, load_steps=load_steps,
                              max_iter=max_iter, atol=max(1e-12, 1e-8 * force_scale))
    except SolverDivergence as err:
        raise SolverDivergence(f"{what}: {err.problem}") from err
    if not result.converged:
        raise SolverDivergence(f"{what}: static solve did not converge (residual {result.residual:.3g} N)")
    return result.x


def reaction(terms: list[ForceTerm], x: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Force (3,) N the supports exert on `vertices`: minus the sum of the given forces on them."""
    f = sum_forces(terms, x, np.zeros_like(x), 0.0).forces
    return -f[np.asarray(vertices)].sum(axis=0)


def lift(rest_2d: np.ndarray) -> np.ndarray:
    """Flat 3D positions (n, 3) of 2D rest coordinates in the z = 0 plane."""
    return np.column_stack([rest_2d, np.zeros(len(rest_2d))])


def boundary_edges_on(model: ClothModel, vertices: np.ndarray) -> np.ndarray:
    """Boundary edges (k, 2) of the model with both ends in `vertices`."""
    on = np.zeros(model.n_vertices, dtype=bool)
    on[np.asarray(vertices)] = True
    e = model.edges[model.edge_triangles[:, 1] < 0]
    return e[on[e[:, 0]] & on[e[:, 1]]]


def figure_axes(figsize: tuple[float, float]):
    """A headless matplotlib figure and axes for a rig plot (save it with figures.save_figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=figsize, layout="constrained")
