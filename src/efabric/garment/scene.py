"""The scene configuration (the paper's .cfg) as a TOML file validated on load."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from efabric.errors import ConfigError, config_error


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SimulationSettings(_Section):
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


class GarmentSettings(_Section):
    bundled: Literal["skirt", "dress"] | None = "skirt"
    project: str | None = Field(None, description="garment project folder, relative to the scene")
    spacing: float = Field(0.04, gt=0, description="boundary point spacing and target edge length, m")


class AvatarSettings(_Section):
    source: str = Field("default", description="'default', 'female', 'male', or a mesh file")
    units: Literal["m", "cm", "mm", "inch"] | None = None


class MaterialSettings(_Section):
    default: str = "cotton-shirting"
    pieces: dict[str, str] = Field(default_factory=dict, description="piece name -> material")


class LoadSettings(_Section):
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_drag: float = Field(1.0, ge=0, description="drag coefficient on triangle normals")
    damping: float = Field(0.5, ge=0, description="mass-proportional damping w_d/m, 1/s")


class SeamSettings(_Section):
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


class CollisionSettings(_Section):
    thickness: float = Field(4e-3, gt=0, description="cloth-body contact distance, m")
    friction: float = Field(0.3, ge=0)
    self_collision: bool = True


class ServerSettings(_Section):
    address: str = "127.0.0.1:8765"


class Scene(_Section):
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    garment: GarmentSettings = Field(default_factory=GarmentSettings)
    avatar: AvatarSettings = Field(default_factory=AvatarSettings)
    materials: MaterialSettings = Field(default_factory=MaterialSettings)
    loads: LoadSettings = Field(default_factory=LoadSettings)
    seams: SeamSettings = Field(default_factory=SeamSettings)
    collision: CollisionSettings = Field(default_factory=CollisionSettings)
    fixed: list[str] = Field(default_factory=list, description="fixed vertices as 'PIECE:INDEX'")
    server: ServerSettings = Field(default_factory=ServerSettings)

    @field_validator("fixed")
    @classmethod
    def _piece_index(cls, values: list[str]) -> list[str]:
        for v in values:
            piece, _, index = v.rpartition(":")
            if not piece or not index.isdigit():
                raise ValueError(f"fixed vertex {v!r} must be written PIECE:INDEX")
        return values


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene TOML; errors name the file and the offending field."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("file not found", path=path) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"not valid TOML: {err}", path=path) from None
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise config_error(err, path) from None
