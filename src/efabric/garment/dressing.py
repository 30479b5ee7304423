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
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity, MassDamping, ScaledForce, Wind
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.model import ClothModel, State
from efabric.physics.solvers.implicit import ImplicitEuler

FrameCallback = Callable[[float, np.ndarray], None]
MERGE_EVERY = 10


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


class Dresser:
    """Runs the dressing of one assembled garment on a body under a scene's settings."""

    def __init__(self, cloth: GarmentCloth, body_vertices: np.ndarray, body_faces: np.ndarray, scene: Scene):
        self.scene = scene
        self.body_vertices = np.asarray(body_vertices, dtype=float)
        self.body_faces = np.asarray(body_faces, dtype=np.int64)
        n = cloth.model.n_vertices
        self.run = DressingRun(
            model=cloth.model,
            state=cloth.model.state(cloth.positions),
            survivor=np.arange(n),
            pairs=cloth.seam_pairs.copy(),
            original_pairs=cloth.seam_pairs.copy(),
            belt=cloth.belt.copy(),
        )
        self._build()

    def _build(self) -> None:
        """Force terms, solver and collision handler for the current model."""
        s, run = self.scene, self.run
        model = run.model
        g = s.loads.gravity
        # seam joining first (the paper's two phases): gravity waits until the seams have closed
        self.gravity = ScaledForce(Gravity(model, g), 0.0 if self._joining() else 1.0)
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
        if s.collision.self_collision:
            layers = SelfCollider(model, s.collision.thickness)
            if len(run.pairs):
                layers.ignore(np.unique(run.pairs))
            forces.append(layers)  # repulsion as a force; impulses and CCD as a handler
            handlers.append(layers)
        self.solver = ImplicitEuler(model, forces, newton_tol=s.simulation.precision, max_newton=4,
                                    strict=False)
        body = BodyCollider(self.body_vertices, self.body_faces, s.collision.thickness,
                            s.collision.friction, fixed=model.fixed, gravity=g)
        if len(run.pairs):
            body.mark_seam(np.unique(run.pairs))
        if len(run.belt):
            body.mark_sticky(run.belt)
        self.body = body
        self.collision = CollisionSet([*handlers, body])  # the body last: it has the final word

    def _joining(self) -> bool:
        """Still in the seam-joining phase: pairs open and within the closing time."""
        return bool(len(self.run.pairs)) and self.run.state.t < self.scene.seams.closing_time

    def step(self, dt: float) -> None:
        """One server step, then merging of the seam pairs that have closed."""
        run = self.run
        self.gravity.factor = 0.0 if self._joining() else 1.0
        t0 = time.perf_counter()
        run.state = self.solver.step(run.state, dt, collision=self.collision)
        run.steps += 1
        run.newton += int(run.state.info.get("newton", 0))
        t1 = time.perf_counter()
        run.timings["step"] = run.timings.get("step", 0.0) + t1 - t0
        # merges rebuild the model, so they are batched: every MERGE_EVERY steps, or when all closed
        if len(run.pairs):
            close = seam_gaps(run.state.x, run.pairs) < self.scene.seams.merge_distance
            if close.all() or (close.any() and run.steps % MERGE_EVERY == 0):
                self._merge(close)
        run.timings["seams"] = run.timings.get("seams", 0.0) + time.perf_counter() - t1

    def _merge(self, mask: np.ndarray) -> None:
        run = self.run
        previous = self.body
        res: MergeResult = merge_pairs(run.model, run.state.x, run.state.v, run.pairs, mask)
        run.survivor = res.survivor[run.survivor]
        run.model = res.model
        run.state = State(res.x, res.v, run.state.t, run.state.info)
        run.pairs = res.remaining_pairs
        run.belt = np.unique(res.survivor[run.belt]) if len(run.belt) else run.belt
        run.merges += 1
        self._build()
        self.body.renumber_stuck(previous, res.survivor)

    def simulate(
        self, duration: float, dt: float, frame_rate: float,
        on_frame: FrameCallback | None = None, progress: Callable[[float], None] | None = None,
    ) -> None:
        """Advance `duration` s in steps of dt, calling on_frame(t, original_positions) at frame_rate."""
        frame_dt = 1.0 / frame_rate
        next_frame = self.run.state.t
        if on_frame is not None:
            on_frame(self.run.state.t, self.run.original_positions())
            next_frame += frame_dt
        steps = int(round(duration / dt))
        for _ in range(steps):
            self.step(dt)
            t = self.run.state.t
            if on_frame is not None and t >= next_frame - 1e-9:
                on_frame(t, self.run.original_positions())
                next_frame += frame_dt
            if progress is not None:
                progress(t)

    def largest_seam_gap(self) -> float:
        """The largest distance between original seam partners, m (0 once all merged)."""
        if not len(self.run.original_pairs):
            return 0.0
        return float(seam_gaps(self.run.original_positions(), self.run.original_pairs).max())
