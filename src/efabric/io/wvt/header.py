"""The HEAD chunk: topology, frame times and the codec parameters (lengths in m), as WvtHeader and as
bytes; byte layout in docs/formats.md."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pywt

from efabric.io.animation import Topology
from efabric.io.mesh_prediction import Predictors, predictors
from efabric.io.temporal_prediction import level_frames
from efabric.io.trj import Cursor, checked_topology, pack_names, unpack_names
from efabric.io.wvt.bands import code_band, decode_coded_band
from efabric.io.wvt.legacy import unpack_topology_and_times, unpack_trend_ends
from efabric.io.wvt.packing import pack_ints, shuffled_floats, unpack_ints, unshuffled_floats

GRID = "grid"  # codec name in place of a wavelet: grid positions + hierarchical temporal prediction
_HEAD_FIXED = struct.Struct("<IIIIIIBB16sdddI")
ERRORS_AT = struct.calcsize("<IIIIIIBB16sd")  # offset of (max error, rms error) in HEAD


@dataclass(frozen=True)
class WvtHeader:
    """What the HEAD chunk says: topology, times and the codec parameters."""

    topology: Topology
    times: np.ndarray
    coded: np.ndarray  # vertex indices that carry their own trajectory
    wavelet: str  # PyWavelets name, or GRID for the grid codec
    levels: int
    padded_frames: int
    band_steps: np.ndarray  # quantiser step per band, coarse to fine, m (grid codec: the grid, per level)
    tolerance: float  # the requested maximum vertex error, m
    max_error: float  # the maximum error the encoder measured, m
    rms_error: float
    ends: np.ndarray  # (n_coded, 2, 3) int64: first and last positions on the trend grid
    trend_step: float  # m
    n_chunks: int
    relative: bool = False  # every vertex coded, eliminated particles as offsets from their survivors
    pred: Predictors | None = field(default=None, repr=False, compare=False)  # computed once

    @property
    def n_frames(self) -> int:
        return len(self.times)

    def predictors(self) -> Predictors:
        """Parallelogram predictors over the coded vertices (eliminated particles folded onto survivors)."""
        if self.pred is not None:
            return self.pred
        topo = self.topology
        slot = np.full(topo.n_vertices, -1, np.int64)
        slot[self.coded] = np.arange(len(self.coded))
        return predictors(slot[topo.survivor[topo.triangles]], len(self.coded))

    @property
    def grid(self) -> bool:
        return self.wavelet == GRID

    def trend_line(self) -> tuple[np.ndarray, np.ndarray]:
        """Each coded coordinate's straight line from its first to its last position, float32 (3 n_coded)
        start and change; frame f adds start + change f / (F - 1)."""
        step = np.float32(self.trend_step)
        start = self.ends[:, 0].reshape(-1).astype(np.float32) * step
        return start, self.ends[:, 1].reshape(-1).astype(np.float32) * step - start

    def trend(self) -> np.ndarray:
        """(F, 3 n_coded) float32: the straight lines alone, as the decoder adds them."""
        start, change = self.trend_line()
        t = np.arange(self.n_frames, dtype=np.float32) / np.float32(max(self.n_frames - 1, 1))
        return start + change * t[:, None]

    def band_lengths(self) -> list[int]:
        if self.grid:
            return [len(fr) for fr in level_frames(self.n_frames, self.levels)]
        m = self.padded_frames
        return [m >> self.levels] + [m >> (self.levels - j) for j in range(self.levels)]


def head_raw(h: WvtHeader) -> bytes:
    """The HEAD payload before zstd."""
    topo = h.topology
    name = h.wavelet.encode("ascii")
    fixed = _HEAD_FIXED.pack(
        topo.n_vertices, topo.n_triangles, len(topo.piece_names), len(topo.fields), h.n_frames,
        len(h.coded), h.levels, len(name), name.ljust(16, b"\0"), h.tolerance, h.max_error, h.rms_error,
        h.padded_frames)
    flag = 2 if h.relative else 0 if len(h.coded) == topo.n_vertices else 1
    times = np.diff(np.asarray(h.times, "<f8").view(np.int64), 2, prepend=[0, 0])  # bit patterns, exact
    parts = [fixed, _pack_topology(topo), pack_ints(times), bytes([flag]),
             np.asarray(h.band_steps, "<f8").tobytes()]
    if not h.grid:
        ends = code_band(h.ends.transpose(1, 0, 2), h.predictors())
        parts += [struct.pack("<dI", h.trend_step, len(ends)), ends]
    return b"".join(parts)


def _pack_topology(topo: Topology) -> bytes:
    """Version 3 topology: names, triangle indices as differences from the previous index, pieces,
    survivor offsets, UV byte planes (u then v); zstd finds the regularities."""
    return b"".join([pack_names(topo), pack_ints(np.diff(topo.triangles.reshape(-1), prepend=0)),
                     pack_ints(topo.piece), pack_ints(topo.survivor - np.arange(topo.n_vertices)),
                     shuffled_floats(np.ascontiguousarray(topo.uv.T))])


def _unpack_topology(cur: Cursor, n: int, m: int, n_pieces: int, n_fields: int) -> Topology:
    names = unpack_names(cur, n_pieces, n_fields)
    tris = np.cumsum(unpack_ints(cur, 3 * m, "triangles")).reshape(m, 3)
    piece = unpack_ints(cur, n, "piece of each vertex")
    survivor = unpack_ints(cur, n, "survivor map") + np.arange(n)
    uv = unshuffled_floats(cur, 2 * n, "uv").reshape(2, n).T.copy()
    return checked_topology(cur, tris, piece, uv, survivor, names)


def parse_head(raw: bytes, path: str | Path | None, n_chunks: int, major: int) -> WvtHeader:
    """The decompressed HEAD payload of a stream of format version `major` -> WvtHeader."""
    cur = Cursor(raw, path, "HEAD chunk")
    (n, m, n_pieces, n_fields, n_frames, n_coded, levels, name_len, name, tolerance, max_error, rms_error,
     padded) = cur.unpack(_HEAD_FIXED.format[1:], "fixed header")
    wavelet = name[:name_len].decode("ascii", errors="replace")
    grid = wavelet == GRID and major >= 2
    if not grid and wavelet not in pywt.wavelist(kind="discrete"):
        raise cur.fail(f"unknown wavelet {wavelet!r}")
    wanted = n_frames if grid else -(-n_frames // (1 << levels)) * (1 << levels) if n_frames else 0
    if levels > 30 or padded != wanted:
        raise cur.fail("inconsistent frame count, padding and decomposition depth")
    if major >= 3:
        topo = _unpack_topology(cur, n, m, n_pieces, n_fields)
        bits = np.cumsum(np.cumsum(unpack_ints(cur, n_frames, "times")))
        times = bits.astype("<i8").view("<f8")
    else:
        topo, times = unpack_topology_and_times(cur, n, m, n_pieces, n_fields, n_frames)
    (flag,) = cur.unpack("B", "coded-vertex flag")
    if flag > (2 if major >= 3 else 1):
        raise cur.fail(f"unknown coded-vertex flag {flag}")
    coded = np.flatnonzero(topo.survivor == np.arange(n)) if flag == 1 else np.arange(n)
    if len(coded) != n_coded:
        raise cur.fail("coded vertex count does not match the survivor map")
    steps = cur.array("<f8", (levels + 1,), "band steps")
    if not np.all(np.isfinite(steps) & (steps > 0)):
        raise cur.fail("band steps must be positive")
    (trend_step,) = (steps[0],) if grid else cur.unpack("d", "trend step")
    if not (math.isfinite(trend_step) and trend_step > 0):
        raise cur.fail("trend step must be positive")
    needed = levels + 3 + (1 if n_fields else 0)
    if n_chunks != needed:
        raise cur.fail(f"stream declares {n_chunks} chunks; {levels} levels need {needed}")
    header = WvtHeader(topo, times, coded, wavelet, levels, padded, steps, tolerance, max_error, rms_error,
                       np.zeros((n_coded, 2, 3), np.int64), trend_step, n_chunks, flag == 2)
    pred = header.predictors()
    if grid:
        return replace(header, pred=pred)
    if major >= 3:
        (size,) = cur.unpack("I", "trend ends size")
        ends_cur = Cursor(cur.take(size, "trend ends"), path, "HEAD chunk trend ends")
        return replace(header, ends=decode_coded_band(ends_cur, 2, pred, None).transpose(1, 0, 2), pred=pred)
    return replace(header, ends=unpack_trend_ends(cur, n_coded, pred), pred=pred)
