"""Grid codec: positions on a grid of k 2 tol / sqrt(3) (m), hierarchical temporal prediction
(efabric.io.temporal_prediction), one range-coded chunk per level, the residual layer
(docs/compression.md)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from efabric.io.animation import Animation
from efabric.io.temporal_prediction import depth_for, forward, inverse
from efabric.io.wvt.bands import code_band
from efabric.io.wvt.container import LEVEL, RESIDUAL, chunk, stream
from efabric.io.wvt.header import GRID, WvtHeader
from efabric.io.wvt.residual import code_residual
from efabric.io.wvt.search import downhill
from efabric.io.wvt.survivors import to_absolute, to_relative

_GRID_SCALES = (1.0, 1.1, 1.2, 1.3, 1.45)  # grid coarsening factors tried (1: no residuals needed)


def grid_frames(header: WvtHeader, levels: list[np.ndarray | None]) -> np.ndarray:
    """Integer level residuals -> frames (F, n_coded, 3) float32."""
    q = inverse(levels, header.n_frames, header.levels, (len(header.coded), 3))
    return to_absolute(header, (q * header.band_steps[0]).astype(np.float32))


def grid_streams(anim: Animation, header: WvtHeader, x: np.ndarray, max_levels: int,
                 level: int) -> Iterator[bytes]:
    """Positions on a grid of k 2 tol / sqrt(3), hierarchical temporal prediction, and the residual layer
    for the few vertices that a grid coarser than k = 1 leaves beyond the tolerance. Depth (at k = 1),
    then k, and each level's layout are chosen at zstd level 3 (or `level` on small animations); then
    the winner at `level` with ever tighter margins, for the encoder to check by decoding."""
    f, tolerance = anim.n_frames, header.tolerance
    trial = level if x.size <= 1 << 18 else 3
    depths = sorted({depth_for(f, k) for k in range(min(2, max_levels), max_levels + 1)})
    if trial != level:  # a large animation: long enough for the deepest levels, spare the search
        depths = depths[-1:]

    def candidate(scale: float, depth: int, lvl: int, margin: float = 1e-3) -> bytes:
        grid = 2.0 * tolerance * (1.0 - margin) * scale / math.sqrt(3.0)
        q = np.rint(to_relative(header, x).astype(np.float64) / grid).astype(np.int64)
        h = replace(header, wavelet=GRID, levels=depth, padded_frames=f, band_steps=np.full(depth + 1, grid),
                    trend_step=grid)
        chunks = [chunk(LEVEL, j, code_band(r, h.pred), lvl) for j, r in enumerate(forward(q, depth))]
        approx = to_absolute(h, (q * grid).astype(np.float32))  # what grid_frames decodes
        chunks.append(chunk(RESIDUAL, 0, code_residual(approx, x, tolerance * (1.0 - margin), h.pred), lvl))
        return stream(anim, h, chunks, lvl)

    depth = min(depths, key=lambda d: len(candidate(1.0, d, trial)))
    scale = downhill(lambda k: len(candidate(k, depth, trial)), _GRID_SCALES, 1.0)
    for margin in (1e-3, 1e-2, 1e-1):
        yield candidate(scale, depth, level, margin)
