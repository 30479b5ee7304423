"""A bundle's scene checked before its job is queued, and batch variants of it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from efabric.errors import ConfigError, EfabricError, config_error
from efabric.garment.job import check_scene
from efabric.garment.scene import Scene, load_scene
from efabric.io.outputs import atomic_file
from efabric.lab.library import material_file
from efabric.server.bundle import Refused
from efabric.server.settings import JobLimits

PRESET_AVATARS = ("default", "female", "male")


class Variant(BaseModel):
    """One job of a batch: a label and the dotted scene keys it sets."""

    model_config = ConfigDict(extra="forbid")
    label: str = Field(min_length=1, max_length=100)
    set: dict[str, Any] = Field(default_factory=dict)


def public_message(err: EfabricError, root: Path) -> str:
    """The error's one line with the server's folders cut off (paths relative to the job's folder)."""
    text = err.message()
    for prefix in (str(root.resolve()) + "/", str(root) + "/"):
        text = text.replace(prefix, "")
    return text


def scene_references(scene: Scene, base: Path) -> list[tuple[str, Path]]:
    """Every file or folder the scene names, as (key, path from `base`)."""
    garment = scene.garment
    refs = [("garment.project", garment.project), ("garment.seams", garment.seams)]
    refs += [(f"garment.pattern.{k}" if isinstance(garment.pattern, list) else "garment.pattern", f)
             for k, f in enumerate(garment.pattern_files)]
    if scene.avatar.source not in PRESET_AVATARS:
        refs.append(("avatar.source", scene.avatar.source))
    materials = [("materials.default", scene.materials.default),
                 *((f"materials.pieces.{k}", v) for k, v in scene.materials.pieces.items())]
    refs += [(key, spec) for key, spec in materials if material_file(spec, base) is not None]
    return [(key, base / ref) for key, ref in refs if ref]


def check_inside(scene: Scene, base: Path, root: Path) -> None:
    """Refuse a scene naming a file outside the bundle (an absolute path, `..` out of it)."""
    top = root.resolve()
    for key, path in scene_references(scene, base):
        resolved = path.resolve()
        if resolved != top and top not in resolved.parents:
            raise ConfigError("names a file outside the bundle: every file the scene uses must be in it",
                              item=key)


def check_job_scene(path: Path, root: Path, limits: JobLimits) -> Scene:
    """Load and check a bundle's scene as a job would run it (Refused, 400, naming the key), with the
    service's cap on simulated seconds."""
    try:
        if not path.is_file():
            raise ConfigError("no such scene file in the bundle", path=path)
        scene = load_scene(path)
        check_inside(scene, path.parent, root)
        if scene.simulation.duration > limits.seconds:
            raise ConfigError(f"{scene.simulation.duration:g} s of simulated time, beyond this server's "
                              f"limit of {limits.seconds:g} s", path=path, item="simulation.duration")
        check_scene(scene, path.parent, limits.run)
    except EfabricError as err:
        if err.path is None:
            err = ConfigError(err.problem, path=path, item=err.item)
        raise Refused(public_message(err, root)) from None
    return scene


def _assign(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if not all(parts):
        raise ConfigError("is not a dotted scene key such as materials.default", item=key)
    table = data
    for part in parts[:-1]:
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{part} is a value, not a table", item=key)
    table[parts[-1]] = value


def write_variant(scene_path: Path, variant: Variant) -> None:
    """Rewrite the scene file at `scene_path` with the variant's keys set (a ConfigError naming the
    variant and the key); replaced, not written through, so a linked copy of the bundle is untouched."""
    data = tomllib.loads(scene_path.read_text(encoding="utf-8"))
    for key, value in variant.set.items():
        _assign(data, key, value)
    try:
        Scene.model_validate(data)
        text = tomli_w.dumps(data)
    except ValidationError as err:
        raise config_error(err, path=f"variant {variant.label!r}") from None
    except (TypeError, ValueError) as err:
        raise ConfigError(f"a value TOML cannot hold: {err}", path=f"variant {variant.label!r}") from None
    with atomic_file(scene_path, "w") as fh:
        fh.write(text)
