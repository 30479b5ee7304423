"""The scene configuration (the paper's .cfg) as a TOML file validated on load."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError, field_validator

from efabric.errors import ConfigError, config_error
from efabric.garment.settings import (
    CollisionSettings,
    DressingSettings,
    LoadSettings,
    SeamSettings,
    Section,
    SimulationSettings,
)


class GarmentSettings(Section):
    bundled: Literal["skirt", "dress"] | None = "skirt"
    project: str | None = Field(None, description="garment project folder, relative to the scene")
    spacing: float = Field(0.04, ge=5e-3, le=0.5,
                           description="boundary point spacing and target edge length, m (5 mm .. 50 cm)")


class AvatarSettings(Section):
    source: str = Field("default", description="'default', 'female', 'male', or a mesh file")
    units: Literal["m", "cm", "mm", "inch"] | None = None


class MaterialSettings(Section):
    default: str = "cotton-shirting"
    pieces: dict[str, str] = Field(default_factory=dict, description="piece name -> material")


class ServerSettings(Section):
    address: str = "127.0.0.1:8765"


class Scene(Section):
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    garment: GarmentSettings = Field(default_factory=GarmentSettings)
    avatar: AvatarSettings = Field(default_factory=AvatarSettings)
    materials: MaterialSettings = Field(default_factory=MaterialSettings)
    loads: LoadSettings = Field(default_factory=LoadSettings)
    seams: SeamSettings = Field(default_factory=SeamSettings)
    collision: CollisionSettings = Field(default_factory=CollisionSettings)
    fixed: list[str] = Field(default_factory=list, description="fixed vertices as 'PIECE:INDEX'")
    server: ServerSettings = Field(default_factory=ServerSettings)

    @property
    def dressing(self) -> DressingSettings:
        """The settings the dressing simulation takes (it knows nothing of the scene)."""
        return DressingSettings(simulation=self.simulation, loads=self.loads, seams=self.seams,
                                collision=self.collision)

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
