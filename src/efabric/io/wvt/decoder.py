"""decode(): the chunks checked in order, then the band, level and residual payloads decoded in threads
(the compiled decoders release the GIL), the frames synthesised and expanded to every vertex."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numba
import numpy as np

from efabric.errors import FormatError
from efabric.io.animation import Animation
from efabric.io.trj import Cursor
from efabric.io.wvt.bands import decode_coded_band
from efabric.io.wvt.container import FIELDS, HEAD, RESIDUAL, expected_chunk, read_chunks
from efabric.io.wvt.grid_codec import grid_frames
from efabric.io.wvt.header import WvtHeader, parse_head
from efabric.io.wvt.legacy import unpack_band, unpack_level
from efabric.io.wvt.packing import unshuffled_floats
from efabric.io.wvt.residual import apply_residual, parse_residual
from efabric.io.wvt.survivors import expand
from efabric.io.wvt.wavelet_codec import wavelet_frames


@dataclass(frozen=True)
class Decoded:
    """A decoded .wvt: the animation plus how much of the stream it used."""

    animation: Animation
    header: WvtHeader
    chunks_read: int
    complete: bool


def decode(data: bytes | memoryview, *, path: str | Path | None = None, partial: bool = False,
           threads: int | None = None) -> Decoded:
    """Decode a .wvt stream. With partial=True a stream cut anywhere after the HEAD chunk decodes
    to the coarser animation its whole chunks describe; otherwise a cut stream is a FormatError.
    The bands (and the columns of the inverse transform) are decoded by `threads` threads (default:
    NUMBA_NUM_THREADS, the number of cores unless set)."""
    threads = numba.config.NUMBA_NUM_THREADS if threads is None else max(1, threads)
    stream = read_chunks(data, path, partial)
    n_chunks, major = next(stream)
    header = None
    jobs, slots, payloads = [], [], []  # band and residual decoding, run once every chunk has been checked
    fields: dict[str, np.ndarray] = {}
    read = 0
    for tag, index, raw in stream:
        expected = expected_chunk(read, header)
        if (tag, index) != expected:
            raise FormatError(f"found chunk {tag!r} {index} where {expected[0]!r} {expected[1]} belongs",
                              path=path, item=f"chunk {read}")
        if header is None:
            header = parse_head(raw, path, n_chunks, major)
            bands: list[np.ndarray | None] = [None] * (header.levels + 1)
            cols = 3 * len(header.coded)
            coef = None if header.grid else np.zeros((header.padded_frames, cols), np.float32)
        elif tag == FIELDS:
            cur = Cursor(raw, path, "fields")
            for name in header.topology.fields:
                size = header.topology.field_size(name)
                fields[name] = unshuffled_floats(cur, header.n_frames * size, name).reshape(-1, size)
        else:
            jobs.append(_chunk_job(header, major, tag, index, raw, path, coef))
            slots.append(index if tag != RESIDUAL else None)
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
    frames = grid_frames(header, bands) if header.grid else wavelet_frames(header, coef, threads)
    if residual is not None:
        apply_residual(frames, *residual)
    topo = header.topology
    if len(fields) != len(topo.fields):  # the fields chunk has not arrived
        topo, fields = replace(topo, fields={}), {}
    anim = Animation(topo, header.times, expand(header, frames), fields)
    return Decoded(anim, header, read, read == header.n_chunks)


def _chunk_job(header: WvtHeader, major: int, tag: bytes, index: int, raw: bytes, path: str | Path | None,
               coef: np.ndarray | None):
    """A callable that decodes one band, level or residual chunk; a wavelet band goes straight into its
    rows of coef (and the callable returns None), a grid level or the residual is returned."""
    pred = header.predictors()
    length = header.band_lengths()[index]
    if tag == RESIDUAL:
        return lambda: parse_residual(Cursor(raw, path, "residual"), header, major)
    cur = Cursor(raw, path, f"{'level' if header.grid else 'band'} {index}")
    if header.grid:
        if major >= 3:
            return lambda: decode_coded_band(cur, length, pred, None)
        return lambda: unpack_level(cur, length, pred)
    row = sum(header.band_lengths()[:index])
    rows = coef[row:row + length]
    step = header.band_steps[index]
    if major >= 3:
        return lambda: decode_coded_band(cur, length, pred, step, rows)

    def band() -> None:
        rows[:] = unpack_band(cur, length, pred, step)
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
    stream = read_chunks(data, path, partial=True)
    n_chunks, major = next(stream)
    for tag, _index, raw in stream:
        if tag != HEAD:
            break
        return parse_head(raw, path, n_chunks, major)
    raise FormatError("truncated or damaged before the end of the HEAD chunk", path=path, item="HEAD chunk")


def read_wvt(path: str | Path, *, partial: bool = False, threads: int | None = None) -> Decoded:
    """Read and decode a .wvt file (threads as in decode)."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise FormatError(f"cannot read: {err.strerror}", path=path) from err
    return decode(data, path=path, partial=partial, threads=threads)
