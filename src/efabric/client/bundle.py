"""A scene and every file it references as one zip archive, the upload of `POST /api/v1/jobs`.

The archive holds `scene.toml` at its root and each referenced file (or project folder) under
`files/<n>_<name>`; the scene is rewritten to name those paths, so references from anywhere
(`../../../shared/...`) travel. The archive is the same bytes for the same inputs.
"""

from __future__ import annotations

import io
import os
import tomllib
import zipfile
from pathlib import Path

import tomli_w

from efabric.errors import ConfigError
from efabric.garment.scene import load_scene
from efabric.lab.library import material_file

SCENE_NAME = "scene.toml"
FILES = "files"
BODY_PRESETS = ("default", "female", "male")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _files_below(folder: Path) -> list[tuple[str, Path]]:
    """Every file below `folder` (links to files followed, links to folders not), by relative path."""
    found = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        found += [(Path(root, f).relative_to(folder).as_posix(), Path(root, f)) for f in sorted(files)
                  if Path(root, f).is_file()]
    return found


class _Packer:
    """The archive's entries, each source file or folder packed once under its own name."""

    def __init__(self, scene_file: Path):
        self.scene_file = scene_file
        self.base = scene_file.resolve().parent
        self.entries: dict[str, bytes] = {}
        self.packed: dict[Path, str] = {}

    def pack(self, reference: str, key: str, folder: bool = False) -> str:
        """The archive path of the file (or folder, with every file below it) `reference`, from the
        scene's folder, packed on first use."""
        source = (self.base / reference).resolve()
        if not (source.is_dir() if folder else source.is_file()):
            kind = "folder" if folder else "file"
            raise ConfigError(f"no such {kind} {reference!r} ({source})", path=self.scene_file, item=key)
        if source not in self.packed:
            name = f"{FILES}/{len(self.packed)}_{source.name}"
            for inner, path in _files_below(source) if folder else [("", source)]:
                self.entries[f"{name}/{inner}" if inner else name] = path.read_bytes()
            self.packed[source] = name
        return self.packed[source]

    def archive(self) -> bytes:
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
            for name, data in self.entries.items():
                info = zipfile.ZipInfo(name, _ZIP_DATE)
                info.external_attr = 0o644 << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                zf.writestr(info, data)
        return buffer.getvalue()


def bundle_scene(scene_file: str | Path) -> bytes:
    """The zip archive of the scene `scene_file` (validated first) and every file it references:
    garment.project, garment.pattern, garment.seams, avatar.source (a mesh) and material files; a
    missing one is a ConfigError naming the scene and the key."""
    scene_file = Path(scene_file)
    scene = load_scene(scene_file)
    raw = tomllib.loads(scene_file.read_text(encoding="utf-8"))
    packer = _Packer(scene_file)
    garment = scene.garment
    if garment.project is not None:
        raw["garment"]["project"] = packer.pack(garment.project, "garment.project", folder=True)
    if isinstance(garment.pattern, str):
        raw["garment"]["pattern"] = packer.pack(garment.pattern, "garment.pattern")
    elif garment.pattern is not None:
        raw["garment"]["pattern"] = [packer.pack(p, f"garment.pattern.{k}")
                                     for k, p in enumerate(garment.pattern)]
    if garment.seams is not None:
        raw["garment"]["seams"] = packer.pack(garment.seams, "garment.seams")
    if scene.avatar.source not in BODY_PRESETS:
        raw["avatar"]["source"] = packer.pack(scene.avatar.source, "avatar.source")
    materials = scene.materials
    if material_file(materials.default, packer.base) is not None:
        raw.setdefault("materials", {})["default"] = packer.pack(materials.default, "materials.default")
    for piece, spec in materials.pieces.items():
        if material_file(spec, packer.base) is not None:
            raw["materials"]["pieces"][piece] = packer.pack(spec, f"materials.pieces.{piece}")
    packer.entries = {SCENE_NAME: tomli_w.dumps(raw).encode("utf-8"), **packer.entries}
    return packer.archive()
