"""The main job of `make demo`: bundled sample garment through the pipeline into out/."""

from __future__ import annotations

from efabric.errors import EfabricError


def run_demo(garment: str, out: str) -> None:
    raise EfabricError(f"demo for {garment!r} is not built yet")
