"""The server step of the paper (section 3): avatar collisions, self-collisions, integration, seams.

Seam pairs are pulled together by springs and merged once closer than the merge distance; the
model is then rebuilt (hinges across the seam) and the step goes on with fewer particles.
Frames keep every original particle: an eliminated one follows its survivor.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from efabric.garment.assemble import GarmentCloth
from efabric.garment.scene import Scene
from efabric.garment.seaming import MergeResult, SeamSprings, merge_pairs, seam_gaps
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import intersecting_triangle_pairs
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.collision.untangle import untangle
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity, MassDamping, ScaledForce, Wind
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.implicit import ImplicitEuler

FrameCallback = Callable[[float, np.ndarray], None]
MERGE_EVERY = 10
STALL = 0.95


@dataclass
class DressingRun:
    """Where a dressing simulation stands: the current (merged) model and state, the map from
    original particles to current ones, the open seam pairs and the timing per phase."""

    model: ClothModel
    state: State
    survivor: np.ndarray
    pairs: np.ndarray
    original_pairs: np.ndarray
    belt: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    merges: int = 0
    steps: int = 0
    newton: int = 0

    def original_survivor(self) -> np.ndarray:
        """For each original particle, the original particle it now moves with (itself if kept)."""
        rep = np.full(self.model.n_vertices, len(self.survivor), dtype=np.int64)
        np.minimum.at(rep, self.survivor, np.arange(len(self.survivor)))
        return rep[self.survivor]

    def original_positions(self) -> np.ndarray:
        """Positions of every original particle (n_original, 3)."""
        return self.state.x[self.survivor]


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


class Dresser:
    """Runs the dressing of one assembled garment on a body under a scene's settings."""

    def __init__(self, cloth: GarmentCloth, body_vertices: np.ndarray, body_faces: np.ndarray, scene: Scene):
        self.scene = scene
        self.body_vertices = np.asarray(body_vertices, dtype=float)
        self.body_faces = np.asarray(body_faces, dtype=np.int64)
        n = cloth.model.n_vertices
        self.run = run = DressingRun(
            model=cloth.model,
            state=cloth.model.state(cloth.positions),
            survivor=np.arange(n),
            pairs=cloth.seam_pairs.copy(),
            original_pairs=cloth.seam_pairs.copy(),
            belt=cloth.belt.copy(),
        )
        self.draping = not self._joining()
        self._worst_gap: float | None = None
        self._released = False
        self._build()
        # placement may leave points in the body (bands shorter than the fitted ellipse)
        run.state.x = self.body.project_out(run.state.x)[0]
        # partners placed together (edges of panels laid out side by side) are one from the start
        together = seam_gaps(run.state.x, run.pairs) < scene.seams.merge_distance
        if together.any():
            self._merge(together, scene.simulation.time_step)

    def _build(self) -> None:
        """Force terms, solver and collision handler for the current model."""
        s, run = self.scene, self.run
        model = run.model
        g = s.loads.gravity
        # seam joining first (the paper's two phases): gravity waits until the seams have closed
        self.gravity = ScaledForce(Gravity(model, g), 1.0 if self.draping else 0.0)
        forces = [
            MembraneForce(model, projected=True),
            BendingForce(model, psd=True),
            self.gravity,
            MassDamping(model, s.loads.damping),
        ]
        if len(run.pairs):
            forces.append(SeamSprings(model.n_vertices, run.pairs, s.seams.stiffness, s.seams.damping,
                                      s.seams.reach))
        if any(s.loads.wind):
            forces.append(Wind(model, s.loads.wind, s.loads.wind_drag))
        # precision: RMS velocity residual (m/s) at which Newton stops; a step that has not reached
        # it after max_newton iterations is accepted as an inexact Newton step (strict=False)
        handlers = []
        self.layers = None
        if s.collision.self_collision:
            layers = SelfCollider(model, s.collision.thickness)
            if len(run.pairs):
                layers.ignore(np.unique(run.pairs))
            forces.append(layers)  # repulsion as a force; impulses and CCD as a handler
            handlers.append(layers)
            self.layers = layers
        timed = [_Timed(f, run.timings, "forces") for f in forces]
        self.solver = ImplicitEuler(model, timed, newton_tol=s.simulation.precision,
                                    max_newton=s.simulation.newton_iterations, strict=False,
                                    linear_solver=s.simulation.linear_solver)
        body = BodyCollider(self.body_vertices, self.body_faces, s.collision.thickness,
                            s.collision.friction, fixed=model.fixed, gravity=g)
        if len(run.pairs):
            body.mark_seam(np.unique(run.pairs))
        if len(run.belt) and self.draping:
            body.mark_sticky(run.belt)  # belts stick once the seams are closed, not while joining
        self.body = body
        # the body last on positions; self-collision checks the whole step again after its push-out
        self.collision = _Timed(CollisionSet([*handlers, body], recheck=self.layers), run.timings,
                                "collisions")

    def _start_draping(self) -> None:
        """End of the seam-joining phase: gravity on, belt points may stick to the body."""
        self.draping = True
        self.gravity.factor = 1.0
        if len(self.run.belt):
            self.body.mark_sticky(self.run.belt)

    def _joining(self) -> bool:
        """Still in the seam-joining phase: pairs open and within the closing time."""
        return bool(len(self.run.pairs)) and self.run.state.t < self.scene.seams.closing_time

    def step(self, dt: float) -> None:
        """One server step, then merging of the seam pairs that have closed."""
        run = self.run
        if not self.draping and not self._joining():
            self._start_draping()
        t0 = time.perf_counter()
        run.state = self.solver.step(run.state, dt, collision=self.collision)
        run.steps += 1
        run.newton += int(run.state.info.get("newton", 0))
        t1 = time.perf_counter()
        run.timings["step"] = run.timings.get("step", 0.0) + t1 - t0  # forces and collisions included
        # merges rebuild the model, so they are batched: every MERGE_EVERY steps, or when all closed
        if len(run.pairs):
            gaps = seam_gaps(run.state.x, run.pairs)
            close = gaps < self.scene.seams.merge_distance
            if run.steps % MERGE_EVERY == 0 or not self._joining():
                close |= self._sewn(gaps)
            if close.all() or (close.any() and run.steps % MERGE_EVERY == 0):
                self._merge(close, dt)
        elif self.layers is not None and (self._released or run.steps % MERGE_EVERY == 0):
            self._release_tangles()
        run.timings["seams"] = run.timings.get("seams", 0.0) + time.perf_counter() - t1

    def _release_tangles(self) -> None:
        """Once the seams are closed, untangle cloth that was left intersecting (partners pass by
        each other while open seams are out of self-collision): the intersection contour is shrunk
        (`untangle`, then out of the body); the vertices of triangles that still cross are out of
        self-collision until they no longer do, so membrane and bending forces can pull the rest
        straight. Checked every MERGE_EVERY steps, and every step while a tangle is released."""
        run = self.run
        tangled = intersecting_triangle_pairs(run.state.x, run.model.triangles)
        if len(tangled):
            d = untangle(run.state.x, run.model.triangles, ~run.model.fixed,
                         step=0.25 * self.scene.collision.thickness)
            moved = np.any(d != 0.0, axis=1)
            x = run.state.x + d
            x[moved] = self.body.project_out(x[moved])[0]
            run.state = State(x, run.state.v, run.state.t, run.state.info)
            tangled = intersecting_triangle_pairs(run.state.x, run.model.triangles)
        if len(tangled) or self._released:
            self.layers.ignore(np.unique(run.model.triangles[tangled.ravel()]))
            self._released = bool(len(tangled))

    def _sewn(self, gaps: np.ndarray) -> np.ndarray:
        """Pairs sewn shut where they are: once the closing has stalled (the largest gap shrank by
        less than STALL over MERGE_EVERY steps), those within sew_distance; all of them once the
        closing time is over. The springs cannot close the last millimetres where cloth tension
        balances them, nor pull a partner caught on the other side of an arm."""
        if not self._joining():
            return np.ones(len(gaps), dtype=bool)
        worst, last = float(gaps.max()), self._worst_gap
        self._worst_gap = worst
        if last is None or worst < STALL * last:
            return np.zeros(len(gaps), dtype=bool)
        return gaps < self.scene.seams.sew_distance

    def _merge(self, mask: np.ndarray, dt: float) -> None:
        run = self.run
        previous = self.body
        res: MergeResult = merge_pairs(run.model, run.state.x, run.state.v, run.pairs, mask)
        # where each merged particle was: its lowest-numbered original's position
        first = np.full(res.model.n_vertices, len(res.survivor), dtype=np.int64)
        np.minimum.at(first, res.survivor, np.arange(len(res.survivor)))
        before = run.state.x[first]
        # a survivor at the midpoint of partners on either side of a curved body can be inside it
        x = res.x
        joined = np.unique(res.survivor[run.pairs[mask]])
        x[joined] = previous.project_out(x[joined])[0]
        run.survivor = res.survivor[run.survivor]
        run.model = res.model
        run.pairs = res.remaining_pairs
        run.belt = np.unique(res.survivor[run.belt]) if len(run.belt) else run.belt
        run.merges += 1
        run.state = State(x, res.v, run.state.t, run.state.info)
        self._build()
        if self.layers is not None:
            # the merge moves are checked like a step's motion, so they push cloth aside instead of
            # through it; the velocities stay the merged ones
            x, _ = self.layers.end_step(before, x, (x - before) / dt, dt)
            run.state = State(x, res.v, run.state.t, run.state.info)
        self.body.renumber_stuck(previous, res.survivor)

    def simulate(
        self, duration: float, dt: float, frame_rate: float,
        on_frame: FrameCallback | None = None, progress: Callable[[float], None] | None = None,
        drape_dt: float | None = None,
    ) -> None:
        """Advance `duration` s in steps of dt (drape_dt once every seam is closed and gravity is on),
        calling on_frame(t, original_positions) at frame_rate."""
        frame_dt = 1.0 / frame_rate
        next_frame = self.run.state.t
        if on_frame is not None:
            on_frame(self.run.state.t, self.run.original_positions())
            next_frame += frame_dt
        end = self.run.state.t + duration
        while self.run.state.t < end - 1e-9:
            h = drape_dt if drape_dt and self.draping and not len(self.run.pairs) else dt
            self.step(min(h, end - self.run.state.t))
            t = self.run.state.t
            if on_frame is not None and t >= next_frame - 1e-9:
                on_frame(t, self.run.original_positions())
                next_frame += frame_dt * max(1.0, np.floor((t - next_frame) / frame_dt + 1e-9) + 1.0)
            if progress is not None:
                progress(t)

    def largest_seam_gap(self) -> float:
        """The largest distance between original seam partners, m (0 once all merged)."""
        if not len(self.run.original_pairs):
            return 0.0
        return float(seam_gaps(self.run.original_positions(), self.run.original_pairs).max())
