"""The .wvt container: preamble, checksummed chunks (zstd or range-coded payloads) in a fixed order,
written and read; byte layout in docs/formats.md."""

from __future__ import annotations

import struct
import zlib
from dataclasses import replace
from pathlib import Path

import zstandard

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file
from efabric.io.trj import Cursor
from efabric.io.wvt.header import ERRORS_AT, WvtHeader, head_raw
from efabric.io.wvt.packing import shuffled_floats

MAGIC = b"\x89EFWVT\r\n"
VERSION = 4  # versions 1-3 still decode (docs/formats.md)
PREAMBLE = struct.Struct("<8sHHI")  # magic, major, minor, number of chunks
CHUNK = struct.Struct("<4sIII")  # tag, index, payload bytes, CRC-32 of the payload
HEAD, BAND, RESIDUAL, FIELDS, LEVEL = b"HEAD", b"BAND", b"RESD", b"FLDS", b"LEVL"
_RANGE_CODED = (BAND, LEVEL, RESIDUAL)  # from version 3 stored as they are, without zstd
_MAX_HEAD = 1 << 30


def chunk(tag: bytes, index: int, raw: bytes, level: int) -> bytes:
    """One chunk: its header, then the payload (zstd at `level` unless range-coded)."""
    payload = raw if tag in _RANGE_CODED else zstandard.ZstdCompressor(level=level).compress(raw)
    return CHUNK.pack(tag, index, len(payload), zlib.crc32(payload)) + payload


def stream(anim: Animation, header: WvtHeader, chunks: list[bytes], level: int) -> bytes:
    """Preamble + HEAD + the codec's chunks + the fields chunk."""
    if anim.topology.fields:
        fields = b"".join(shuffled_floats(anim.fields[name]) for name in anim.topology.fields)
        chunks = [*chunks, chunk(FIELDS, 0, fields, level)]
    header = replace(header, n_chunks=len(chunks) + 1)
    head = chunk(HEAD, 0, head_raw(header), level)
    return PREAMBLE.pack(MAGIC, VERSION, 0, len(chunks) + 1) + head + b"".join(chunks)


def restamp(data: bytes, max_error: float, rms_error: float, level: int) -> bytes:
    """Rewrite the HEAD chunk with the measured errors (the rest of the stream is unchanged)."""
    cur = Cursor(data, None, "stream")
    cur.pos = PREAMBLE.size
    _tag, _idx, length, _crc = cur.unpack(CHUNK.format[1:], "chunk")
    end = cur.pos + length
    raw = bytearray(zstandard.ZstdDecompressor().decompress(bytes(data[cur.pos:end])))
    struct.pack_into("<dd", raw, ERRORS_AT, max_error, rms_error)
    return data[: PREAMBLE.size] + chunk(HEAD, 0, bytes(raw), level) + data[end:]


def read_chunks(data: bytes | memoryview, path: str | Path | None, partial: bool):
    """Yield (chunk count, major version), then (tag, index, decompressed payload) in order; stops at a
    cut chunk when partial."""
    cur = Cursor(data, path, "preamble")
    magic, major, _minor, n_chunks = cur.unpack(PREAMBLE.format[1:], "preamble")
    if magic != MAGIC:
        raise cur.fail("not a .wvt file (wrong magic bytes)")
    if major > VERSION:
        raise cur.fail(f"written by a newer .wvt format version {major}; "
                       f"this efabric reads version {VERSION}")
    yield n_chunks, major
    for k in range(n_chunks):
        cur.what = f"chunk {k}"
        if partial and len(data) - cur.pos < CHUNK.size:
            return
        tag, index, length, crc = cur.unpack(CHUNK.format[1:], "chunk header")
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


def expected_chunk(read: int, header: WvtHeader | None) -> tuple[bytes, int]:
    """(tag, index) of chunk number `read`: HEAD, the bands or levels, RESD, FLDS."""
    if header is None:
        return (HEAD, 0)
    k = read - 1
    if k <= header.levels:
        return (LEVEL if header.grid else BAND, k)
    return (RESIDUAL, 0) if k == header.levels + 1 else (FIELDS, 0)


def chunk_boundaries(data: bytes) -> list[int]:
    """Byte offsets at which each chunk ends: the prefixes a progressive client can decode."""
    cur = Cursor(data, None, "stream")
    *_, n_chunks = cur.unpack(PREAMBLE.format[1:], "preamble")
    ends = []
    for _ in range(n_chunks):
        *_, length, _crc = cur.unpack(CHUNK.format[1:], "chunk header")
        cur.take(length, "chunk payload")
        ends.append(cur.pos)
    return ends


def is_wvt(head: bytes) -> bool:
    """Whether the first bytes of a file are the .wvt magic."""
    return head[: len(MAGIC)] == MAGIC


def write_wvt(path: str | Path, data: bytes) -> None:
    """Write encoded bytes; the file appears complete or not at all."""
    with atomic_file(path) as fh:
        fh.write(data)
