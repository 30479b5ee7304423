"""Plain settings of a dressing simulation (the scene's [simulation], [loads], [seams] and
[collision] sections), validated by pydantic; SI units.

Every number is finite (no inf, no NaN) and within the physical bounds below; the reasons for
each bound are in docs/reliability.md ("Simulation settings"). A value outside them is refused
when the scene is read, before any meshing, simulation or output."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError

# Bounds (docs/reliability.md, "Simulation settings").
MIN_TIME_STEP = 1e-6  # s: below the explicit stability limit of the stiffest library fabric (~4e-5 s)
MAX_TIME_STEP = 0.1  # s: the contact layer resolves g*dt^2 <= 0.1 m of free fall per step
MAX_DURATION = 86_400.0  # s: one simulated day; the step and frame limits refuse far less anyway
MAX_FRAME_RATE = 1_000.0  # frames per simulated second (a high-speed camera)
MAX_ACCELERATION = 100.0  # m/s^2, about 10 g
MAX_WIND = 100.0  # m/s, above the strongest measured gusts
MAX_DAMPING_RATE = 1_000.0  # 1/s: velocities decay in 1 ms, fully overdamped cloth


class Section(BaseModel):
    """A settings table: unknown keys are errors, numbers must be finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _bound(message: str) -> PydanticCustomError:
    """A validation error whose message is `message` alone (no "Value error, " prefix)."""
    return PydanticCustomError("bound", message.replace("{", "(").replace("}", ")"))


def _bounded_vector(values: tuple[float, float, float], limit: float, unit: str) -> tuple[float, ...]:
    size = math.hypot(*values)
    if not size <= limit:
        raise _bound(f"magnitude {size:.3g} {unit} is beyond the bound {limit:g} {unit}")
    return values


class SimulationSettings(Section):
    duration: float = Field(18.0, gt=0, le=MAX_DURATION, description="simulated time, s")
    time_step: float = Field(1 / 60, gt=0, description="solver step (the implicit solver's dt), s")
    precision: float = Field(1e-3, ge=1e-12, lt=1,
                             description="Newton stops at this RMS velocity residual, m/s")
    newton_iterations: int = Field(4, ge=1, le=100,
                                   description="Newton iterations per step at most (1: linearised)")
    linear_solver: Literal["direct", "cg"] = Field(
        "direct", description="Newton systems by SuperLU or block-Jacobi preconditioned CG"
    )
    drape_time_step: float | None = Field(
        None, gt=0, description="solver step once every seam is closed (default: time_step), s"
    )
    solver: Literal["implicit"] = "implicit"  # dressing needs per-step collision handling
    frame_rate: float = Field(30.0, gt=0, le=MAX_FRAME_RATE,
                              description="frames written per simulated second")

    @field_validator("time_step", "drape_time_step")
    @classmethod
    def _step(cls, v: float | None) -> float | None:
        if v is not None and v > MAX_TIME_STEP:
            fall = 9.81 * MAX_TIME_STEP**2
            raise _bound(f"{v:g} s is longer than {MAX_TIME_STEP:g} s, the longest step whose free fall "
                         f"(g dt^2 = {fall:.2g} m) the contact layer resolves")
        if v is not None and v < MIN_TIME_STEP:
            raise _bound(f"{v:g} s is shorter than {MIN_TIME_STEP:g} s, far below the stability limit "
                         "of any fabric; the run would take forever")
        return v


class LoadSettings(Section):
    gravity: tuple[float, float, float] = Field((0.0, 0.0, -9.81), description="m/s^2, |g| <= 100")
    wind: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="m/s, |w| <= 100")
    wind_drag: float = Field(1.0, ge=0, le=10, description="drag coefficient on triangle normals")
    damping: float = Field(0.5, ge=0, le=MAX_DAMPING_RATE, description="mass-proportional damping w_d/m, 1/s")

    @field_validator("gravity")
    @classmethod
    def _gravity(cls, v):
        return _bounded_vector(v, MAX_ACCELERATION, "m/s^2")

    @field_validator("wind")
    @classmethod
    def _wind(cls, v):
        return _bounded_vector(v, MAX_WIND, "m/s")


class SeamSettings(Section):
    stiffness: float = Field(20.0, gt=0, le=1e5, description="spring stiffness per seam pair, N/m")
    damping: float = Field(0.5, ge=0, le=1e3, description="dashpot per seam pair, N*s/m")
    reach: float = Field(0.02, gt=0, le=1.0,
                         description="beyond this gap the pull stays at stiffness*reach, m")
    closing_time: float = Field(
        3.0, ge=0, le=MAX_DURATION, description="gravity stays off while seams close, at most this long, s"
    )
    merge_distance: float = Field(1e-3, gt=0, le=0.1, description="pairs closer than this merge, m")
    sew_distance: float = Field(
        0.02, ge=0, le=1.0,
        description="once closing stalls or its time is over, pairs closer than this merge, m"
    )


class CollisionSettings(Section):
    thickness: float = Field(4e-3, ge=1e-5, le=0.05, description="cloth-body contact distance, m")
    friction: float = Field(0.3, ge=0, le=2.0, description="Coulomb coefficient against the body")
    self_collision: bool = True
    crossing_guard: bool = Field(
        True, description="filter every motion so that no step makes cloth cross the body or itself"
    )


class DressingSettings(Section):
    """Everything a dressing simulation needs besides the cloth and the body."""

    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    loads: LoadSettings = Field(default_factory=LoadSettings)
    seams: SeamSettings = Field(default_factory=SeamSettings)
    collision: CollisionSettings = Field(default_factory=CollisionSettings)
