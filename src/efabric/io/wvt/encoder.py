"""encode(): the wavelet and the grid codec's candidate streams, each checked by the real decoder against
the maximum Euclidean vertex error (m); the smaller stream is kept."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np
import pywt

from efabric.io.animation import Animation, max_vertex_error, rms_vertex_error
from efabric.io.wvt.container import restamp
from efabric.io.wvt.decoder import decode, read_header
from efabric.io.wvt.grid_codec import grid_streams
from efabric.io.wvt.header import GRID, WvtHeader
from efabric.io.wvt.survivors import coded_vertices
from efabric.io.wvt.wavelet_codec import wavelet_streams


def encode(anim: Animation, tolerance: float = 1e-3, *, codec: str = "auto", wavelet: str = "sym8",
           max_levels: int = 6, level: int = 19) -> bytes:
    """Compress an animation so that no decoded vertex is farther than `tolerance` metres from its input.
    codec "auto" keeps the smaller of the wavelet and the grid stream; "wavelet" or "grid" forces one."""
    if not 1e-6 <= tolerance <= 1.0:
        raise ValueError(f"tolerance must be between 1e-6 and 1 m, got {tolerance}")
    if not np.all(np.isfinite(anim.positions)):
        raise ValueError("positions contain NaN or infinity")
    if len(wavelet) > 16 or wavelet not in pywt.wavelist(kind="discrete"):
        raise ValueError(f"unknown discrete wavelet {wavelet!r}")
    if codec not in ("auto", "wavelet", GRID):
        raise ValueError(f"codec must be auto, wavelet or grid, got {codec!r}")
    coded, relative = coded_vertices(anim)
    x = anim.positions[:, coded]
    header = WvtHeader(anim.topology, np.asarray(anim.times, np.float64), coded, wavelet, 0, anim.n_frames,
                       np.ones(1), tolerance, 0.0, 0.0, np.zeros((len(coded), 2, 3), np.int64), 1.0, 0,
                       relative)
    header = replace(header, pred=header.predictors())
    streams = []
    if codec != GRID:
        data = _first_verified(anim, wavelet_streams(anim, header, x, max_levels, level), level)
        if data is None:
            raise RuntimeError(f"internal error: decoded max error exceeds tolerance {tolerance}")
        streams.append(data)
    if codec != "wavelet":
        streams.append(_first_verified(anim, grid_streams(anim, header, x, max_levels, level), level))
    streams = [data for data in streams if data is not None]
    if not streams:  # float32 output cannot resolve a grid this fine
        raise RuntimeError(f"internal error: the grid codec misses tolerance {tolerance}")
    return min(streams, key=len)


def _first_verified(anim: Animation, candidates: Iterable[bytes], level: int) -> bytes | None:
    """The first candidate stream that meets the bound, or None."""
    for data in candidates:
        checked = _verified(anim, data, level)
        if checked is not None:
            return checked
    return None


def _verified(anim: Animation, data: bytes, level: int) -> bytes | None:
    """The stream with its measured errors stamped in, or None when the real decoder misses the bound."""
    decoded = decode(data).animation.positions
    achieved = max_vertex_error(decoded, anim.positions)
    if achieved > read_header(data).tolerance:
        return None
    return restamp(data, achieved, rms_vertex_error(decoded, anim.positions), level)
