"""The example scenes shipped in examples/NAME/scene*.toml, loaded with their data found wherever
the shared data folder is (the scenes name it as ../../../shared, beside the checkout)."""

from __future__ import annotations

from pathlib import Path

from efabric.garment.scene import Scene, load_scene

EXAMPLES = Path(__file__).resolve().parent
SHARED_PREFIX = "../../../shared/"  # how a scene in examples/NAME/ reaches ../shared beside the checkout


def scene_files() -> list[Path]:
    """Every example scene, sorted: examples/NAME/scene*.toml."""
    return sorted(EXAMPLES.glob("*/scene*.toml"))


def example_name(path: Path) -> str:
    """NAME, or NAME/VARIANT for examples/NAME/scene_VARIANT.toml."""
    variant = path.stem.removeprefix("scene").lstrip("_")
    return path.parent.name + (f"/{variant}" if variant else "")


def load_example(path: Path, shared: Path) -> Scene:
    """The scene at `path` with its paths into the shared folder pointed at `shared` (absolute)."""
    scene = load_scene(path)

    def local(name: str) -> str:
        return str(shared / name.removeprefix(SHARED_PREFIX)) if name.startswith(SHARED_PREFIX) else name

    garment = scene.garment
    if garment.pattern is not None:
        garment.pattern = [local(f) for f in garment.pattern_files]
    scene.avatar.source = local(scene.avatar.source)
    return scene
