"""Every shipped example scene (examples/NAME/scene*.toml: real industry and GarmentCode patterns)
dresses as shipped, at its coarse spacing: every seam closed to under 1 mm, no cloth vertex inside
the body, not one crossing of any kind (the checks `efabric simulate` exits 3 on), and once a
frame written after the last merge is free of crossings, none in any later frame (the crossing
guard's promise, counted on the written float32 frames), and the garment still on the body,
between the floor and the top of the head."""

import sys
from pathlib import Path

import numpy as np
import pytest

from efabric.garment.job import run_dressing, scene_avatar, scene_garment
from efabric.io.trj import TrajectoryReader
from efabric.physics.collision.checks import crossing_counts

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
from scenes import example_name, load_example, scene_files  # noqa: E402

SCENES = scene_files()


def test_the_examples_are_there():
    names = {example_name(p).split("/")[0] for p in SCENES}
    # issue 13's garments (docs/dressing.md, Examples)
    assert {"tank", "tee", "gmh1006f18", "skirt_block", "trousers_block", "shirt", "hoody"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENES, ids=[example_name(p) for p in SCENES])
def test_example_dresses_without_a_crossing(path, shared, tmp_path):
    scene = load_example(path, shared)
    base = path.parent
    garment, avatar = scene_garment(scene, base), scene_avatar(scene, base)
    summary = run_dressing(garment, avatar, scene, tmp_path, label="example", base=base)
    assert summary["failed_checks"] == [], summary["failed_checks"]
    guard = summary["crossing_guard"]
    assert guard["motions"] >= summary["steps"] and guard["unresolved"] == 0, guard
    reader = TrajectoryReader(tmp_path / "example.trj")
    topo = reader.topology
    tris = topo.seamed_triangles()
    clean = []  # of the last 60 frames, those written after the last merge: free of crossings?
    for k in range(max(0, len(reader) - 60), len(reader)):
        x = reader[k].astype(float)
        if topo.shows_seamed(x):
            counts = crossing_counts(x, tris, avatar.vertices, avatar.faces, inside=False)
            clean.append((reader.time(k), not any(counts.values()), counts))
    first = next((i for i, (_, ok, _) in enumerate(clean) if ok), None)
    assert first is not None, [(t, c) for t, _, c in clean]  # some frame after the last merge is clean
    # a merge may leave crossings for the untangling; once free of them, the cloth stays free
    assert all(ok for _, ok, _ in clean[first:]), [(t, c) for t, ok, c in clean[first:] if not ok]
    assert len(clean) - first >= 15
    x = reader[-1]
    z = np.asarray(avatar.vertices)[:, 2]
    assert x[:, 2].min() > z.min() + 0.02 and x[:, 2].max() < z.max()
