"""The client's own costs: the bundle of each example scene (size, files, time to make) and the
decoding of live frame messages into numpy positions (frames/s and MB/s, uint16 and float32), the
work every SDK viewer does per frame. Prints a table, or JSON with --json.

Example scenes whose data (../shared) is absent are listed as skipped. Frames: the bundled skirt
meshed at the given spacings and placed around the default avatar, encoded as the server does.
Usage: python bench/bench_client.py [--json] [--spacing 0.04 0.02 0.01] [--repeat 200]
"""

from __future__ import annotations

import argparse
import json
import time
import zipfile
from io import BytesIO
from pathlib import Path

import numpy as np

from efabric.client import bundle_scene
from efabric.errors import EfabricError
from efabric.io.frame_stream import decode_frame, encode_frame

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def bundle_figures() -> list[dict]:
    rows = []
    for scene in sorted(EXAMPLES.glob("*/scene*.toml")):
        t0 = time.perf_counter()
        try:
            archive = bundle_scene(scene)
        except EfabricError as err:
            rows.append({"scene": f"{scene.parent.name}/{scene.name}", "skipped": err.message()})
            continue
        seconds = time.perf_counter() - t0
        with zipfile.ZipFile(BytesIO(archive)) as zf:
            unpacked = sum(i.file_size for i in zf.infolist())
            files = len(zf.infolist())
        rows.append({"scene": f"{scene.parent.name}/{scene.name}", "files": files,
                     "bundle_kb": round(len(archive) / 1e3, 1), "unpacked_kb": round(unpacked / 1e3, 1),
                     "seconds": round(seconds, 4)})
    return rows


def skirt_positions(spacing: float) -> np.ndarray:
    """The bundled skirt meshed at `spacing`, placed around the default avatar (its first frame), m."""
    from efabric.garment.job import garment_cloth, scene_avatar, scene_garment
    from efabric.garment.scene import Scene
    from efabric.lab.library import resolve_material

    scene = Scene.model_validate({"garment": {"spacing": spacing}})
    garment = scene_garment(scene, EXAMPLES)
    cloth = garment_cloth(garment, scene_avatar(scene, EXAMPLES), resolve_material(scene.materials.default))
    return cloth.positions


def decode_figures(positions: np.ndarray, repeat: int) -> list[dict]:
    rows = []
    for encoding in ("uint16", "float32"):
        message = encode_frame(1, 0, 0.0, positions, encoding)
        t0 = time.perf_counter()
        for _ in range(repeat):
            frame = decode_frame(message)
        seconds = (time.perf_counter() - t0) / repeat
        error = float(np.abs(frame.positions - positions).max())
        rows.append({"vertices": len(positions), "encoding": encoding,
                     "message_kb": round(len(message) / 1e3, 1),
                     "decode_us": round(1e6 * seconds, 1), "frames_per_s": round(1 / seconds),
                     "mb_per_s": round(len(message) / seconds / 1e6, 1), "max_error_m": error,
                     "tolerance_m": frame.tolerance})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--spacing", type=float, nargs="+", default=[0.04, 0.02, 0.01], help="skirt spacings, m")
    ap.add_argument("--repeat", type=int, default=200, help="decodes per measurement")
    args = ap.parse_args()
    decoding = [row for s in args.spacing for row in decode_figures(skirt_positions(s), args.repeat)]
    figures = {"bundles": bundle_figures(), "decoding": decoding}
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    for table in figures.values():
        for row in table:
            print("  ".join(f"{k} {v}" for k, v in row.items()))
        print()


if __name__ == "__main__":
    main()
