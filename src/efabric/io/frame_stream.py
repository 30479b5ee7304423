"""One simulation frame as one binary message for live streaming (the server's WebSocket).

Little-endian, versioned (docs/formats.md "Live frames"): a 32-byte header
`magic "EFRM" | version u16 | encoding u16 | job u64 | frame index u32 | time f64 (s) | vertices u32`,
then for encoding 0 (FLOAT32) the positions as n x 3 float32 (m); for encoding 1 (UINT16) the
frame's box origin and step as 3 + 3 float32 and the positions as n x 3 uint16 on that grid, so
each coordinate is within half a step (box extent / 65535 / 2) of the simulated one.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from efabric.errors import FormatError

MAGIC = b"EFRM"
VERSION = 1
FLOAT32 = 0
UINT16 = 1
ENCODINGS = {"float32": FLOAT32, "uint16": UINT16}
HEADER = struct.Struct("<4sHHQIdI")
BOX = struct.Struct("<6f")
LEVELS = 65535


@dataclass(frozen=True)
class StreamFrame:
    """A decoded frame: which job, its index and time (s), positions (n, 3) float32 in m."""

    job: int
    index: int
    time: float
    positions: np.ndarray
    encoding: int

    @property
    def tolerance(self) -> float:
        """A bound on any coordinate's difference from the simulated one (one grid step), m."""
        return 0.0 if self.encoding == FLOAT32 else float(np.ptp(self.positions, axis=0).max()) / LEVELS


def encode_frame(job: int, index: int, time: float, positions: np.ndarray, encoding: str = "uint16") -> bytes:
    """One frame as bytes; `encoding` "uint16" (quantised, a third of float64's size) or "float32"."""
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown frame encoding {encoding!r}: use {', '.join(ENCODINGS)}")
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"frame {index} has non-finite positions")
    code = ENCODINGS[encoding]
    head = HEADER.pack(MAGIC, VERSION, code, job, index, time, len(x))
    if code == FLOAT32:
        return head + x.astype("<f4").tobytes()
    lo = x.min(axis=0) if len(x) else np.zeros(3)
    step = (x.max(axis=0) - lo) / LEVELS if len(x) else np.zeros(3)
    step = np.where(step > 0, step, 1.0).astype(np.float32)
    lo = lo.astype(np.float32)
    q = np.clip(np.rint((x - lo) / step), 0, LEVELS).astype("<u2")
    return head + BOX.pack(*lo, *step) + q.tobytes()


def decode_frame(data: bytes | memoryview) -> StreamFrame:
    """The frame in `data`; a FormatError names what is wrong with a foreign or damaged message."""
    data = memoryview(data)
    if len(data) < HEADER.size:
        raise FormatError(f"frame message of {len(data)} bytes, shorter than its {HEADER.size}-byte header")
    magic, version, code, job, index, time, n = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise FormatError("not an efabric frame message (wrong magic bytes)")
    if version > VERSION:
        raise FormatError(f"frame message of a newer version {version}; this efabric reads version {VERSION}")
    if code not in ENCODINGS.values():
        raise FormatError(f"unknown frame encoding {code}")
    body = data[HEADER.size:]
    expected = 12 * n if code == FLOAT32 else BOX.size + 6 * n
    if len(body) != expected:
        raise FormatError(f"frame {index}: {len(body)} bytes of positions for {n} vertices, "
                          f"expected {expected}")
    if code == FLOAT32:
        x = np.frombuffer(body, dtype="<f4").reshape(n, 3).astype(np.float32)
    else:
        box = np.array(BOX.unpack_from(body), dtype=np.float64)
        q = np.frombuffer(body[BOX.size:], dtype="<u2").reshape(n, 3)
        x = (box[:3] + q * box[3:]).astype(np.float32)
    return StreamFrame(job=job, index=index, time=time, positions=x, encoding=code)
