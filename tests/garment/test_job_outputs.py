"""A dressing job never loses a file: an interrupted or failed run leaves the earlier results as they
were and keeps what it simulated as NAME.partial.trj, saying so."""

from __future__ import annotations

import pytest

from efabric.avatar.parametric import default_avatar
from efabric.demo import demo_scene
from efabric.garment.job import PreparedGarment, run_dressing
from efabric.io.trj import read_trj
from efabric.patterns.pipeline import prepare_garment
from efabric.physics.simulation import Observer


class _StopAt(Observer):
    def __init__(self, frames: int, error: BaseException):
        self.frames, self.error, self.seen = frames, error, 0

    def on_frame(self, sim):
        self.seen += 1
        if self.seen == self.frames:
            raise self.error


@pytest.mark.parametrize("error", [KeyboardInterrupt(), MemoryError()])
def test_an_interrupted_run_keeps_the_old_results_and_its_frames_as_partial(tmp_path, error):
    scene = demo_scene("skirt", duration=0.5)
    scene.garment.spacing = 0.08
    garment = PreparedGarment(*prepare_garment("skirt", spacing=0.08))
    avatar = default_avatar("female")
    old = {name: f"earlier {name}".encode() for name in ("skirt.trj", "skirt.png", "summary.json")}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    with pytest.raises(type(error)) as caught:
        run_dressing(garment, avatar, scene, tmp_path, label="skirt", observers=[_StopAt(4, error)])
    for name, data in old.items():
        assert (tmp_path / name).read_bytes() == data
    partial = tmp_path / "skirt.partial.trj"
    assert read_trj(partial).n_frames == 4  # the writer sees each frame before the observer that stops
    if isinstance(error, KeyboardInterrupt):
        assert str(partial) in str(caught.value)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
