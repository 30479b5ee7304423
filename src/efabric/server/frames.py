"""A job's live frames for its WebSocket: read from the job's trajectory as the worker writes it
(the .part file, then the .trj), at each viewer's own pace, so no viewer can slow the run."""

from __future__ import annotations

import asyncio
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from fastapi import WebSocket

from efabric.errors import FormatError
from efabric.io.frame_stream import encode_frame
from efabric.io.trj import TrajectoryReader
from efabric.server.store import ACTIVE, JobRow

POLL_S = 0.05  # how often a viewer that has caught up looks for a new frame
STATUS_EVERY_S = 0.25  # how often it looks at the job's status
BATCH = 16  # frames sent between two looks at the status


def trajectory_candidates(out: Path, label: str) -> list[Path]:
    """Where a job's frames are: the finished .trj, the file being written, what a stopped run kept."""
    return [out / f"{label}.trj", out / f".{label}.trj.part", out / f"{label}.partial.trj"]


class FrameFile:
    """The frames of a trajectory being written; reopened when it grows or is renamed."""

    def __init__(self, candidates: list[Path]):
        self.candidates = candidates
        self.reader: TrajectoryReader | None = None
        self._seen: tuple[int, int] | None = None  # (inode, size) of the file the reader has open

    def refresh(self) -> int:
        """How many frames can be read now (0 before the file exists)."""
        for path in self.candidates:
            try:
                st = os.stat(path)
            except FileNotFoundError:
                continue
            if (st.st_ino, st.st_size) != self._seen:
                try:
                    self.reader = TrajectoryReader(path)
                    self._seen = (st.st_ino, st.st_size)
                except (FormatError, FileNotFoundError):
                    pass  # the header is being rewritten or the file renamed: next time
            break
        return 0 if self.reader is None else len(self.reader)

    def frame(self, k: int) -> tuple[float, np.ndarray]:
        return self.reader.time(k), self.reader[k]


def skip_to_newest(next_index: int, available: int, max_behind: int) -> tuple[int, int]:
    """The frame a live viewer sends next and how many it skips: none unless it lags more than
    `max_behind` frames (0: never skip), then all but the newest."""
    if max_behind and available - next_index > max_behind:
        return available - 1, available - 1 - next_index
    return next_index, 0


async def stream_frames(ws: WebSocket, job: Callable[[], JobRow | None], describe: Callable[[JobRow], dict],
                        candidates: list[Path], start: int, encoding: str, max_behind: int) -> None:
    """Send `hello`, frames from `start` on and status messages, then `end`; `job()` reads the row."""
    source = FrameFile(candidates)
    row = job()
    while row is not None and row.status in ACTIVE and source.refresh() == 0 and source.reader is None:
        await asyncio.sleep(POLL_S)
        row = job()
    if row is None:
        await ws.send_json({"type": "end", "status": "deleted", "frames": 0, "dropped": 0})
        return
    available = source.refresh()
    if source.reader is not None:
        topology = source.reader.topology
        await ws.send_json({"type": "hello", "job": row.id, "number": row.number,
                            "vertices": topology.n_vertices, "triangles": topology.triangles.tolist(),
                            "from": start})
    status, dropped, index = None, 0, start
    loop = asyncio.get_running_loop()
    looked = -STATUS_EVERY_S
    while True:
        if loop.time() - looked >= STATUS_EVERY_S:
            looked = loop.time()
            row = job()
            if row is None:
                await ws.send_json({"type": "end", "status": "deleted", "frames": available,
                                    "dropped": dropped})
                return
            if row.status != status:
                status = row.status
                await ws.send_json({"type": "status", **describe(row), "dropped": dropped})
        available = source.refresh()
        live = status in ACTIVE
        if live:
            index, skipped = skip_to_newest(index, available, max_behind)
            if skipped:
                dropped += skipped
                await ws.send_json({"type": "status", **describe(row), "dropped": dropped})
        sent = 0
        while index < available and sent < BATCH:
            try:
                time, positions = source.frame(index)
            except FormatError:
                break  # being written: the next look
            await ws.send_bytes(encode_frame(row.number, index, time, positions, encoding))
            index += 1
            sent += 1
        if not live and index >= available:
            await ws.send_json({"type": "end", "status": status, "frames": available, "dropped": dropped})
            return
        if not sent:
            await asyncio.sleep(POLL_S)
