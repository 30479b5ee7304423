"""Cusick drape test (BS 5058 / ISO 9073-9): a 30 cm disc of fabric on an 18 cm support disc;
drape coefficient and nodes. The protocol (clamped ring, soft relaxation, static polish with
pedestal and self contact, fallbacks) is in docs/lab.md, "Cusick rig"."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.signal import find_peaks

from efabric.errors import SolverDivergence
from efabric.lab.conversions import STANDARD_GRAVITY
from efabric.lab.figures import save_figure
from efabric.lab.rig import boundary_edges_on, equilibrium, figure_axes, fixed_constraints, lift
from efabric.lab.specimens import annulus_mesh
from efabric.physics.collision.body import CONTACT_BAND, BodyCollider
from efabric.physics.collision.checks import count_inside, count_intersecting_triangle_pairs
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.bending import mirror_points
from efabric.physics.forces.cloth import cloth_forces
from efabric.physics.forces.loads import Gravity
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.material import Material
from efabric.physics.model import State, build_cloth_model
from efabric.physics.simulation import Simulation, simulate
from efabric.physics.solvers import BackwardEuler, Control, StaticSolver

DISC_DIAMETER = 0.18  # m
SPECIMEN_DIAMETERS = (0.24, 0.30, 0.36)  # m, Cusick's three sizes; 30 cm is the standard
PEDESTAL_HEIGHT = 0.30  # m, below the disc: longer than any hanging fold
MIN_CONTACT_THICKNESS = 1e-3  # m, the collision distance for fabrics thinner than this
POLISH_ROUNDS = 4  # static solves of the pedestal's active set
MESH_SIZE = 0.01  # m, the default h: DC within 0.2 points of h/2 (docs/lab.md)
EDGE_RATIO = 0.1  # mesh size at the clamped disc edge / h: resolves the edge's boundary layer
SETTLE_TIME = 0.5  # s of dynamics with the real material where the static polish stalls
STIFFEN_RATIO = 3.0  # stretch stiffness of one static solve over the last one's, where both of those stall


def pedestal_mesh(radius: float, top: float, height: float = PEDESTAL_HEIGHT, segments: int = 128
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder (vertices (2s+2, 3), outward triangles) of the radius, from z = top down by height.

    The polygon's vertices lie on the circle, so its sides are at most r (1 - cos(pi/s)) inside it.
    """
    t = 2 * np.pi * np.arange(segments) / segments
    ring = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
    v = np.concatenate([np.column_stack([ring, np.full(segments, top)]),
                        np.column_stack([ring, np.full(segments, top - height)]),
                        [[0.0, 0.0, top], [0.0, 0.0, top - height]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    ct, cb = 2 * segments, 2 * segments + 1
    faces = np.concatenate([
        np.column_stack([np.full(segments, ct), i, j]),  # top, normal +z
        np.column_stack([np.full(segments, cb), segments + j, segments + i]),  # bottom, normal -z
        np.column_stack([i, segments + i, segments + j]),  # side, outward
        np.column_stack([i, segments + j, j]),
    ])
    return v, faces


@njit(cache=True)
def _raster(xy, tris, x0, y0, pixel, n):
    """Mark the pixels (n x n from (x0, y0), size `pixel`) whose centres lie in any triangle."""
    grid = np.zeros((n, n), dtype=np.bool_)
    for t in range(tris.shape[0]):
        ax, ay = xy[tris[t, 0]]
        bx, by = xy[tris[t, 1]]
        cx, cy = xy[tris[t, 2]]
        det = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay)
        if abs(det) < 1e-300:
            continue
        i0 = max(int((min(ax, bx, cx) - x0) / pixel), 0)
        i1 = min(int((max(ax, bx, cx) - x0) / pixel) + 1, n - 1)
        j0 = max(int((min(ay, by, cy) - y0) / pixel), 0)
        j1 = min(int((max(ay, by, cy) - y0) / pixel) + 1, n - 1)
        for i in range(i0, i1 + 1):
            px = x0 + (i + 0.5) * pixel
            for j in range(j0, j1 + 1):
                py = y0 + (j + 0.5) * pixel
                l1 = ((bx - px) * (cy - py) - (cx - px) * (by - py)) / det
                l2 = ((cx - px) * (ay - py) - (ax - px) * (cy - py)) / det
                if l1 >= 0 and l2 >= 0 and l1 + l2 <= 1:
                    grid[i, j] = True
    return grid


def shadow_area(x: np.ndarray, triangles: np.ndarray, extent: float, pixel: float = 5e-4,
                disc_radius: float = 0.0) -> float:
    """Area (m^2) of the union of the triangles projected on the xy plane and the centred disc of
    disc_radius (the clamped part of a ring specimen), within |x|,|y| <= extent."""
    n = int(np.ceil(2 * extent / pixel))
    xy, tris = np.ascontiguousarray(x[:, :2]), np.ascontiguousarray(triangles)
    grid = _raster(xy, tris, -extent, -extent, pixel, n)
    centre = -extent + (np.arange(n) + 0.5) * pixel
    grid |= np.hypot(centre[:, None], centre[None, :]) <= disc_radius
    return float(grid.sum()) * pixel * pixel


def count_nodes(x: np.ndarray, rim: np.ndarray, min_prominence: float = 2e-3) -> tuple[int, np.ndarray]:
    """Lobes of the projected rim: peaks of r(phi) on 720 angles (periodic), and the r(phi) samples."""
    p = x[rim, :2]
    phi = np.arctan2(p[:, 1], p[:, 0])
    r = np.hypot(p[:, 0], p[:, 1])
    order = np.argsort(phi)
    grid = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    rr = np.interp(grid, phi[order], r[order], period=2 * np.pi)
    prominence = max(min_prominence, 0.1 * float(np.ptp(rr)))
    tiled = np.concatenate([rr, rr, rr])
    peaks, _ = find_peaks(tiled, prominence=prominence)
    inside = (peaks >= len(rr)) & (peaks < 2 * len(rr))
    return int(np.count_nonzero(inside)), rr


@dataclass
class CusickResult:
    """Cusick figures and the final shape."""

    drape_coefficient: float
    nodes: int
    specimen_diameter_m: float
    disc_diameter_m: float
    static_converged: bool
    vertices: int
    inside_pedestal: int  # vertices of the final shape inside the pedestal
    crossing_pairs: int  # pairs of triangles of the final shape that cross each other
    polished: bool  # the static polish was kept (else the relaxed state is measured)
    energy_J: float  # gravity + membrane + bending of the drape measured
    starts: list = field(repr=False)  # DrapeStart of every start of the fold search
    positions: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    rim_radius: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"drape_coefficient": self.drape_coefficient, "nodes": self.nodes,
                "specimen_diameter_m": self.specimen_diameter_m, "disc_diameter_m": self.disc_diameter_m,
                "static_converged": self.static_converged, "vertices": self.vertices,
                "inside_pedestal": self.inside_pedestal, "crossing_pairs": self.crossing_pairs,
                "polished": self.polished, "energy_J": self.energy_J,
                "starts": [s.figures() for s in self.starts]}

    def plot(self, path: str) -> None:
        """Top view: the shadow, the support disc and the flat specimen outline."""
        from matplotlib.collections import PolyCollection

        fig, ax = figure_axes((5, 5))
        polys = self.positions[self.triangles][:, :, :2] * 100
        ax.add_collection(PolyCollection(polys, facecolors="0.35", edgecolors="none"))
        t = np.linspace(0, 2 * np.pi, 200)
        ax.fill(50 * self.disc_diameter_m * np.cos(t), 50 * self.disc_diameter_m * np.sin(t), color="0.35")
        for d, style in ((self.disc_diameter_m, "w-"), (self.specimen_diameter_m, "k--")):
            ax.plot(50 * d * np.cos(t), 50 * d * np.sin(t), style, lw=1)
        lim = 55 * self.specimen_diameter_m
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_title(f"Cusick drape: DC = {self.drape_coefficient:.1f} %, {self.nodes} nodes")
        save_figure(fig, path)


def _polish_on_pedestal(polish, body: BodyCollider, x: np.ndarray, free: np.ndarray, held: np.ndarray,
                        thickness: float, forces: list) -> np.ndarray:
    """Static polish with the pedestal as an active set: vertices within the contact band slide on
    its surface (held along its normal, pushed out to the thickness); repeated while the polish
    brings new vertices into the band (at most POLISH_ROUNDS solves)."""
    touch = np.zeros(len(x), dtype=bool)
    normals = np.zeros((len(x), 3))
    for round_ in range(POLISH_ROUNDS):
        dist, normal = body.signed_distance(x, radius=2.0 * thickness)
        new = free & ~touch & (dist < CONTACT_BAND * thickness)
        if round_ > 0 and not new.any():
            return x
        x = x.copy()
        x[new] += np.maximum(thickness - dist[new], 0.0)[:, None] * normal[new]
        touch |= new
        normals[new] = normal[new]
        constraints = fixed_constraints(len(x), held)
        constraints.slide(np.flatnonzero(touch), normals[touch])
        x = polish(x, constraints, forces)
    return x


def smooth_perturbation(p2: np.ndarray, inner_radius: float, radius: float, amplitude: float,
                        seed: int = 0, mode: int | None = None) -> np.ndarray:
    """Heights (n,) m of a mesh-independent field A s(r) w(phi), s = (r - r_d)/(R - r_d) outside the disc.

    mode = n: w = cos(n (phi - phi0)), the n-fold start, phi0 seeded; else w = a sum of angular
    Fourier modes n = 2..12 with seeded normal amplitudes and uniform phases, max|w| = 1.
    """
    phi = np.arctan2(p2[:, 1], p2[:, 0])
    ramp = np.clip((np.hypot(p2[:, 0], p2[:, 1]) - inner_radius) / (radius - inner_radius), 0.0, None)
    rng = np.random.default_rng(seed)
    if mode is not None:
        return amplitude * ramp * np.cos(mode * (phi - rng.uniform(0.0, 2 * np.pi)))
    n = np.arange(2, 13)
    a, phase = rng.standard_normal(len(n)), rng.uniform(0.0, 2 * np.pi, len(n))

    def wave(t: np.ndarray) -> np.ndarray:
        return np.cos(np.outer(t, n) + phase) @ a

    peak = np.abs(wave(np.linspace(0.0, 2 * np.pi, 720, endpoint=False))).max()
    return amplitude * ramp * wave(phi) / peak


@dataclass
class DrapeStart:
    """One start of the fold search: its perturbation ("seed 3" or "mode 7") and the drape it gave."""

    start: str
    drape_coefficient: float
    nodes: int
    energy_J: float  # gravity + membrane + bending of the final shape (flat specimen: 0)
    static_converged: bool
    polished: bool
    inside_pedestal: int
    crossing_pairs: int
    positions: np.ndarray = field(repr=False)

    def figures(self) -> dict:
        return {"start": self.start, "drape_coefficient": self.drape_coefficient, "nodes": self.nodes,
                "energy_J": self.energy_J, "static_converged": self.static_converged,
                "polished": self.polished}


class _Drape:
    """The specimen, its soft and real models and collision set: drapes one initial shape at a time."""

    def __init__(self, material: Material, R: float, rd: float, h: float, edge_size: float | None,
                 relax_stretch: float, damping: float, collisions: bool):
        self.R, self.rd, self.material, self.collisions = R, rd, material, collisions
        self.p2, tris = annulus_mesh(R, rd, h, edge_size)
        r = np.hypot(self.p2[:, 0], self.p2[:, 1])
        self.held = np.flatnonzero(r <= rd * (1 + 1e-9))
        self.rim = np.flatnonzero(r >= R * (1 - 1e-9))
        self.free = r > rd * (1 + 1e-9)
        soft = dataclasses.replace(material, stretch_warp=min(material.stretch_warp, relax_stretch),
                                   stretch_weft=min(material.stretch_weft, relax_stretch))
        self.relax = build_cloth_model(self.p2, tris, soft)
        self.model = build_cloth_model(self.p2, tris, material)
        self.relax_stretch = relax_stretch
        # the clamp holds the mid-edge normals of the inner circle horizontal (BendingForce)
        edges = boundary_edges_on(self.model, self.held)
        self.clamp = {"clamped_edges": edges, "clamp_points": mirror_points(self.model, edges, lift(self.p2))}
        self.gravity = Gravity(self.relax, (0.0, 0.0, -STANDARD_GRAVITY))
        membrane, bending, damped = cloth_forces(self.relax, BackwardEuler.jacobian, gravity=None,
                                                 damping=damping, clamp=self.clamp)
        self.dynamic = [membrane, bending, self.gravity, damped]
        self.settling = [*cloth_forces(self.model, BackwardEuler.jacobian, gravity=None,
                                       clamp=self.clamp)[:2], *self.dynamic[2:]]
        self.terms = cloth_forces(self.model, StaticSolver.jacobian, gravity=None, clamp=self.clamp)[:2]
        self.thickness = max(material.thickness, MIN_CONTACT_THICKNESS)
        self.pedestal = pedestal_mesh(rd, -self.thickness)

    def _polish(self, start: np.ndarray, constraints: VertexConstraints, forces: list) -> np.ndarray:
        weight = STANDARD_GRAVITY * self.model.mass.sum()
        return equilibrium(self.model, forces, start, constraints, loads=[self.gravity], force_scale=weight,
                           what="Cusick drape", max_iter=150)

    def _stiffened(self, start: np.ndarray) -> np.ndarray:
        """Static equilibria with the stretch cap raised by STIFFEN_RATIO per solve from the relaxed
        shape up to below the real stiffness (a continuation where one jump stalls Newton); the last
        converged shape."""
        x, cap = start, self.relax_stretch
        held = fixed_constraints(len(x), self.held)
        while (cap := cap * STIFFEN_RATIO) < max(self.material.stretch_warp, self.material.stretch_weft):
            rung = dataclasses.replace(self.material, stretch_warp=min(self.material.stretch_warp, cap),
                                       stretch_weft=min(self.material.stretch_weft, cap))
            model = build_cloth_model(self.p2, self.model.triangles, rung)
            try:
                x = self._polish(x, held, [MembraneForce(model), self.terms[1]])
            except SolverDivergence:
                break
        return x

    def faults(self, pos: np.ndarray) -> tuple[int, int]:
        """Vertices inside the pedestal and crossing triangle pairs of a shape."""
        return count_inside(pos, *self.pedestal), count_intersecting_triangle_pairs(pos, self.model.triangles)

    def run(self, start: str, heights: np.ndarray, relax_time: float, dt: float) -> DrapeStart:
        """Relax from the flat specimen lifted by `heights`, polish statically, measure."""
        n = self.model.n_vertices
        x0 = lift(self.p2)
        x0[:, 2] += heights * self.free
        cons = VertexConstraints.free(n)
        cons.fix(self.held)
        dynamic, collision = list(self.dynamic), None
        if self.collisions:
            fixed = np.zeros(n, dtype=bool)
            fixed[self.held] = True
            body = BodyCollider(*self.pedestal, thickness=self.thickness, friction=self.material.friction,
                                fixed=fixed, gravity=(0.0, 0.0, -STANDARD_GRAVITY))
            layers = SelfCollider(self.relax, thickness=self.thickness)
            layers.ignore(self.held)
            dynamic.append(layers)
            collision = CollisionSet([layers, body])  # the body collider runs last
        control = Control(cons)
        try:
            state = simulate(Simulation(BackwardEuler(self.relax, dynamic, max_newton=20),
                                        State(x0, np.zeros_like(x0)), control, collision), relax_time, dt)
        except SolverDivergence:  # a fold snapping through at the fine edge: once more in quarter steps
            dt *= 0.25
            state = simulate(Simulation(BackwardEuler(self.relax, dynamic, max_newton=20),
                                        State(x0, np.zeros_like(x0)), control, collision), relax_time, dt)
        x, converged, relaxed_x = state.x, False, state.x
        if self.collisions:
            layers.begin_step(state.x, state.v, dt, VertexConstraints.free(n))
            try:
                x = _polish_on_pedestal(self._polish, body, state.x, self.free, self.held, self.thickness,
                                        self.terms + [layers])
                converged = True
            except SolverDivergence:
                pass
        for retry in range(2):  # without contacts (the fault check decides), then after settling
            if converged:
                break
            if retry:  # Newton stalled far from equilibrium: settle with the real material first
                settle = BackwardEuler(self.model, self.settling + dynamic[len(self.dynamic):], max_newton=20)
                try:
                    state = simulate(Simulation(settle, state, control, collision), state.t + SETTLE_TIME, dt)
                except SolverDivergence:
                    break  # the relaxed state is measured
            try:
                x = self._polish(state.x, fixed_constraints(n, self.held), self.terms)
                converged = True
            except SolverDivergence:
                x = state.x
        if not converged:  # the last resort: from the relaxed shape, stiffening the fabric in steps
            try:
                stiff = self._stiffened(relaxed_x)
                if self.collisions:
                    x = _polish_on_pedestal(self._polish, body, stiff, self.free, self.held, self.thickness,
                                            self.terms + [layers])
                else:
                    x = self._polish(stiff, fixed_constraints(n, self.held), self.terms)
                converged = True
            except SolverDivergence:
                pass
        if not np.all(np.isfinite(x)):
            raise SolverDivergence("Cusick drape: non-finite positions")
        polished = converged
        inside, crossing = self.faults(x)
        if self.collisions and converged:
            relaxed = self.faults(state.x)
            if inside > relaxed[0] or crossing > relaxed[1]:
                x, polished, (inside, crossing) = state.x, False, relaxed
        zero = np.zeros_like(x)
        energy = sum(t.evaluate(x, zero, 0.0).energy for t in self.terms + [self.gravity])
        a_s = shadow_area(x, self.model.triangles, self.R * 1.02, disc_radius=self.rd)
        a_d, a_big = np.pi * self.rd**2, np.pi * self.R**2
        nodes, _ = count_nodes(x, self.rim)
        return DrapeStart(start, float(100.0 * (a_s - a_d) / (a_big - a_d)), nodes, float(energy), converged,
                          polished, inside, crossing, x)


def _fold_search(drape: _Drape, seed: int, amplitude: float, relax_time: float, dt: float,
                 max_starts: int) -> list[DrapeStart]:
    """Starts from the seeded smooth field, then from n-fold modes next to the lowest-energy drape's
    fold count (phases from the seed), then two counts away from it, until none of those is left
    untried or max_starts drapes are made (the energy need not fall steadily with the count: a
    9-fold drape can cost less than an 8-fold one and more than a 6-fold one)."""
    rng = np.random.default_rng(seed)
    starts = [drape.run(f"seed {seed}", smooth_perturbation(drape.p2, drape.rd, drape.R, amplitude, seed),
                        relax_time, dt)]
    tried = {starts[0].nodes}
    while len(starts) < max_starts:
        best = _lowest(starts)
        todo = [n for d in (1, 2) for n in (best.nodes - d, best.nodes + d) if n >= 3 and n not in tried]
        if not todo:
            break
        n = todo[0]
        tried.add(n)
        heights = smooth_perturbation(drape.p2, drape.rd, drape.R, amplitude, int(rng.integers(2**31)), n)
        starts.append(drape.run(f"mode {n}", heights, relax_time, dt))
        tried.add(starts[-1].nodes)
    return starts


def _lowest(starts: list[DrapeStart]) -> DrapeStart:
    """The drape of lowest energy among the polished ones (all, where none was)."""
    polished = [s for s in starts if s.polished] or starts
    return min(polished, key=lambda s: s.energy_J)


def cusick_test(material: Material, *, specimen_diameter: float = 0.30, disc_diameter: float = DISC_DIAMETER,
                h: float | None = None, seed: int = 0, mode: int | None = None, perturbation: float = 1e-3,
                relax_time: float = 1.5, dt: float = 0.02, damping: float = 6.0, relax_stretch: float = 100.0,
                collisions: bool = True, edge_size: float | None = None, max_starts: int = 4) -> CusickResult:
    """Drape a disc specimen (mesh size h, m, default MESH_SIZE; edge_size at the disc edge, default
    h/10) on the support disc and measure DC and nodes.

    mode = n: one start from the n-fold mode; else the fold search (max_starts = 1: the seeded
    smooth start only). collisions=False drapes without the pedestal and self-collision.
    """
    R, rd = 0.5 * specimen_diameter, 0.5 * disc_diameter
    h = MESH_SIZE if h is None else h
    edge_size = EDGE_RATIO * h if edge_size is None else edge_size
    drape = _Drape(material, R, rd, h, edge_size, relax_stretch, damping, collisions)
    if mode is not None:
        heights = smooth_perturbation(drape.p2, rd, R, perturbation, seed, mode)
        starts = [drape.run(f"mode {mode}", heights, relax_time, dt)]
    else:
        starts = _fold_search(drape, seed, perturbation, relax_time, dt, max_starts)
    best = _lowest(starts)
    _, rr = count_nodes(best.positions, drape.rim)
    return CusickResult(best.drape_coefficient, best.nodes, specimen_diameter, disc_diameter,
                        best.static_converged, drape.model.n_vertices, best.inside_pedestal,
                        best.crossing_pairs, best.polished, best.energy_J, starts, best.positions,
                        drape.model.triangles, rr)
