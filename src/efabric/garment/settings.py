"""Plain settings of a dressing simulation (the scene's [simulation], [loads], [seams] and
[collision] sections), validated by pydantic; SI units."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class Section(BaseModel):
    """A settings table: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


class SimulationSettings(Section):
    duration: float = Field(18.0, gt=0, description="simulated time, s")
    time_step: float = Field(1 / 60, gt=0, description="solver step (the implicit solver's dt), s")
    precision: float = Field(1e-3, gt=0, lt=1, description="Newton stops at this RMS velocity residual, m/s")
    newton_iterations: int = Field(4, ge=1, description="Newton iterations per step at most (1: linearised)")
    linear_solver: Literal["direct", "cg"] = Field(
        "direct", description="Newton systems by SuperLU or block-Jacobi preconditioned CG"
    )
    drape_time_step: float | None = Field(
        None, gt=0, description="solver step once every seam is closed (default: time_step), s"
    )
    solver: Literal["implicit"] = "implicit"  # dressing needs per-step collision handling
    frame_rate: float = Field(30.0, gt=0, description="frames written per simulated second")


class LoadSettings(Section):
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_drag: float = Field(1.0, ge=0, description="drag coefficient on triangle normals")
    damping: float = Field(0.5, ge=0, description="mass-proportional damping w_d/m, 1/s")


class SeamSettings(Section):
    stiffness: float = Field(20.0, gt=0, description="spring stiffness per seam pair, N/m")
    damping: float = Field(0.5, ge=0, description="dashpot per seam pair, N*s/m")
    reach: float = Field(0.02, gt=0, description="beyond this gap the pull stays at stiffness*reach, m")
    closing_time: float = Field(
        3.0, ge=0, description="gravity stays off while seams close, at most this long, s"
    )
    merge_distance: float = Field(1e-3, gt=0, description="pairs closer than this merge, m")
    sew_distance: float = Field(
        0.02, ge=0, description="once closing stalls or its time is over, pairs closer than this merge, m"
    )


class CollisionSettings(Section):
    thickness: float = Field(4e-3, gt=0, description="cloth-body contact distance, m")
    friction: float = Field(0.3, ge=0)
    self_collision: bool = True


class DressingSettings(Section):
    """Everything a dressing simulation needs besides the cloth and the body."""

    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    loads: LoadSettings = Field(default_factory=LoadSettings)
    seams: SeamSettings = Field(default_factory=SeamSettings)
    collision: CollisionSettings = Field(default_factory=CollisionSettings)
