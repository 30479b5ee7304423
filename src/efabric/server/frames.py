"""A job's live frames for its WebSocket: read from the job's trajectory as the worker writes it
(the .part file, then the .trj), at each viewer's own pace, so no viewer can slow the run."""

from __future__ import annotations

import asyncio
import os
from collections import OrderedDict
from collections.abc import Callable
from contextlib import asynccontextmanager
from pathlib import Path

import numpy as np
from fastapi import WebSocket

from efabric.errors import FormatError
from efabric.io.frame_stream import encode_frame
from efabric.io.trj import TrajectoryReader
from efabric.server.store import ACTIVE, JobRow

POLL_S = 0.02  # how often a job's feed looks for a new frame
STATUS_EVERY_S = 0.25  # how often it looks at the job's status
BATCH = 16  # frames a viewer sends before it looks at the feed again
ENCODED_KEPT = 256  # encoded frames a feed keeps for its viewers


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


class JobFeed:
    """One job's trajectory and status for all of its viewers: the file and the job's row are
    looked at once for everyone (every POLL_S, STATUS_EVERY_S) by one task, and each frame is
    encoded once per encoding; viewers wait for news instead of polling."""

    def __init__(self, job: Callable[[], JobRow | None], candidates: list[Path],
                 active: tuple[str, ...] = ACTIVE):
        self.job, self.source, self.active = job, FrameFile(candidates), active
        self.row = job()
        self.available = self.source.refresh()
        self.final = False  # the job has ended and its last frames are counted
        self.viewers = 0
        self._news = asyncio.Event()
        self._encoded: OrderedDict[tuple[int, str], bytes] = OrderedDict()
        self._task: asyncio.Task | None = None

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._follow())

    def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()

    async def _follow(self) -> None:
        loop = asyncio.get_running_loop()
        looked = loop.time()
        while not self.final:
            await asyncio.sleep(POLL_S)
            news = False
            if loop.time() - looked >= STATUS_EVERY_S:
                looked = loop.time()
                row = self.job()
                news = row is None or self.row is None or (row.status, row.frames) != (self.row.status,
                                                                                         self.row.frames)
                self.row = row
            available = self.source.refresh()  # after the status: a finished job's file is whole
            news = news or available != self.available
            self.available = available
            self.final = self.row is None or self.row.status not in self.active
            if news or self.final:
                self._news.set()
                self._news = asyncio.Event()

    async def news(self) -> None:
        """Wait until the feed has looked again and found something new."""
        await self._news.wait()

    def encoded(self, index: int, encoding: str) -> bytes:
        """Frame `index` as one message; a FormatError while its record is being written."""
        key = (index, encoding)
        if key not in self._encoded:
            time, positions = self.source.frame(index)
            self._encoded[key] = encode_frame(self.row.number, index, time, positions, encoding)
            if len(self._encoded) > ENCODED_KEPT:
                self._encoded.popitem(last=False)
        return self._encoded[key]


class Feeds:
    """The feeds of the jobs being watched, made by the first viewer and dropped with the last."""

    def __init__(self, active: tuple[str, ...] = ACTIVE):
        self._feeds: dict[int, JobFeed] = {}
        self.active = active  # the statuses of a job whose stream goes on

    @asynccontextmanager
    async def watch(self, number: int, job: Callable[[], JobRow | None], candidates: list[Path]):
        feed = self._feeds.get(number)
        if feed is None or feed.final:
            feed = self._feeds[number] = JobFeed(job, candidates, self.active)
            feed.start()
        feed.viewers += 1
        try:
            yield feed
        finally:
            feed.viewers -= 1
            if feed.viewers == 0 and self._feeds.get(number) is feed:
                feed.stop()
                del self._feeds[number]


async def stream_frames(ws: WebSocket, feed: JobFeed, describe: Callable[[JobRow], dict], start: int,
                        encoding: str, max_behind: int) -> None:
    """Send `hello`, frames from `start` on and status messages, then `end`."""
    while feed.source.reader is None and not feed.final:
        await feed.news()
    if feed.row is None:
        await ws.send_json({"type": "end", "status": "deleted", "frames": 0, "dropped": 0})
        return
    if feed.source.reader is not None:
        topology = feed.source.reader.topology
        await ws.send_json({"type": "hello", "job": feed.row.id, "number": feed.row.number,
                            "vertices": topology.n_vertices, "triangles": topology.triangles.tolist(),
                            "from": start})
    status, dropped, index = None, 0, start
    while True:
        row, available, final = feed.row, feed.available, feed.final
        if row is None:
            await ws.send_json({"type": "end", "status": "deleted", "frames": available, "dropped": dropped})
            return
        if row.status != status:
            status = row.status
            await ws.send_json({"type": "status", **describe(row), "dropped": dropped})
        if not final:
            index, skipped = skip_to_newest(index, available, max_behind)
            if skipped:
                dropped += skipped
                await ws.send_json({"type": "status", **describe(row), "dropped": dropped})
        sent = 0
        while index < available and sent < BATCH:
            try:
                message = feed.encoded(index, encoding)
            except FormatError:
                break  # being written: the next look
            await ws.send_bytes(message)
            index += 1
            sent += 1
        if final and index >= available:
            await ws.send_json({"type": "end", "status": status, "frames": available, "dropped": dropped})
            return
        if not sent:
            await feed.news()
