"""The scene configuration (the paper's .cfg) as a TOML file validated on load."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from efabric.errors import ConfigError, config_error
from efabric.garment.placement import (
    SCENE_SLOTS,
    SLOT_KEYS,
    TRANSFORM_KEYS,
    rotation_problem,
)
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
    pattern: str | list[str] | None = Field(
        None, description="pattern file(s), DXF or GarmentCode JSON, relative to the scene")
    seams: str | None = Field(None, description="with pattern: a .seam file, indices of the outlines as read")
    unfold: bool | str = Field(False, description="with pattern: unfold about the mirror lines (true) or "
                               "the internal lines of this name")
    units: Literal["mm", "cm", "m", "inch", "ft"] | None = Field(
        None, description="with pattern: DXF units when the file does not say")
    size: str | None = Field(None, description="with pattern: the size of a multi-size AAMA/ASTM file")
    lift: float = Field(0.0, ge=-1.0, le=1.0, description="GarmentCode pattern: raise every panel, m")
    wrap: float | None = Field(None, ge=0.0, le=0.5, description="GarmentCode pattern: bend the front and "
                               "back panels around the body at this clearance, m")
    spacing: float = Field(0.04, ge=5e-3, le=0.5,
                           description="boundary point spacing and target edge length, m (5 mm .. 50 cm)")

    @model_validator(mode="after")
    def _one_source(self) -> GarmentSettings:
        if self.project is not None and self.pattern is not None:
            raise _refuse("give a project folder or a pattern file, not both")
        if self.pattern is None:
            given = [k for k in ("seams", "units", "size") if getattr(self, k) is not None]
            if self.unfold:
                given.append("unfold")
            if given:
                raise _refuse(f"{given[0]} goes with a pattern file (garment.pattern)")
        elif isinstance(self.pattern, list) and not self.pattern:
            raise _refuse("pattern is an empty list: name at least one file")
        return self

    @property
    def pattern_files(self) -> list[str]:
        """The pattern files named (none for a bundled garment or a project)."""
        if self.pattern is None:
            return []
        return [self.pattern] if isinstance(self.pattern, str) else list(self.pattern)

    @property
    def unfold_line(self) -> str | None:
        """The line pieces are unfolded about: "mirror", a named internal line, or None."""
        if self.unfold is True:
            return "mirror"
        return self.unfold or None


class BodyMeasurements(Section):
    """A parametric body's measurements (avatar.parametric.Measurements), m; unset ones: the preset's."""

    height: float | None = Field(None, ge=1.0, le=2.3)
    bust: float | None = Field(None, ge=0.5, le=2.0, description="tape-measure girth")
    waist: float | None = Field(None, ge=0.4, le=2.0, description="tape-measure girth")
    hip: float | None = Field(None, ge=0.5, le=2.0, description="tape-measure girth")
    inseam: float | None = Field(None, ge=0.4, le=1.2, description="crotch height")
    arm_length: float | None = Field(None, ge=0.3, le=1.0, description="acromion to wrist")
    arm_angle_deg: float | None = Field(None, ge=10.0, le=90.0, description="arms from vertical")


class AvatarSettings(Section):
    source: str = Field("default", description="'default', 'female', 'male', or a mesh file")
    units: Literal["m", "cm", "mm", "inch"] | None = None
    up: Literal["y", "z"] | None = Field(None, description="a mesh's up axis (omitted: its longer of y, z)")
    recentre: bool = Field(True, description="a mesh's feet put on z = 0, its box centred on x = y = 0; "
                           "false keeps its own frame (a GarmentCode body, whose patterns share it)")
    measurements: BodyMeasurements | None = Field(
        None, description="a parametric body of these measurements (source: its preset)")

    @model_validator(mode="after")
    def _measured_preset(self) -> AvatarSettings:
        if self.measurements is not None and self.source not in ("default", "female", "male"):
            raise _refuse("measurements make a parametric body: source must be default, female or male")
        return self


class MaterialSettings(Section):
    default: str = "cotton-shirting"
    pieces: dict[str, str] = Field(default_factory=dict, description="piece name -> material")


def _refuse(message: str) -> PydanticCustomError:
    """A validation error whose message is `message` alone."""
    return PydanticCustomError("placement", message.replace("{", "(").replace("}", ")"))


class PlacementEntry(Section):
    """One piece's [placement.NAME] entry: a slot with options, or an explicit transform."""

    slot: str | None = Field(None, description="front, back, left, right, around, waistband, collar, "
                             "left_arm[_front|_back], right_arm..., left_leg..., right_leg...")
    landmark: str | None = Field(None, description="the avatar landmark the piece's top sits at")
    offset: float | None = Field(None, ge=-3.0, le=3.0, description="the top's height above the landmark, m "
                                  "(limb slots: along the limb's axis, towards the root)")
    rotation: float | None = Field(None, ge=-360.0, le=360.0,
                                   description="degrees about the vertical axis through the body centre "
                                               "(limb slots: about the limb's axis)")
    flip: bool | None = Field(None, description="mirror the piece about its vertical middle line")
    clearance: float | None = Field(None, ge=0.0, le=0.5, description="body to cloth gap, m")
    girth: float | None = Field(None, ge=0.0, le=20.0, description="least perimeter of the slot's ellipse, m")
    anchor: float | None = Field(None, ge=-10.0, le=10.0, description="grain-frame x put on the slot, m")
    matrix: list[list[float]] | None = Field(None, description="3x3 rotation of the upright piece")
    axis: tuple[float, float, float] | None = Field(None, description="rotation axis (with angle)")
    angle: float | None = Field(None, ge=-360.0, le=360.0, description="degrees about axis")
    translation: tuple[float, float, float] | None = Field(None, description="the origin's world position, m")
    wrap: bool | None = Field(None, description="bend the transformed piece around the body")

    @field_validator("slot")
    @classmethod
    def _slot(cls, value: str | None) -> str | None:
        if value is None or value in SCENE_SLOTS:
            return value
        raise _refuse(f"unknown slot {value!r}: use {', '.join(SCENE_SLOTS)}")

    @field_validator("matrix")
    @classmethod
    def _matrix(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None:
            if len(value) != 3 or any(len(row) != 3 for row in value):
                raise _refuse("a rotation matrix is 3 rows of 3 numbers")
            problem = rotation_problem(value)
            if problem:
                raise _refuse(problem)
        return value

    @field_validator("axis")
    @classmethod
    def _axis(cls, value: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if value is not None and not 1e-9 < math.hypot(*value) < 1e9:
            raise _refuse("the rotation axis must have a length (between 1e-9 and 1e9)")
        return value

    @field_validator("translation")
    @classmethod
    def _translation(cls, value: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if value is not None and not math.hypot(*value) <= 100.0:
            raise _refuse("a translation is at most 100 m from the origin")
        return value

    @model_validator(mode="after")
    def _one_kind(self) -> PlacementEntry:
        given = [k for k in type(self).model_fields if getattr(self, k) is not None]
        transform = [k for k in given if k in TRANSFORM_KEYS]
        slot = [k for k in given if k in SLOT_KEYS]
        if transform and slot:
            raise _refuse(f"{slot[0]} (a slot option) and {transform[0]} (an explicit transform) do not go "
                          "together: give a slot with options or a transform")
        if self.matrix is not None and self.axis is not None:
            raise _refuse("give the rotation as matrix or as axis and angle, not both")
        if (self.angle is None) != (self.axis is None):
            raise _refuse("axis and angle go together")
        return self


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
    placement: dict[str, PlacementEntry] = Field(default_factory=dict,
                                                 description="piece name -> slot or explicit transform")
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
