"""Small animations for the io tests: a waving seamed two-piece cloth with per-frame fields."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.io.animation import Animation, Topology
from efabric.physics.grid import rectangle_mesh


def waving_cloth(frames: int = 48, nx: int = 10, seed: int = 0, fields: bool = True) -> Animation:
    """Two 0.5 m pieces sewn along one edge (the right piece's seam vertices eliminated), waving in time."""
    rng = np.random.default_rng(seed)
    v2, tris = rectangle_mesh(0.5, 0.5, nx - 1, nx - 1)
    n = len(v2)
    left_seam = np.flatnonzero(np.isclose(v2[:, 0], v2[:, 0].max()))
    right_seam = np.flatnonzero(np.isclose(v2[:, 0], 0.0))
    uv = np.concatenate([v2, v2]).astype(np.float32)
    tri = np.concatenate([tris, tris + n])
    piece = np.repeat([0, 1], n)
    survivor = np.arange(2 * n)
    order_l = left_seam[np.argsort(v2[left_seam, 1])]
    order_r = right_seam[np.argsort(v2[right_seam, 1])]
    survivor[order_r + n] = order_l
    flat = np.concatenate([v2, v2 + [0.5, 0.0]])
    t = np.arange(frames) / 30.0
    phase = rng.uniform(0, 2 * np.pi)
    pos = np.empty((frames, 2 * n, 3), np.float32)
    for k, tk in enumerate(t):
        u, w = flat[:, 0], flat[:, 1]
        z = 0.08 * u * np.sin(5 * u - 3 * tk + phase) + 0.01 * np.sin(11 * w + 7 * tk)
        pos[k] = np.stack([u, w + 0.02 * np.sin(2 * tk), z], 1)
    pos[:, order_r + n] = pos[:, order_l]
    decl = {"strain": "triangle", "pressure": "vertex", "energy": "frame"} if fields else {}
    topo = Topology(tri.astype(np.int64), piece, uv, survivor, ("front", "back"), decl)
    vals = {}
    if fields:
        vals = {"strain": rng.normal(size=(frames, len(tri))).astype(np.float32),
                "pressure": rng.random((frames, 2 * n)).astype(np.float32),
                "energy": rng.random((frames, 1)).astype(np.float32)}
    return Animation(topo, t, pos, vals)


@pytest.fixture
def cloth() -> Animation:
    return waving_cloth()


@pytest.fixture(scope="session")
def make_cloth():
    """The generator itself, for tests that need other sizes."""
    return waving_cloth


def _mutate(valid: bytes, data, random_max: int = 400) -> bytes:
    """A fuzz case drawn with hypothesis `data`: random bytes (maybe after the real preamble),
    a truncation, or a few flipped bits of a valid file."""
    from hypothesis import strategies as st

    kind = data.draw(st.sampled_from(["random", "truncate", "flip"]))
    if kind == "random":
        blob = data.draw(st.binary(max_size=random_max))
        return valid[:16] + blob if data.draw(st.booleans()) else blob
    if kind == "truncate":
        return valid[: data.draw(st.integers(0, len(valid)))]
    raw = bytearray(valid)
    for _ in range(data.draw(st.integers(1, 4))):
        bit = data.draw(st.integers(0, 8 * len(raw) - 1))
        raw[bit // 8] ^= 1 << (bit % 8)
    return bytes(raw)


@pytest.fixture(scope="session")
def mutate():
    """Fuzz-case generator shared by the readers' property tests."""
    return _mutate


def fuzz_cases(valid: bytes, count: int, seed: int = 0):
    """A bounded, seeded fuzz loop: random bytes, truncations at random points, 1-8 flipped bits."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        kind = k % 3
        if kind == 0:
            yield rng.integers(0, 256, int(rng.integers(0, 512)), dtype=np.uint8).tobytes()
        elif kind == 1:
            yield valid[: int(rng.integers(0, len(valid)))]
        else:
            raw = bytearray(valid)
            for bit in rng.integers(0, 8 * len(raw), int(rng.integers(1, 9))):
                raw[bit // 8] ^= 1 << int(bit % 8)
            yield bytes(raw)


@pytest.fixture(scope="session")
def fuzz():
    return fuzz_cases
