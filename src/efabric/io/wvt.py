"""The .wvt compressed animation: temporal coding per vertex coordinate with a guaranteed max error.

Two codecs (docs/compression.md); the encoder keeps the smaller stream. Wavelet: subtract each
vertex's straight line from its first to its last position, zero-pad in time to a multiple of 2^L,
take an L-level orthogonal periodised DWT along time (PyWavelets), quantise each band uniformly,
range-code each band with context modelling (efabric.io.range_coding) as its own chunk (coarse to
fine), then add a sparse residual chunk that moves every vertex still farther than the tolerance onto
a grid fine enough to bring it inside. Grid: positions on a grid of 2 tol / sqrt(3), hierarchical
temporal prediction (efabric.io.temporal_prediction), one chunk per level. The encoder decodes its own
output and checks the maximum Euclidean vertex error before returning. Any prefix of whole chunks
decodes. Versions 1 and 2 (zstd on byte planes instead of the range coder) and 3 (no group
decisions) still decode. decode() runs the band decoders and the inverse DWT in threads.
"""

from __future__ import annotations

import math
import struct
import warnings
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numba
import numpy as np
import pywt
import zstandard
from numba import njit

from efabric.errors import FormatError
from efabric.io.animation import Animation, Topology, max_vertex_error, rms_vertex_error
from efabric.io.mesh_prediction import Predictors, predictors, reconstruct, residuals
from efabric.io.outputs import atomic_file
from efabric.io.range_coding import decode_band, decode_corrections, encode_band, encode_corrections
from efabric.io.temporal_prediction import depth_for, forward, inverse, level_frames
from efabric.io.trj import Cursor, checked_topology, pack_names, unpack_names, unpack_topology
from efabric.io.wavelet_synthesis import synthesis_plan, synthesise

MAGIC = b"\x89EFWVT\r\n"
VERSION = 4  # 2 added the grid codec, 3 the range coder, 4 group flags; versions 1-3 decode unchanged
GRID = "grid"  # codec name in place of a wavelet: grid positions + hierarchical temporal prediction
_PREAMBLE = struct.Struct("<8sHHI")  # magic, major, minor, number of chunks
_CHUNK = struct.Struct("<4sIII")  # tag, index, payload bytes, CRC-32 of the payload
_HEAD_FIXED = struct.Struct("<IIIIIIBB16sdddI")
_ERRORS_AT = struct.calcsize("<IIIIIIBB16sd")  # offset of (max error, rms error) in HEAD
_HEAD, _BAND, _RESIDUAL, _FIELDS, _LEVEL = b"HEAD", b"BAND", b"RESD", b"FLDS", b"LEVL"
_RANGE_CODED = (_BAND, _LEVEL, _RESIDUAL)  # from version 3 stored as they are, without zstd
_MAX_HEAD = 1 << 30
_SEARCH_FACTORS = (0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
_DEAD_ZONE = 0.6  # coefficients below 0.6 steps quantise to zero (rounding would be 0.5)
_SPARSE = 0.5  # fraction of all-zero vertices from which a band also tries all-zero-vertex decisions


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


@dataclass(frozen=True)
class Decoded:
    """A decoded .wvt: the animation plus how much of the stream it used."""

    animation: Animation
    header: WvtHeader
    chunks_read: int
    complete: bool


# ---------------------------------------------------------------- integer packing


def _pack_ints(q: np.ndarray) -> bytes:
    """Zigzag to unsigned, narrowest width, byte planes shuffled: one width byte + the planes."""
    z = (q.astype(np.int64) << 1) ^ (q.astype(np.int64) >> 63)
    top = int(z.max()) if z.size else 0
    width = 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4 if top < 1 << 32 else 8
    planes = np.ascontiguousarray(z.reshape(-1), dtype=f"<u{width}").view(np.uint8).reshape(-1, width).T
    return bytes([width]) + np.ascontiguousarray(planes).tobytes()


def _unpack_ints(cur: Cursor, count: int, item: str) -> np.ndarray:
    (width,) = cur.unpack("B", f"{item} width")
    if width not in (1, 2, 4, 8):
        raise cur.fail(f"{item} has invalid integer width {width}")
    return _unzigzag(np.frombuffer(cur.take(width * count, item), np.uint8), width, count)


@njit(cache=True)
def _unzigzag_at(planes, width, count, i):  # pragma: no cover - compiled
    z = np.uint64(0)
    for w in range(width):
        z |= np.uint64(planes[w * count + i]) << np.uint64(8 * w)
    return np.int64(z >> np.uint64(1)) ^ -np.int64(z & np.uint64(1))


@njit(cache=True)
def _unzigzag(planes, width, count):  # pragma: no cover - compiled
    out = np.empty(count, np.int64)
    if width == 1:
        for i in range(count):
            u = np.int64(planes[i])
            out[i] = (u >> 1) ^ -(u & 1)
    elif width == 2:
        for i in range(count):
            u = np.int64(planes[i]) | (np.int64(planes[count + i]) << 8)
            out[i] = (u >> 1) ^ -(u & 1)
    else:
        for i in range(count):
            out[i] = _unzigzag_at(planes, width, count, i)
    return out


def _shuffled_floats(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(np.asarray(a, "<f4").view(np.uint8).reshape(-1, 4).T).tobytes()


def _unshuffled_floats(cur: Cursor, count: int, item: str) -> np.ndarray:
    planes = cur.array("u1", (4, count), item)
    return np.ascontiguousarray(planes.T).view("<f4").reshape(count)


# ---------------------------------------------------------------- the transform


def _levels_for(n_frames: int, wavelet: str, max_levels: int) -> tuple[int, int]:
    """Decomposition depth and zero-padded length (a multiple of 2^levels)."""
    dec_len = pywt.Wavelet(wavelet).dec_len
    levels = max(0, min(max_levels, pywt.dwt_max_level(n_frames, dec_len))) if n_frames > 1 else 0
    return levels, -(-n_frames // (1 << levels)) * (1 << levels)


def _code_band(q: np.ndarray, pred: Predictors, layouts: tuple[int, ...] = (0, 1)) -> bytes:
    """Band (length, n_coded, 3) ints -> a flags byte + the range-coded values, the smallest of the
    layouts (flag values) tried. Flag bit 0: parallelogram residuals over the mesh instead of the values;
    bit 1: then differences from the previous sample (worth trying on the approximation band); bit 2
    (tried when at least half the vertices are all zero): all-zero-vertex decisions; bit 3 (version 4,
    with bit 2): a decision per group of vertices before them."""
    coded = []
    for flags in layouts:
        r = residuals(q.transpose(1, 0, 2), pred).transpose(1, 0, 2) if flags & 1 else q
        r = np.diff(r, axis=0, prepend=0) if flags & 2 else r
        sparse = r.size > 0 and np.mean(~r.any(axis=2)) >= _SPARSE
        for vertex, groups in ((False, False), (True, False), (True, True)) if sparse else ((False, False),):
            coded.append(bytes([flags | 4 * vertex | 8 * groups]) + encode_band(r, pred, vertex, groups))
    return min(coded, key=len)


def _downhill(size_at, factors: tuple[float, ...], start: float) -> float:
    """The factor with the smallest size_at(factor), walking from start towards smaller sizes (the size
    is unimodal in the quantiser step in practice); each factor is tried at most once."""
    sizes: dict[int, int] = {}

    def at(i: int) -> int:
        if i not in sizes:
            sizes[i] = size_at(factors[i])
        return sizes[i]

    i = factors.index(start)
    for direction in (1, -1):
        while 0 <= i + direction < len(factors) and at(i + direction) < at(i):
            i += direction
    return factors[i]


def _decode_coded_band(cur: Cursor, length: int, pred: Predictors, step: float | None,
                       out: np.ndarray | None = None) -> np.ndarray:
    """Inverse of _code_band: integers (length, n_coded, 3), or with a step the dequantised
    coefficients (length, 3 n_coded) float32, written into out when given."""
    (flags,) = cur.unpack("B", "band flags")
    if flags > 15 or flags & 12 == 8:
        raise cur.fail(f"unknown band flags {flags}")
    got = decode_band(bytes(cur.take(len(cur.data) - cur.pos, "coefficients")), length, pred,
                      bool(flags & 1), bool(flags & 2), bool(flags & 4), step, out, bool(flags & 8))
    if got is None:
        raise cur.fail("coefficients are damaged")
    return got


def _unpack_band(cur: Cursor, length: int, pred: Predictors, step: float | None, spatial: bool = True,
                 trajectory_major: bool = False) -> np.ndarray:
    """Version 1 and 2 bands: zigzag byte planes of [parallelogram residuals over the mesh], laid out
    coordinate-major (3, length, n_coded) or trajectory-major (n_coded, 3, length) -> integers
    (length, n_coded, 3), or with a step the dequantised coefficients (length, 3 n_coded) float32."""
    n = len(pred.order)
    (width,) = cur.unpack("B", "coefficient width")
    if width not in (1, 2, 4, 8):
        raise cur.fail(f"coefficients have invalid integer width {width}")
    planes = np.frombuffer(cur.take(width * 3 * length * n, "coefficients"), np.uint8)
    ints = np.empty((0, 0, 0) if step else (length, n, 3), np.int64)
    floats = np.empty((length, 3 * n) if step else (0, 0), np.float32)
    _unpack_predicted(planes, width, length, pred.order, pred.a, pred.b, pred.c, spatial, trajectory_major,
                      np.float32(step or 0.0), ints, floats)
    return floats if step else ints


@njit(cache=True)
def _unpack_predicted(planes, width, length, order, a, b, c, spatial, trajectory_major, step, ints,
                      floats):  # pragma: no cover - compiled
    """Unzigzag the byte planes and undo the parallelogram prediction frame by frame, into ints
    (length, n, 3) when it is not empty, else into floats (length, 3 n) scaled by the step."""
    n = len(order)
    count = 3 * length * n
    z = _unzigzag(planes, width, count)
    if not spatial:
        a = b = c = np.full(n, n, np.int64)
    work = np.zeros((n + 1, 3), np.int64)  # row n stays zero: the "no predictor" vertex
    keep = ints.size > 0
    for j in range(length):
        for v in order:
            av, bv, cv = a[v], b[v], c[v]
            for i in range(3):
                k = (v * 3 + i) * length + j if trajectory_major else (i * length + j) * n + v
                q = z[k] + work[av, i] + work[bv, i] - work[cv, i]
                work[v, i] = q
                if keep:
                    ints[j, v, i] = q
                else:
                    floats[j, 3 * v + i] = np.float32(q) * step


def _coefficients(header: WvtHeader, bands: list[np.ndarray], steps: np.ndarray) -> np.ndarray:
    """Integer bands (length, n, 3) -> the float32 coefficient array (padded frames, 3 n), bands stacked
    coarse to fine as the decoder fills it."""
    return np.concatenate([(q.astype(np.float32) * np.float32(s)).reshape(len(q), -1)
                           for q, s in zip(bands, steps, strict=True)])


def _synthesise(header: WvtHeader, coef: np.ndarray, threads: int = 1) -> np.ndarray:
    """Frames (F, n_coded, 3) float32 from the coefficient array (padded frames, 3 n_coded)."""
    start, change = header.trend_line()
    plan = synthesis_plan(header.wavelet, header.levels, header.padded_frames)
    frames = synthesise(coef, plan, start, change, header.n_frames, threads)
    return _absolute(header, frames.reshape(header.n_frames, -1, 3))


def _grid_frames(header: WvtHeader, levels: list[np.ndarray | None]) -> np.ndarray:
    """Grid codec: integer level residuals -> frames (F, n_coded, 3) float32."""
    q = inverse(levels, header.n_frames, header.levels, (len(header.coded), 3))
    return _absolute(header, (q * header.band_steps[0]).astype(np.float32))


def _eliminated(header: WvtHeader) -> np.ndarray:
    return np.flatnonzero(header.topology.survivor != np.arange(header.topology.n_vertices))


def _relative(header: WvtHeader, x: np.ndarray) -> np.ndarray:
    """What the codecs transform: in relative mode eliminated particles become offsets from survivors."""
    if not header.relative:
        return x
    e = _eliminated(header)
    out = x.copy()
    out[:, e] -= x[:, header.topology.survivor[e]]
    return out


def _absolute(header: WvtHeader, frames: np.ndarray) -> np.ndarray:
    """Inverse of _relative, in place."""
    if header.relative:
        e = _eliminated(header)
        frames[:, e] += frames[:, header.topology.survivor[e]]
    return frames


def _apply_residual(frames: np.ndarray, flat: np.ndarray, values: np.ndarray, grid: float) -> None:
    view = frames.reshape(-1, 3)
    view[flat] += values.astype(np.float32) * np.float32(grid)


def _expand(header: WvtHeader, frames: np.ndarray) -> np.ndarray:
    """Coded vertices -> all vertices, eliminated seam particles copying their survivors."""
    if len(header.coded) == header.topology.n_vertices:
        return frames
    slot = np.full(header.topology.n_vertices, -1, np.int64)
    slot[header.coded] = np.arange(len(header.coded))
    return frames[:, slot[header.topology.survivor]]


# ---------------------------------------------------------------- writing


def _chunk(tag: bytes, index: int, raw: bytes, level: int) -> bytes:
    payload = raw if tag in _RANGE_CODED else zstandard.ZstdCompressor(level=level).compress(raw)
    return _CHUNK.pack(tag, index, len(payload), zlib.crc32(payload)) + payload


def _head_raw(h: WvtHeader) -> bytes:
    topo = h.topology
    name = h.wavelet.encode("ascii")
    fixed = _HEAD_FIXED.pack(
        topo.n_vertices, topo.n_triangles, len(topo.piece_names), len(topo.fields), h.n_frames,
        len(h.coded), h.levels, len(name), name.ljust(16, b"\0"), h.tolerance, h.max_error, h.rms_error,
        h.padded_frames)
    flag = 2 if h.relative else 0 if len(h.coded) == topo.n_vertices else 1
    times = np.diff(np.asarray(h.times, "<f8").view(np.int64), 2, prepend=[0, 0])  # bit patterns, exact
    parts = [fixed, _pack_topology(topo), _pack_ints(times), bytes([flag]),
             np.asarray(h.band_steps, "<f8").tobytes()]
    if not h.grid:
        ends = _code_band(h.ends.transpose(1, 0, 2), h.predictors())
        parts += [struct.pack("<dI", h.trend_step, len(ends)), ends]
    return b"".join(parts)


def _pack_topology(topo: Topology) -> bytes:
    """Version 3 topology: names, triangle indices as differences from the previous index, pieces,
    survivor offsets, UV byte planes (u then v); zstd finds the regularities."""
    return b"".join([pack_names(topo), _pack_ints(np.diff(topo.triangles.reshape(-1), prepend=0)),
                     _pack_ints(topo.piece), _pack_ints(topo.survivor - np.arange(topo.n_vertices)),
                     _shuffled_floats(np.ascontiguousarray(topo.uv.T))])


def _unpack_topology(cur: Cursor, n: int, m: int, n_pieces: int, n_fields: int) -> Topology:
    names = unpack_names(cur, n_pieces, n_fields)
    tris = np.cumsum(_unpack_ints(cur, 3 * m, "triangles")).reshape(m, 3)
    piece = _unpack_ints(cur, n, "piece of each vertex")
    survivor = _unpack_ints(cur, n, "survivor map") + np.arange(n)
    uv = _unshuffled_floats(cur, 2 * n, "uv").reshape(2, n).T.copy()
    return checked_topology(cur, tris, piece, uv, survivor, names)


def _fields_raw(anim: Animation) -> bytes:
    return b"".join(_shuffled_floats(anim.fields[name]) for name in anim.topology.fields)


def _coded_vertices(anim: Animation) -> tuple[np.ndarray, bool]:
    """Survivors only when every eliminated particle really sits on its survivor; else every vertex, and
    whether eliminated particles are coded relative to their survivors (they merge during the run)."""
    survivor = anim.topology.survivor
    roots = np.flatnonzero(survivor == np.arange(anim.n_vertices))
    if len(roots) < anim.n_vertices and np.array_equal(anim.positions, anim.positions[:, survivor]):
        return roots, False
    return np.arange(anim.n_vertices), len(roots) < anim.n_vertices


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
    coded, relative = _coded_vertices(anim)
    x = anim.positions[:, coded]
    header = WvtHeader(anim.topology, np.asarray(anim.times, np.float64), coded, wavelet, 0, anim.n_frames,
                       np.ones(1), tolerance, 0.0, 0.0, np.zeros((len(coded), 2, 3), np.int64), 1.0, 0,
                       relative)
    header = replace(header, pred=header.predictors())
    streams = []
    if codec != GRID:
        streams.append(_encode_wavelet(anim, header, x, max_levels, level))
    if codec != "wavelet":
        streams.append(_encode_grid(anim, header, x, max_levels, level))
    streams = [data for data in streams if data is not None]
    if not streams:  # float32 output cannot resolve a grid this fine
        raise RuntimeError(f"internal error: the grid codec misses tolerance {tolerance}")
    return min(streams, key=len)


def _verified(anim: Animation, data: bytes, level: int) -> bytes | None:
    """The stream with its measured errors stamped in, or None when the real decoder misses the bound."""
    decoded = decode(data).animation.positions
    achieved = max_vertex_error(decoded, anim.positions)
    if achieved > read_header(data).tolerance:
        return None
    return _restamp(data, achieved, rms_vertex_error(decoded, anim.positions), level)


def _encode_wavelet(anim: Animation, header: WvtHeader, x: np.ndarray, max_levels: int, level: int) -> bytes:
    """Wavelet codec: step search at zstd level 3, then the winner at `level`, checked by decoding."""
    f, tolerance = anim.n_frames, header.tolerance
    levels, padded = _levels_for(f, header.wavelet, max_levels)
    trend_step = tolerance / 4
    target = _relative(header, x)
    ends = (np.rint(target[[0, -1]].astype(np.float64) / trend_step).astype(np.int64).transpose(1, 0, 2) if f
            else header.ends)
    header = replace(header, levels=levels, padded_frames=padded, band_steps=np.ones(levels + 1), ends=ends,
                     trend_step=trend_step)
    signal = np.zeros((padded, len(header.coded), 3), np.float32)
    signal[:f] = target - header.trend().reshape(f, len(header.coded), 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        coeffs = (pywt.wavedec(signal, header.wavelet, mode="periodization", level=levels, axis=0)
                  if levels else [signal])
    _, layouts = _encode_with_step(anim, header, coeffs, x, tolerance, level=3)  # each band's layout
    best = tolerance * _downhill(
        lambda k: len(_encode_with_step(anim, header, coeffs, x, tolerance * k, level=3, layouts=layouts)[0]),
        _SEARCH_FACTORS, 1.0)
    for margin in (1e-3, 1e-2, 1e-1):  # tighten the residual layer until the real decoder meets the bound
        data, _ = _encode_with_step(anim, header, coeffs, x, best, level=level, margin=margin)
        data = _verified(anim, data, level)
        if data is not None:
            return data
    raise RuntimeError(f"internal error: decoded max error exceeds tolerance {tolerance}")


def _encode_with_step(anim: Animation, header: WvtHeader, coeffs: list[np.ndarray], x: np.ndarray,
                      step: float, *, level: int, margin: float = 1e-3,
                      layouts: list[tuple[int, ...]] | None = None) -> tuple[bytes, list[tuple[int, ...]]]:
    """The whole stream for one quantiser step: bands, then the residual that enforces the tolerance;
    and the layout each band chose (from `layouts`, default all: temporal ones for the approximation)."""
    steps = np.full(header.levels + 1, step)
    bands = [(np.sign(c) * np.floor(np.abs(c) / step + (1.0 - _DEAD_ZONE))).astype(np.int64) for c in coeffs]
    header = replace(header, band_steps=steps)
    approx = _synthesise(header, _coefficients(header, bands, steps))
    layouts = layouts or [(0, 1, 2, 3)] + [(0, 1)] * header.levels
    coded = [_code_band(q, header.pred, tried) for q, tried in zip(bands, layouts, strict=True)]
    chunks = [_chunk(_BAND, j, raw, level) for j, raw in enumerate(coded)]
    chunks.append(_chunk(_RESIDUAL, 0, _residual_layer(approx, x, header.tolerance * (1.0 - margin),
                                                       header.pred), level))
    return _stream(anim, header, chunks, level), [(raw[0] & 3,) for raw in coded]


def _residual_layer(approx: np.ndarray, x: np.ndarray, limit: float, pred: Predictors) -> bytes:
    """RESD payload: every (frame, vertex) of approx farther than limit from x, moved onto a grid of
    2 limit / sqrt(3) around x (so within limit); count, grid, a flags byte (bit 0: group decisions,
    whichever is smaller), then the range-coded corrections."""
    miss = np.einsum("...i,...i->...", approx - x, approx - x, dtype=np.float64)
    flat = np.flatnonzero(miss.reshape(-1) > limit * limit)
    grid = 2.0 * limit / math.sqrt(3.0)
    err = (x.reshape(-1, 3)[flat].astype(np.float64) - approx.reshape(-1, 3)[flat])
    values = np.rint(err / grid).astype(np.int64)
    coded = [bytes([groups]) + encode_corrections(flat, values, len(x), pred, groups) for groups in (1, 0)]
    return struct.pack("<Id", len(flat), grid) + min(coded, key=len)


def _stream(anim: Animation, header: WvtHeader, chunks: list[bytes], level: int) -> bytes:
    """Preamble + HEAD + the codec's chunks + the fields chunk."""
    if anim.topology.fields:
        chunks = [*chunks, _chunk(_FIELDS, 0, _fields_raw(anim), level)]
    header = replace(header, n_chunks=len(chunks) + 1)
    head = _chunk(_HEAD, 0, _head_raw(header), level)
    return _PREAMBLE.pack(MAGIC, VERSION, 0, len(chunks) + 1) + head + b"".join(chunks)


_GRID_SCALES = (1.0, 1.1, 1.2, 1.3, 1.45)  # grid coarsening factors tried (1: no residuals needed)


def _encode_grid(anim: Animation, header: WvtHeader, x: np.ndarray, max_levels: int,
                 level: int) -> bytes | None:
    """Grid codec: positions on a grid of k 2 tol / sqrt(3), hierarchical temporal prediction, and the
    residual layer for the few vertices that a grid coarser than k = 1 leaves beyond the tolerance.
    Depth (at k = 1), then k, and each level's layout are chosen at zstd level 3 (or `level` on small
    animations)."""
    f, tolerance = anim.n_frames, header.tolerance
    trial = level if x.size <= 1 << 18 else 3
    depths = sorted({depth_for(f, k) for k in range(min(2, max_levels), max_levels + 1)})
    if trial != level:  # a large animation: long enough for the deepest levels, spare the search
        depths = depths[-1:]

    def candidate(scale: float, depth: int, lvl: int, margin: float = 1e-3) -> bytes:
        grid = 2.0 * tolerance * (1.0 - margin) * scale / math.sqrt(3.0)
        q = np.rint(_relative(header, x).astype(np.float64) / grid).astype(np.int64)
        h = replace(header, wavelet=GRID, levels=depth, padded_frames=f, band_steps=np.full(depth + 1, grid),
                    trend_step=grid)
        chunks = [_chunk(_LEVEL, j, _code_band(r, h.pred), lvl) for j, r in enumerate(forward(q, depth))]
        approx = _absolute(h, (q * grid).astype(np.float32))  # what _grid_frames decodes
        chunks.append(_chunk(_RESIDUAL, 0, _residual_layer(approx, x, tolerance * (1.0 - margin), h.pred),
                             lvl))
        return _stream(anim, h, chunks, lvl)

    depth = min(depths, key=lambda d: len(candidate(1.0, d, trial)))
    scale = _downhill(lambda k: len(candidate(k, depth, trial)), _GRID_SCALES, 1.0)
    for margin in (1e-3, 1e-2, 1e-1):
        data = _verified(anim, candidate(scale, depth, level, margin), level)
        if data is not None:
            return data
    return None


def _restamp(data: bytes, max_error: float, rms_error: float, level: int) -> bytes:
    """Rewrite the HEAD chunk with the measured errors (the rest of the stream is unchanged)."""
    cur = Cursor(data, None, "stream")
    cur.pos = _PREAMBLE.size
    _tag, _idx, length, _crc = cur.unpack(_CHUNK.format[1:], "chunk")
    end = cur.pos + length
    raw = bytearray(zstandard.ZstdDecompressor().decompress(bytes(data[cur.pos:end])))
    struct.pack_into("<dd", raw, _ERRORS_AT, max_error, rms_error)
    return data[: _PREAMBLE.size] + _chunk(_HEAD, 0, bytes(raw), level) + data[end:]


# ---------------------------------------------------------------- reading


def _chunks(data: bytes | memoryview, path: str | Path | None, partial: bool):
    """Yield (chunk count, major version), then (tag, index, decompressed payload) in order; stops at a
    cut chunk when partial."""
    cur = Cursor(data, path, "preamble")
    magic, major, _minor, n_chunks = cur.unpack(_PREAMBLE.format[1:], "preamble")
    if magic != MAGIC:
        raise cur.fail("not a .wvt file (wrong magic bytes)")
    if major > VERSION:
        raise cur.fail(f"written by a newer .wvt format version {major}; "
                       f"this efabric reads version {VERSION}")
    yield n_chunks, major
    for k in range(n_chunks):
        cur.what = f"chunk {k}"
        if partial and len(data) - cur.pos < _CHUNK.size:
            return
        tag, index, length, crc = cur.unpack(_CHUNK.format[1:], "chunk header")
        if partial and len(data) - cur.pos < length:
            return
        payload = bytes(cur.take(length, "chunk payload"))
        if zlib.crc32(payload) != crc:
            raise cur.fail("checksum mismatch (damaged data)")
        if major >= 3 and tag in _RANGE_CODED:
            yield tag, index, payload
            continue
        try:
            size = zstandard.frame_content_size(payload)
            if size < 0 or size > _MAX_HEAD:
                raise cur.fail("payload has no valid declared size")
            raw = zstandard.ZstdDecompressor().decompress(payload)
        except zstandard.ZstdError as err:
            raise cur.fail(f"payload does not decompress: {err}") from err
        yield tag, index, raw
    if cur.pos != len(data):
        raise cur.fail(f"{len(data) - cur.pos} unexpected bytes after the last chunk")


def _parse_head(raw: bytes, path: str | Path | None, n_chunks: int, major: int) -> WvtHeader:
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
        bits = np.cumsum(np.cumsum(_unpack_ints(cur, n_frames, "times")))
        times = bits.astype("<i8").view("<f8")
    else:
        topo = unpack_topology(cur, n, m, n_pieces, n_fields)
        times = cur.array("<f8", (n_frames,), "times")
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
        return replace(header, ends=_decode_coded_band(ends_cur, 2, pred, None).transpose(1, 0, 2), pred=pred)
    res = _unpack_ints(cur, n_coded * 6, "trend ends").reshape(2, 3, n_coded).transpose(2, 0, 1)
    return replace(header, ends=reconstruct(res, pred), pred=pred)


def decode(data: bytes | memoryview, *, path: str | Path | None = None, partial: bool = False,
           threads: int | None = None) -> Decoded:
    """Decode a .wvt stream. With partial=True a stream cut anywhere after the HEAD chunk decodes
    to the coarser animation its whole chunks describe; otherwise a cut stream is a FormatError.
    The bands (and the columns of the inverse transform) are decoded by `threads` threads (default:
    NUMBA_NUM_THREADS, the number of cores unless set)."""
    threads = numba.config.NUMBA_NUM_THREADS if threads is None else max(1, threads)
    stream = _chunks(data, path, partial)
    n_chunks, major = next(stream)
    header = None
    jobs, slots, payloads = [], [], []  # band and residual decoding, run once every chunk has been checked
    fields: dict[str, np.ndarray] = {}
    read = 0
    for tag, index, raw in stream:
        expected = _expected_chunk(read, header)
        if (tag, index) != expected:
            raise FormatError(f"found chunk {tag!r} {index} where {expected[0]!r} {expected[1]} belongs",
                              path=path, item=f"chunk {read}")
        if header is None:
            header = _parse_head(raw, path, n_chunks, major)
            bands: list[np.ndarray | None] = [None] * (header.levels + 1)
            cols = 3 * len(header.coded)
            coef = None if header.grid else np.zeros((header.padded_frames, cols), np.float32)
        elif tag == _FIELDS:
            cur = Cursor(raw, path, "fields")
            for name in header.topology.fields:
                size = header.topology.field_size(name)
                fields[name] = _unshuffled_floats(cur, header.n_frames * size, name).reshape(-1, size)
        else:
            jobs.append(_chunk_job(header, major, tag, index, raw, path, coef))
            slots.append(index if tag != _RESIDUAL else None)
            payloads.append(raw)
        read += 1
    if header is None:
        raise FormatError("truncated before the end of the HEAD chunk", path=path, item="HEAD chunk")
    residual = None
    for slot, result in zip(slots, _run(jobs, threads, [len(raw) for raw in payloads]), strict=True):
        if slot is None:
            residual = result
        else:
            bands[slot] = result
    frames = _grid_frames(header, bands) if header.grid else _synthesise(header, coef, threads)
    if residual is not None:
        _apply_residual(frames, *residual)
    topo = header.topology
    if len(fields) != len(topo.fields):  # the fields chunk has not arrived
        topo, fields = replace(topo, fields={}), {}
    anim = Animation(topo, header.times, _expand(header, frames), fields)
    return Decoded(anim, header, read, read == header.n_chunks)


def _chunk_job(header: WvtHeader, major: int, tag: bytes, index: int, raw: bytes, path: str | Path | None,
               coef: np.ndarray | None):
    """A callable that decodes one band, level or residual chunk; a wavelet band goes straight into its
    rows of coef (and the callable returns None), a grid level or the residual is returned."""
    pred = header.predictors()
    length = header.band_lengths()[index]
    if tag == _RESIDUAL:
        return lambda: _parse_residual(Cursor(raw, path, "residual"), header, major)
    cur = Cursor(raw, path, f"{'level' if header.grid else 'band'} {index}")
    if header.grid:
        if major >= 3:
            return lambda: _decode_coded_band(cur, length, pred, None)

        def level() -> np.ndarray:
            (flags,) = cur.unpack("B", "layout flags")
            if flags > 3:
                raise cur.fail(f"unknown layout flags {flags}")
            return _unpack_band(cur, length, pred, None, bool(flags & 1), bool(flags & 2))
        return level
    row = sum(header.band_lengths()[:index])
    rows = coef[row:row + length]
    step = header.band_steps[index]
    if major >= 3:
        return lambda: _decode_coded_band(cur, length, pred, step, rows)

    def band() -> None:
        rows[:] = _unpack_band(cur, length, pred, step)
    return band


def _run(jobs: list, threads: int, costs: list[int]) -> list:
    """Each job's result, in order; with threads > 1 the jobs run in a thread pool (the compiled decoders
    release the GIL), the costliest first. The exception of the first failing job in order is raised."""
    if threads <= 1 or len(jobs) <= 1:
        return [job() for job in jobs]
    with ThreadPoolExecutor(min(threads, len(jobs))) as pool:
        futures = {k: pool.submit(jobs[k]) for k in sorted(range(len(jobs)), key=lambda k: -costs[k])}
        return [futures[k].result() for k in range(len(jobs))]


def read_header(data: bytes | memoryview, *, path: str | Path | None = None) -> WvtHeader:
    """Only the HEAD chunk: topology, times and the codec figures."""
    stream = _chunks(data, path, partial=True)
    n_chunks, major = next(stream)
    for tag, _index, raw in stream:
        if tag != _HEAD:
            break
        return _parse_head(raw, path, n_chunks, major)
    raise FormatError("truncated or damaged before the end of the HEAD chunk", path=path, item="HEAD chunk")


def _expected_chunk(read: int, header: WvtHeader | None) -> tuple[bytes, int]:
    if header is None:
        return (_HEAD, 0)
    k = read - 1
    if k <= header.levels:
        return (_LEVEL if header.grid else _BAND, k)
    return (_RESIDUAL, 0) if k == header.levels + 1 else (_FIELDS, 0)


def _parse_residual(cur: Cursor, header: WvtHeader, major: int) -> tuple[np.ndarray, np.ndarray, float]:
    count, grid = cur.unpack("Id", "residual count")
    total = header.n_frames * len(header.coded)
    if count > total or not (math.isfinite(grid) and grid > 0):
        raise cur.fail("residual count or grid out of range")
    if major >= 3:
        (flags,) = cur.unpack("B", "residual flags") if major >= 4 else (0,)
        if flags > 1:
            raise cur.fail(f"unknown residual flags {flags}")
        coded = decode_corrections(bytes(cur.take(len(cur.data) - cur.pos, "corrections")), header.n_frames,
                                   count, header.predictors(), groups=bool(flags))
        if coded is None:
            raise cur.fail("corrections are damaged")
        return *coded, grid
    flat = np.cumsum(_unpack_ints(cur, count, "residual positions"))
    values = _unpack_ints(cur, count * 3, "residual values").reshape(count, 3)
    if count and (flat[0] < 0 or flat[-1] >= total or np.any(np.diff(flat) <= 0)):
        raise cur.fail("residual positions are not increasing within the animation")
    return flat, values, grid


def read_wvt(path: str | Path, *, partial: bool = False, threads: int | None = None) -> Decoded:
    """Read and decode a .wvt file (threads as in decode)."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise FormatError(f"cannot read: {err.strerror}", path=path) from err
    return decode(data, path=path, partial=partial, threads=threads)


def write_wvt(path: str | Path, data: bytes) -> None:
    """Write encoded bytes; the file appears complete or not at all."""
    with atomic_file(path) as fh:
        fh.write(data)


def chunk_boundaries(data: bytes) -> list[int]:
    """Byte offsets at which each chunk ends: the prefixes a progressive client can decode."""
    cur = Cursor(data, None, "stream")
    *_, n_chunks = cur.unpack(_PREAMBLE.format[1:], "preamble")
    ends = []
    for _ in range(n_chunks):
        *_, length, _crc = cur.unpack(_CHUNK.format[1:], "chunk header")
        cur.take(length, "chunk payload")
        ends.append(cur.pos)
    return ends


def is_wvt(head: bytes) -> bool:
    """Whether the first bytes of a file are the .wvt magic."""
    return head[: len(MAGIC)] == MAGIC
