"""The server step of the paper (section 3) as a Simulation: avatar collisions, self-collisions,
integration, seams that pull pieces together and merge their particles (docs/dressing.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from efabric.garment.assemble import GarmentCloth
from efabric.garment.seaming import MergeResult, SeamSprings, merge_pairs, seam_gaps
from efabric.garment.settings import DressingSettings
from efabric.io.animation import Animation, Topology
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.body_edges import BodyEdgeRepulsion
from efabric.physics.collision.body_faces import BodyFaceRepulsion
from efabric.physics.collision.checks import (
    count_intersecting_triangle_pairs,
    crossing_counts,
    intersecting_triangle_pairs,
)
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.guard import CrossingGuard, StillBody
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.collision.untangle import untangle
from efabric.physics.forces.cloth import cloth_forces
from efabric.physics.model import ClothModel, State
from efabric.physics.simulation import FrameRecorder, Observer, Simulation, simulate
from efabric.physics.solvers.implicit import BackwardEuler

MERGE_EVERY = 10
STALL = 0.95


class _Timed:
    """A force term or collision handler that adds its wall time to timings[key]."""

    def __init__(self, inner, timings: dict[str, float], key: str):
        self.inner, self.timings, self.key = inner, timings, key

    def _timed(self, call, *args):
        t0 = time.perf_counter()
        try:
            return call(*args)
        finally:
            self.timings[self.key] = self.timings.get(self.key, 0.0) + time.perf_counter() - t0

    def evaluate(self, x, v, t, jacobian=False):
        return self._timed(self.inner.evaluate, x, v, t, jacobian)

    def begin_step(self, x, v, dt, constraints):
        return self._timed(self.inner.begin_step, x, v, dt, constraints)

    def end_step(self, x_start, x_end, v_end, dt):
        return self._timed(self.inner.end_step, x_start, x_end, v_end, dt)


class DressingSimulation(Simulation):
    """One assembled garment dressed on a body under plain settings; knows nothing of scenes or
    files. Seam joining comes first (gravity off, springs on), then draping. Merges rebuild the
    model, so frames keep every original particle: an eliminated one follows its survivor.

    Events: "merge" (merged, open pairs), "seams_closed" (t), "untangle" (crossing pairs)."""

    solver_class = BackwardEuler

    def __init__(self, cloth: GarmentCloth, body_vertices: np.ndarray, body_faces: np.ndarray,
                 settings: DressingSettings):
        self.settings = settings
        self.body_vertices = np.asarray(body_vertices, dtype=float)
        self.body_faces = np.asarray(body_faces, dtype=np.int64)
        self.still_body = (StillBody(self.body_vertices, self.body_faces)
                           if settings.collision.crossing_guard else None)
        self.guard_stats: dict[str, int] = {}
        self.original_model = cloth.model
        self.model: ClothModel = cloth.model
        self.survivor = np.arange(cloth.model.n_vertices)
        self.pairs = cloth.seam_pairs.copy()
        self.original_pairs = cloth.seam_pairs.copy()
        self.belt = cloth.belt.copy()
        self.timings: dict[str, float] = {}
        self.merges = 0
        self.draping = not self._joining_at(0.0)
        self._worst_gap: float | None = None
        self._released = False
        self.body: BodyCollider | None = None  # built once with the body's other terms (_build)
        super().__init__(None, cloth.model.state(cloth.positions))
        self._build()
        # placement may leave points in the body (bands shorter than the fitted ellipse)
        self.state.x = self.body.project_out(self.state.x)[0]
        # partners placed together (edges of panels laid out side by side) are one from the start
        together = seam_gaps(self.state.x, self.pairs) < settings.seams.merge_distance
        if together.any():
            self._merge(together)

    def _build(self) -> None:
        """Force terms, solver and collision handlers for the current model."""
        s, model = self.settings, self.model
        forces = cloth_forces(model, self.solver_class.jacobian, gravity=s.loads.gravity,
                              damping=s.loads.damping, wind=s.loads.wind, wind_drag=s.loads.wind_drag)
        # seam joining first (the paper's two phases): gravity waits until the seams have closed
        self.gravity = forces[2]
        self.gravity.factor = 1.0 if self.draping else 0.0
        if len(self.pairs):
            forces.append(SeamSprings(model.n_vertices, self.pairs, s.seams.stiffness, s.seams.damping,
                                      s.seams.reach))
        if self.body is None:  # the first build: the still body's terms, shared by every rebuild
            faces = BodyFaceRepulsion(self.body_vertices, self.body_faces, model.triangles, model.mass,
                                      s.collision.thickness)
            ridges = BodyEdgeRepulsion(self.body_vertices, self.body_faces, model.triangles, model.mass,
                                       s.collision.thickness)
            body = BodyCollider(self.body_vertices, self.body_faces, s.collision.thickness,
                                s.collision.friction, fixed=model.fixed, gravity=s.loads.gravity)
        else:
            faces = self.faces.for_cloth(model.triangles, model.mass)
            ridges = self.ridges.for_cloth(model.triangles, model.mass)
            body = self.body.for_cloth(model.fixed)
        self.faces, self.ridges = faces, ridges
        forces += [faces, ridges]
        handlers = [faces, ridges]
        self.layers = None
        if s.collision.self_collision:
            layers = SelfCollider(model, s.collision.thickness)
            if len(self.pairs):
                layers.ignore(np.unique(self.pairs))
            forces.append(layers)  # repulsion as a force; impulses and CCD as a handler
            handlers.append(layers)
            self.layers = layers
        timed = [_Timed(f, self.timings, "forces") for f in forces]
        # a step that has not reached `precision` after newton_iterations is accepted (strict=False)
        self.solver = self.solver_class(model, timed, newton_tol=s.simulation.precision,
                                        max_newton=s.simulation.newton_iterations, strict=False,
                                        linear_solver=s.simulation.linear_solver)
        if len(self.pairs):
            body.mark_seam(np.unique(self.pairs))
        if len(self.belt) and self.draping:
            body.mark_sticky(self.belt)  # belts stick once the seams are closed, not while joining
        self.body = body
        self.guard = (CrossingGuard(self.still_body, model, self.layers, self.guard_stats)
                      if self.still_body is not None else None)
        # the body last on positions; self-collision checks the whole step again after its push-out,
        # and the guard filters what all of them did
        self.contacts = _Timed(CollisionSet([*handlers, body], recheck=self.layers, guard=self.guard),
                               self.timings, "collisions")

    def _joining_at(self, t: float) -> bool:
        return bool(len(self.pairs)) and t < self.settings.seams.closing_time

    def _joining(self) -> bool:
        """Still in the seam-joining phase: pairs open and within the closing time."""
        return self._joining_at(self.state.t)

    def _start_draping(self) -> None:
        """End of the seam-joining phase: gravity on, belt points may stick to the body."""
        self.draping = True
        self.gravity.factor = 1.0
        if len(self.belt):
            self.body.mark_sticky(self.belt)
        self.emit("seams_closed", t=self.state.t, open_pairs=int(len(self.pairs)))

    def frame_positions(self) -> np.ndarray:
        """Positions of every original particle (n_original, 3)."""
        return self.state.x[self.survivor]

    def step_size(self, dt: float) -> float:
        """drape_time_step once every seam is closed and gravity is on, else dt."""
        drape = self.settings.simulation.drape_time_step
        return drape if drape and self.draping and not len(self.pairs) else dt

    def step(self, dt: float) -> None:
        """One server step, then merging of the seam pairs that have closed."""
        if not self.draping and not self._joining():
            self._start_draping()
        t0 = time.perf_counter()
        super().step(dt)
        t1 = time.perf_counter()
        self.timings["step"] = self.timings.get("step", 0.0) + t1 - t0  # forces and collisions included
        # merges rebuild the model, so they are batched: every MERGE_EVERY steps, or when all closed
        if len(self.pairs):
            gaps = seam_gaps(self.state.x, self.pairs)
            close = gaps < self.settings.seams.merge_distance
            if self.steps % MERGE_EVERY == 0 or not self._joining():
                close |= self._sewn(gaps)
            if close.all() or (close.any() and self.steps % MERGE_EVERY == 0):
                self._merge(close)
        elif self.layers is not None and (self._released or self.steps % MERGE_EVERY == 0):
            self._release_tangles()
        self.timings["seams"] = self.timings.get("seams", 0.0) + time.perf_counter() - t1

    def _release_tangles(self) -> None:
        """Once the seams are closed, untangle cloth left intersecting (partners pass by each other
        while open seams are out of self-collision): the intersection contour is shrunk, then out
        of the body; vertices of triangles that still cross leave self-collision until they no
        longer do, so membrane and bending can pull the rest straight (docs/dressing.md)."""
        tangled = intersecting_triangle_pairs(self.state.x, self.model.triangles, neighbours=True)
        if len(tangled):
            self.emit("untangle", crossing_pairs=int(len(tangled)))
            d = untangle(self.state.x, self.model.triangles, ~self.model.fixed,
                         step=0.25 * self.settings.collision.thickness)
            moved = np.any(d != 0.0, axis=1)
            x = self.state.x + d
            x[moved] = self.body.project_out(x[moved])[0]
            if self.guard is not None:
                x = self.guard.resolve_motion(self.state.x, x)
            self.state = State(x, self.state.v, self.state.t, self.state.info)
            tangled = intersecting_triangle_pairs(self.state.x, self.model.triangles, neighbours=True)
        if len(tangled) or self._released:
            self.layers.ignore(np.unique(self.model.triangles[tangled.ravel()]))
            self._released = bool(len(tangled))

    def _sewn(self, gaps: np.ndarray) -> np.ndarray:
        """Pairs sewn shut where they are: once the closing has stalled (the largest gap shrank by
        less than STALL over MERGE_EVERY steps), those within sew_distance; all of them once the
        closing time is over. Springs cannot close the last millimetres where cloth tension
        balances them, nor pull a partner caught on the other side of an arm."""
        if not self._joining():
            return np.ones(len(gaps), dtype=bool)
        worst, last = float(gaps.max()), self._worst_gap
        self._worst_gap = worst
        if last is None or worst < STALL * last:
            return np.zeros(len(gaps), dtype=bool)
        return gaps < self.settings.seams.sew_distance

    def _merge(self, mask: np.ndarray) -> None:
        previous = self.body
        res: MergeResult = merge_pairs(self.model, self.state.x, self.state.v, self.pairs, mask)
        # where each merged particle was: its lowest-numbered original's position
        first = np.full(res.model.n_vertices, len(res.survivor), dtype=np.int64)
        np.minimum.at(first, res.survivor, np.arange(len(res.survivor)))
        before = self.state.x[first]
        # a survivor at the midpoint of partners on either side of a curved body can be inside it
        x = res.x
        joined = np.unique(res.survivor[self.pairs[mask]])
        x[joined] = previous.project_out(x[joined])[0]
        self.survivor = res.survivor[self.survivor]
        self.model = res.model
        self.pairs = res.remaining_pairs
        self.belt = np.unique(res.survivor[self.belt]) if len(self.belt) else self.belt
        self.merges += 1
        self._build()
        if self.layers is not None:
            # the merge moves are checked like a step's motion, so they push cloth aside instead of
            # through it; the velocities stay the merged ones
            x = self.layers.resolve_motion(before, x)
        self.state = State(x, res.v, self.state.t, self.state.info)
        self.body.renumber_stuck(previous, res.survivor)
        self.emit("merge", merged=int(mask.sum()), open_pairs=int(len(self.pairs)))

    def original_survivor(self) -> np.ndarray:
        """For each original particle, the original particle it now moves with (itself if kept)."""
        rep = np.full(self.model.n_vertices, len(self.survivor), dtype=np.int64)
        np.minimum.at(rep, self.survivor, np.arange(len(self.survivor)))
        return rep[self.survivor]

    def largest_seam_gap(self) -> float:
        """The largest distance between original seam partners, m (0 once all merged)."""
        if not len(self.original_pairs):
            return 0.0
        return float(seam_gaps(self.frame_positions(), self.original_pairs).max())

    def run(self, duration: float | None = None, observers: list[Observer] | tuple = ()) -> State:
        """Advance `duration` s (default: the settings'), frames at the settings' frame rate."""
        sim = self.settings.simulation
        t_end = self.state.t + (sim.duration if duration is None else duration)
        return simulate(self, t_end, sim.time_step, frame_dt=1.0 / sim.frame_rate, observers=observers,
                        land_on_frames=False)


@dataclass
class DressingResult:
    """A dressed garment in memory: the cloth as assembled and as it ends (merged), the map between
    them, the frames and the final checks."""

    model: ClothModel
    final_model: ClothModel
    state: State
    survivor: np.ndarray
    original_survivor: np.ndarray
    frame_times: np.ndarray
    frames: list[np.ndarray]
    checks: dict = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def topology(self) -> Topology:
        """The frames' topology: the cloth as assembled, with the survivors of its seam merges."""
        m = self.model
        return Topology(triangles=m.triangles, piece=m.piece, uv=m.uv.astype(np.float32),
                        survivor=self.original_survivor, piece_names=m.piece_names)

    def animation(self) -> Animation:
        """The frames as an Animation, for write_trj, write_glb and the other exports."""
        positions = np.array(self.frames, dtype=np.float32).reshape(len(self.frames), -1, 3)
        return Animation(self.topology(), np.asarray(self.frame_times, dtype=float), positions)

    def __repr__(self) -> str:
        return (f"DressingResult({self.model.n_vertices} vertices, {len(self.frames)} frames to "
                f"t={self.state.t:.3g} s, checks {self.checks})")


def final_checks(sim: DressingSimulation) -> dict:
    """What a user looks at after a run: the largest seam gap, cloth vertices inside the body,
    crossings as edges through triangles both ways and of the cloth with itself (neighbours
    included; physics.collision.checks.crossing_counts), and intersecting cloth triangle pairs
    that share no vertex."""
    x = sim.state.x
    return {
        "largest_seam_gap_m": sim.largest_seam_gap(),
        **crossing_counts(x, sim.model.triangles, sim.body_vertices, sim.body_faces),
        "intersecting_cloth_triangle_pairs": int(count_intersecting_triangle_pairs(x, sim.model.triangles)),
        "crossing_guard": dict(sim.guard_stats),
    }


SEAM_GAP_LIMIT = 1e-3  # m: a seam is closed when its partners are nearer than this
CROSSING_CHECKS = {
    "cloth_vertices_inside_body": "cloth vertices inside the body",
    "cloth_edges_crossing_body": "cloth edges crossing body triangles",
    "body_edges_crossing_cloth": "body edges crossing cloth triangles",
    "cloth_edges_crossing_cloth": "cloth edges crossing cloth triangles",
}


def failed_checks(checks: dict) -> list[str]:
    """The final checks (`final_checks`) that fail, one phrase each: a seam open by 1 mm or more, any
    cloth vertex inside the body, any crossing of the three kinds."""
    failed = [f"{checks[k]} {label}" for k, label in CROSSING_CHECKS.items() if checks.get(k, 0) > 0]
    gap = checks.get("largest_seam_gap_m", 0.0)
    if gap >= SEAM_GAP_LIMIT:
        failed.insert(0, f"a seam open by {1e3 * gap:.1f} mm")
    return failed


def dress(cloth: GarmentCloth, body_vertices: np.ndarray, body_faces: np.ndarray,
          settings: DressingSettings | None = None, observers: list[Observer] | tuple = (),
          keep_frames: bool = True) -> DressingResult:
    """Dress `cloth` on the body mesh and return the result in memory (frames when keep_frames);
    observers see every frame, step and event as it happens."""
    sim = DressingSimulation(cloth, body_vertices, body_faces, settings or DressingSettings())
    recorder = FrameRecorder()
    sim.run(observers=[recorder, *observers] if keep_frames else list(observers))
    checks = final_checks(sim)
    sim.emit("checks", **checks)
    return DressingResult(model=sim.original_model, final_model=sim.model, state=sim.state,
                          survivor=sim.survivor, original_survivor=sim.original_survivor(),
                          frame_times=np.array(recorder.times), frames=recorder.positions, checks=checks,
                          timings=dict(sim.timings))
