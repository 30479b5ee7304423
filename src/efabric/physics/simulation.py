"""The one simulation loop: a Simulation (solver, state, control, contacts) stepped to an end time,
with observers for frames, steps and events (writers, progress, streaming)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from efabric.physics.collision.base import CollisionHandler
from efabric.physics.model import State
from efabric.physics.solvers.base import Control, Solver


class Observer:
    """Told by simulate() of the start, every frame, every step, every event and the end; each
    method is a no-op unless overridden."""

    def on_start(self, sim: Simulation) -> None:
        pass

    def on_frame(self, sim: Simulation) -> None:
        pass

    def on_step(self, sim: Simulation) -> None:
        pass

    def on_event(self, sim: Simulation, name: str, data: dict) -> None:
        pass

    def on_end(self, sim: Simulation) -> None:
        pass


class Simulation:
    """A solver with its state, control (fixed, or a function of the state at each step's start:
    moving clamps) and contacts. Subclasses with phases (dressing) override step() and emit events."""

    def __init__(self, solver: Solver, state: State,
                 control: Control | Callable[[State], Control] | None = None,
                 contacts: CollisionHandler | None = None):
        self.solver, self.state, self.control, self.contacts = solver, state, control, contacts
        self.observers: list[Observer] = []
        self.steps = 0
        self.newton = 0

    def frame_positions(self) -> np.ndarray:
        """The positions a frame records (n, 3), m."""
        return self.state.x

    def step_size(self, dt: float) -> float:
        """The step to take now when the loop's step is dt."""
        return dt

    def step(self, dt: float) -> None:
        """One solver step of dt."""
        control = self.control(self.state) if callable(self.control) else self.control
        out = State(self.state.x, self.state.v, self.state.t)
        self.solver.step(self.state, out, control, self.contacts, dt)
        self.state = out
        self.steps += 1
        self.newton += int(out.info.get("newton", 0))

    def emit(self, name: str, **data) -> None:
        """Tell the observers of an event (seams closed, merge, checks)."""
        for o in self.observers:
            o.on_event(self, name, data)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.solver!r}, t={self.state.t:.6g} s, {self.steps} steps)"


class FrameRecorder(Observer):
    """Keeps every frame in memory: times (s) and positions (n, 3) m."""

    def __init__(self):
        self.times: list[float] = []
        self.positions: list[np.ndarray] = []

    def on_frame(self, sim: Simulation) -> None:
        self.times.append(sim.state.t)
        self.positions.append(sim.frame_positions().copy())


class OnFrame(Observer):
    """Calls `callback(state)` on every frame (a recorder, a writer, a plot)."""

    def __init__(self, callback: Callable[[State], None]):
        self.callback = callback

    def on_frame(self, sim: Simulation) -> None:
        self.callback(sim.state)


class Progress(Observer):
    """Calls `callback(t)` after every step (progress bars, job status)."""

    def __init__(self, callback: Callable[[float], None]):
        self.callback = callback

    def on_step(self, sim: Simulation) -> None:
        self.callback(sim.state.t)


def simulate(sim: Simulation, t_end: float, dt: float, *, frame_dt: float | None = None,
             observers: Sequence[Observer] = (), land_on_frames: bool = True) -> State:
    """Step `sim` to t_end with steps of at most dt (sim.step_size), a frame every frame_dt from
    the start (default dt). land_on_frames shortens steps to end on frame times; otherwise a
    frame is the first state at or after its time (phased runs whose steps must not change)."""
    sim.observers = list(observers)
    frame_dt = dt if frame_dt is None else frame_dt
    framing = any(type(o).on_frame is not Observer.on_frame for o in sim.observers)
    tol = 1e-9 * min(dt, frame_dt)
    next_frame = sim.state.t
    for o in sim.observers:
        o.on_start(sim)
    while True:
        t = sim.state.t
        if t >= next_frame - tol:
            for o in sim.observers:
                o.on_frame(sim)
            next_frame += frame_dt * max(1.0, np.floor((t - next_frame) / frame_dt + 1e-9) + 1.0)
        if t >= t_end - tol:
            break
        h = min(sim.step_size(dt), t_end - t)
        if land_on_frames and framing:
            h = min(h, max(next_frame - t, tol))
        sim.step(h)
        for o in sim.observers:
            o.on_step(sim)
    for o in sim.observers:
        o.on_end(sim)
    return sim.state
