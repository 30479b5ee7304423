"""Seam survivors: which vertices a stream codes, eliminated particles as offsets from their survivors,
and the coded vertices expanded back to all (docs/compression.md, wavelet codec step 1)."""

from __future__ import annotations

import numpy as np

from efabric.io.animation import Animation
from efabric.io.wvt.header import WvtHeader


def coded_vertices(anim: Animation) -> tuple[np.ndarray, bool]:
    """Survivors only when every eliminated particle really sits on its survivor; else every vertex, and
    whether eliminated particles are coded relative to their survivors (they merge during the run)."""
    survivor = anim.topology.survivor
    roots = np.flatnonzero(survivor == np.arange(anim.n_vertices))
    if len(roots) < anim.n_vertices and np.array_equal(anim.positions, anim.positions[:, survivor]):
        return roots, False
    return np.arange(anim.n_vertices), len(roots) < anim.n_vertices


def _eliminated(header: WvtHeader) -> np.ndarray:
    return np.flatnonzero(header.topology.survivor != np.arange(header.topology.n_vertices))


def to_relative(header: WvtHeader, x: np.ndarray) -> np.ndarray:
    """What the codecs transform: in relative mode eliminated particles become offsets from survivors."""
    if not header.relative:
        return x
    e = _eliminated(header)
    out = x.copy()
    out[:, e] -= x[:, header.topology.survivor[e]]
    return out


def to_absolute(header: WvtHeader, frames: np.ndarray) -> np.ndarray:
    """Inverse of to_relative, in place."""
    if header.relative:
        e = _eliminated(header)
        frames[:, e] += frames[:, header.topology.survivor[e]]
    return frames


def expand(header: WvtHeader, frames: np.ndarray) -> np.ndarray:
    """Coded vertices -> all vertices, eliminated seam particles copying their survivors."""
    if len(header.coded) == header.topology.n_vertices:
        return frames
    slot = np.full(header.topology.n_vertices, -1, np.int64)
    slot[header.coded] = np.arange(len(header.coded))
    return frames[:, slot[header.topology.survivor]]
