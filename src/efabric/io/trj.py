"""The .trj trajectory file: versioned little-endian binary, written frame by frame, read by memory map.

Layout (docs/formats.md, ".trj trajectory"): a checksummed header holding the topology, then one
fixed-size record per frame (time, float32 positions, field values, CRC-32). The frame count follows
from the file size, so a file cut short by a crash still yields every frame written before it.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from efabric.errors import FormatError
from efabric.io.animation import FIELD_LOCATIONS, Animation, Topology
from efabric.io.outputs import atomic_file

MAGIC = b"\x89EFTRJ\r\n"
VERSION = 1
_FIXED = struct.Struct("<8sHHIIIIII")  # magic, major, minor, header bytes, n, m, pieces, fields, record bytes
_ALIGN = 16


class Cursor:
    """Bounds-checked reading of little-endian values from a byte buffer; problems become FormatError."""

    def __init__(self, data: bytes | memoryview, path: str | Path | None, what: str):
        self.data = memoryview(data)
        self.pos = 0
        self.path = path
        self.what = what

    def fail(self, problem: str) -> FormatError:
        return FormatError(problem, path=self.path, item=self.what)

    def take(self, count: int, item: str) -> memoryview:
        if count < 0 or self.pos + count > len(self.data):
            raise self.fail(f"truncated: {item} needs {count} bytes at offset {self.pos}, "
                            f"only {len(self.data) - self.pos} remain")
        out = self.data[self.pos : self.pos + count]
        self.pos += count
        return out

    def unpack(self, fmt: str, item: str) -> tuple:
        s = struct.Struct("<" + fmt)
        return s.unpack(self.take(s.size, item))

    def array(self, dtype: str, shape: tuple[int, ...], item: str) -> np.ndarray:
        dt = np.dtype(dtype)
        count = int(np.prod(shape, dtype=np.int64))
        return np.frombuffer(self.take(count * dt.itemsize, item), dtype=dt).reshape(shape).copy()

    def text(self, item: str) -> str:
        (length,) = self.unpack("H", item)
        try:
            return bytes(self.take(length, item)).decode("utf-8")
        except UnicodeDecodeError as err:
            raise self.fail(f"{item} is not valid UTF-8") from err


def _text(s: str) -> bytes:
    raw = s.encode("utf-8")
    if len(raw) > 0xFFFF:
        raise ValueError(f"name too long for the file format: {s[:40]!r}...")
    return struct.pack("<H", len(raw)) + raw


def pack_names(topo: Topology) -> bytes:
    """Piece names, then field names with their locations."""
    parts = [_text(name) for name in topo.piece_names]
    parts += [_text(name) + bytes([FIELD_LOCATIONS.index(loc)]) for name, loc in topo.fields.items()]
    return b"".join(parts)


def unpack_names(cur: Cursor, n_pieces: int, n_fields: int) -> tuple[tuple[str, ...], dict[str, str]]:
    """Inverse of pack_names: piece names and field locations."""
    piece_names = tuple(cur.text("piece name") for _ in range(n_pieces))
    fields: dict[str, str] = {}
    for _ in range(n_fields):
        name = cur.text("field name")
        (loc,) = cur.unpack("B", "field location")
        if loc >= len(FIELD_LOCATIONS):
            raise cur.fail(f"field {name!r} has unknown location code {loc}")
        fields[name] = FIELD_LOCATIONS[loc]
    if len(fields) != n_fields:
        raise cur.fail("two fields have the same name")
    return piece_names, fields


def checked_topology(cur: Cursor, tris: np.ndarray, piece: np.ndarray, uv: np.ndarray, survivor: np.ndarray,
                     names: tuple[tuple[str, ...], dict[str, str]]) -> Topology:
    """A Topology from unpacked arrays; an inconsistency is a FormatError naming the file."""
    try:
        return Topology(tris, piece, uv, survivor, *names)
    except ValueError as err:
        raise cur.fail(f"inconsistent topology: {err}") from err


def pack_topology(topo: Topology) -> bytes:
    """Piece names, field names and locations, triangles, piece per vertex, survivors, UVs."""
    parts = [pack_names(topo)]
    parts.append(np.ascontiguousarray(topo.triangles, dtype="<u4").tobytes())
    parts.append(np.ascontiguousarray(topo.piece, dtype="<u4").tobytes())
    parts.append(np.ascontiguousarray(topo.survivor, dtype="<u4").tobytes())
    parts.append(np.ascontiguousarray(topo.uv, dtype="<f4").tobytes())
    return b"".join(parts)


def unpack_topology(cur: Cursor, n: int, m: int, n_pieces: int, n_fields: int) -> Topology:
    """Inverse of pack_topology; every inconsistency is a FormatError naming the file."""
    names = unpack_names(cur, n_pieces, n_fields)
    tris = cur.array("<u4", (m, 3), "triangles").astype(np.int64)
    piece = cur.array("<u4", (n,), "piece of each vertex").astype(np.int64)
    survivor = cur.array("<u4", (n,), "survivor map").astype(np.int64)
    uv = cur.array("<f4", (n, 2), "uv")
    return checked_topology(cur, tris, piece, uv, survivor, names)


def _record_dtype(topo: Topology) -> np.dtype:
    spec: list[tuple] = [("time", "<f8"), ("positions", "<f4", (topo.n_vertices, 3))]
    spec += [(f"field:{name}", "<f4", (topo.field_size(name),)) for name in topo.fields]
    spec.append(("crc", "<u4"))
    return np.dtype(spec)


def _header(topo: Topology) -> bytes:
    body = pack_topology(topo)
    size = _FIXED.size + len(body) + 4
    size += -size % _ALIGN
    rec = _record_dtype(topo).itemsize
    fixed = _FIXED.pack(MAGIC, VERSION, 0, size, topo.n_vertices, topo.n_triangles,
                        len(topo.piece_names), len(topo.fields), rec)
    head = fixed + body
    head += struct.pack("<I", zlib.crc32(head))
    return head + bytes(size - len(head))


def _record(dtype: np.dtype, time: float, positions: np.ndarray, fields: dict[str, np.ndarray]) -> bytes:
    rec = np.zeros(1, dtype=dtype)
    rec["time"] = time
    rec["positions"] = positions
    for name, values in fields.items():
        rec[f"field:{name}"] = np.asarray(values, dtype=np.float32).reshape(-1)
    raw = bytearray(rec.tobytes())
    raw[-4:] = struct.pack("<I", zlib.crc32(raw[:-4]))
    return bytes(raw)


class TrajectoryWriter:
    """Appends frames to a .trj file as a simulation runs; each frame is flushed when written.

    Use as a context manager: `with TrajectoryWriter(path, topology) as w: w.write(t, x)`.
    """

    def __init__(self, path: str | Path, topology: Topology, *, fsync: bool = False):
        self.path = Path(path)
        self.topology = topology
        self._dtype = _record_dtype(topology)
        self._fsync = fsync
        self._last_time = -np.inf
        self.n_frames = 0
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._file.write(_header(topology))
        self._file.flush()

    def write(self, time: float, positions: np.ndarray, fields: dict[str, np.ndarray] | None = None) -> None:
        """Append one frame: time s (increasing), positions (n, 3) m, one array per declared field."""
        if not time > self._last_time:
            raise ValueError(f"frame times must increase: {time} after {self._last_time}")
        fields = fields or {}
        if set(fields) != set(self.topology.fields):
            raise ValueError(f"frame fields {sorted(fields)} differ from {sorted(self.topology.fields)}")
        self._file.write(_record(self._dtype, time, positions, fields))
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._last_time = time
        self.n_frames += 1

    def set_survivor(self, survivor: np.ndarray) -> None:
        """Rewrite the header's survivor map in place (seams merge while frames are written)."""
        topology = replace(self.topology, survivor=np.asarray(survivor, dtype=np.int64))
        head = _header(topology)
        if len(head) != len(_header(self.topology)):
            raise ValueError("a survivor map must keep the vertex count")
        self._file.seek(0)
        self._file.write(head)
        self._file.seek(0, os.SEEK_END)
        self._file.flush()
        self.topology = topology

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_trj(path: str | Path, anim: Animation) -> None:
    """Write a whole animation; the file appears complete or not at all."""
    if anim.n_frames > 1 and not np.all(np.diff(anim.times) > 0):
        raise ValueError("frame times must increase")
    dtype = _record_dtype(anim.topology)
    with atomic_file(path) as fh:
        fh.write(_header(anim.topology))
        for k in range(anim.n_frames):
            fh.write(_record(dtype, float(anim.times[k]), anim.positions[k],
                             {n: v[k] for n, v in anim.fields.items()}))


class TrajectoryReader:
    """Memory-mapped .trj: len() frames, reader[k] positions (n, 3) float32, iteration, times, fields.

    A trailing partial record (a crash mid-frame) is ignored and counted in `trailing_bytes`.
    Each frame's CRC is checked when that frame is read.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            size = self.path.stat().st_size
            with open(self.path, "rb") as fh:
                fixed = fh.read(_FIXED.size)
                cur = Cursor(fixed, self.path, "header")
                magic, major, _minor, hsize, n, m, n_pieces, n_fields, rec = cur.unpack(
                    _FIXED.format[1:], "fixed header")
                if magic != MAGIC:
                    raise cur.fail("not a .trj file (wrong magic bytes)")
                if major > VERSION:
                    raise cur.fail(f"written by a newer .trj format version {major}; "
                                   f"this efabric reads version {VERSION}")
                if hsize > size or hsize < _FIXED.size + 4:
                    raise cur.fail(f"truncated or damaged: header claims {hsize} bytes, file has {size}")
                head = fixed + fh.read(hsize - _FIXED.size)
        except OSError as err:
            raise FormatError(f"cannot read: {err.strerror}", path=self.path) from err
        cur = Cursor(head, self.path, "header")
        cur.pos = _FIXED.size
        self.topology = unpack_topology(cur, n, m, n_pieces, n_fields)
        (crc,) = cur.unpack("I", "header checksum")
        if crc != zlib.crc32(head[: cur.pos - 4]):
            raise cur.fail("header checksum mismatch (damaged file)")
        self._dtype = _record_dtype(self.topology)
        if rec != self._dtype.itemsize:
            raise cur.fail(f"record size {rec} does not match the topology ({self._dtype.itemsize})")
        self.n_frames = (size - hsize) // rec
        self.trailing_bytes = (size - hsize) % rec
        if self.n_frames:
            self._records = np.memmap(self.path, dtype=self._dtype, mode="r", offset=hsize,
                                      shape=(self.n_frames,))
        else:
            self._records = np.zeros(0, dtype=self._dtype)
        self._raw = self._records.view(np.uint8).reshape(self.n_frames, rec)

    def __len__(self) -> int:
        return self.n_frames

    def _record(self, k: int) -> np.ndarray:
        if not -self.n_frames <= k < self.n_frames:
            raise IndexError(f"frame {k} is outside 0..{self.n_frames - 1}")
        k %= self.n_frames
        raw = self._raw[k]
        if zlib.crc32(raw[:-4]) != int(self._records["crc"][k]):
            raise FormatError("checksum mismatch (damaged frame)", path=self.path, item=f"frame {k}")
        return self._records[k]

    def __getitem__(self, k: int) -> np.ndarray:
        return np.array(self._record(k)["positions"], dtype=np.float32)

    def __iter__(self) -> Iterator[np.ndarray]:
        return (self[k] for k in range(self.n_frames))

    def time(self, k: int) -> float:
        return float(self._record(k)["time"])

    def field(self, name: str, k: int) -> np.ndarray:
        """Values of a declared field at frame k."""
        if name not in self.topology.fields:
            raise KeyError(f"no field {name!r}; the file has {sorted(self.topology.fields)}")
        return np.array(self._record(k)[f"field:{name}"], dtype=np.float32)

    @property
    def times(self) -> np.ndarray:
        return np.array(self._records["time"], dtype=np.float64)

    def animation(self) -> Animation:
        """All frames in memory, every checksum verified."""
        for k in range(self.n_frames):
            self._record(k)
        times = self.times
        if self.n_frames and not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
            raise FormatError("frame times are not finite and increasing", path=self.path, item="times")
        fields = {n: np.array(self._records[f"field:{n}"], dtype=np.float32) for n in self.topology.fields}
        return Animation(self.topology, times,
                         np.array(self._records["positions"], dtype=np.float32), fields)


def read_trj(path: str | Path) -> Animation:
    """Read every frame of a .trj file."""
    return TrajectoryReader(path).animation()


def is_trj(head: bytes) -> bool:
    """Whether the first bytes of a file are the .trj magic."""
    return head[: len(MAGIC)] == MAGIC
