"""Running the real `efabric` command in a subprocess (python -m efabric, this interpreter)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from efabric.patterns.pipeline import bundled_garment_files

SKIRT_DXF = bundled_garment_files("skirt")[0]


def run_efabric(*args, umask: int | None = None, env: dict | None = None, cwd: Path | None = None,
                timeout: float = 300) -> subprocess.CompletedProcess:
    """`python -m efabric ARGS` (under `umask` when given): returncode, stdout, stderr as text."""
    def set_umask():
        os.umask(umask)

    return subprocess.run([sys.executable, "-m", "efabric", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})}, cwd=cwd,
                          preexec_fn=None if umask is None else set_umask)


@pytest.fixture
def efabric_cmd():
    return run_efabric


@pytest.fixture
def skirt_dxf() -> Path:
    return SKIRT_DXF


@pytest.fixture
def trj_file(tmp_path) -> Path:
    """A small .trj: a 4 x 4 sheet over 6 frames."""
    import numpy as np

    from efabric.io.animation import Animation, Topology
    from efabric.io.trj import write_trj
    from efabric.physics.grid import rectangle_mesh

    v2, tris = rectangle_mesh(0.3, 0.3, 3, 3)
    n = len(v2)
    topo = Topology(tris.astype(np.int64), np.zeros(n, np.int64), v2.astype(np.float32), np.arange(n))
    t = np.arange(6) / 30.0
    pos = np.stack([np.column_stack([v2, 0.05 * np.sin(v2[:, 0] * 9 + tk)]) for tk in t]).astype(np.float32)
    path = tmp_path / "c.trj"
    write_trj(path, Animation(topo, t, pos))
    return path
