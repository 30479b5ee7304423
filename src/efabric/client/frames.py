"""The messages of a job's live frame stream (WebSocket /api/v1/jobs/{id}/frames), shared by the
sync and async clients: a JSON hello, binary frames (efabric.io.frame_stream), JSON status messages
and a JSON end."""

from __future__ import annotations

import json

import numpy as np
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus

from efabric.client.api import unreachable
from efabric.errors import ServiceError
from efabric.io.animation import Topology
from efabric.io.frame_stream import StreamFrame, decode_frame

MAX_MESSAGE = 1 << 28  # a float32 frame of 22 million vertices
OPTIONS = {"max_size": MAX_MESSAGE, "open_timeout": 30}


class FrameFeed:
    """What the stream has said so far: the hello (vertices, triangles, first frame), the latest
    status (a job object with the frames dropped for this viewer), the end, and the frames received."""

    def __init__(self, job_id: str, connect_url: str, base: str):
        """`connect_url`: the stream's address with its query; `base`: the server's URL."""
        self.job_id = job_id
        self.url = connect_url.split("?")[0]  # for messages: the query holds the token
        self._connect_url = connect_url
        self._base = base
        self.hello: dict | None = None
        self.status: dict | None = None
        self.end: dict | None = None
        self.received = 0
        self.last_index: int | None = None

    def take(self, message: str | bytes) -> StreamFrame | None:
        """The frame in a binary message; a text message updates the hello, status or end."""
        if isinstance(message, bytes | bytearray | memoryview):
            if self.hello is None:
                raise ServiceError("the frame stream sent a frame before its hello message", path=self.url)
            frame = decode_frame(message)
            self.received += 1
            self.last_index = frame.index
            return frame
        try:
            data = json.loads(message)
            kind = data["type"]
        except (ValueError, KeyError, TypeError):
            raise ServiceError(f"the frame stream sent an unreadable message: {message[:80]!r}",
                               path=self.url) from None
        if kind == "hello":
            self.hello = data
        elif kind == "status":
            self.status = data
        elif kind == "end":
            self.end = data
        elif kind == "error":
            raise ServiceError(str(data.get("detail", data)), path=self.url)
        return None

    def greeted(self, message: str | bytes) -> bool:
        """Take a message before the first frame; True once it was the hello, or the end of a job that
        stopped before writing a frame (then a status message and the end come without a hello)."""
        self.take(message)
        return self.hello is not None or self.end is not None

    @property
    def triangles(self) -> np.ndarray | None:
        """The cloth's triangles (m, 3) from the hello message."""
        tris = (self.hello or {}).get("triangles")
        return None if tris is None else np.asarray(tris, dtype=np.int64).reshape(-1, 3)

    @property
    def vertices(self) -> int | None:
        return (self.hello or {}).get("vertices")

    @property
    def topology(self) -> Topology | None:
        """The hello's triangles as a one-piece Topology (for writing the received frames to a .trj);
        the stream carries no pieces, uv or seam survivors."""
        if self.hello is None:
            return None
        n = int(self.vertices)
        return Topology(triangles=self.triangles, piece=np.zeros(n, dtype=np.int64),
                        uv=np.zeros((n, 2), dtype=np.float32), survivor=np.arange(n))

    @property
    def dropped(self) -> int:
        """Frames the server skipped for this viewer (it read too slowly), as last reported."""
        return int((self.end or self.status or {}).get("dropped", 0))

    def closed(self, err: ConnectionClosed) -> ServiceError:
        """The stream closed before its end message: the reason, and where to resume."""
        close = err.rcvd
        reason = f": {close.reason} (close code {close.code})" if close and close.reason else ""
        resume = "" if self.last_index is None else f"; resume with from={self.last_index + 1}"
        return ServiceError(f"the frame stream of job {self.job_id} closed before its end{reason}{resume}",
                            path=self.url)


def handshake_error(err: Exception, base: str, url: str) -> ServiceError:
    """A refused WebSocket connection as one line: the server's status and detail, or unreachable."""
    if isinstance(err, InvalidStatus):
        response = err.response
        try:
            detail = json.loads(response.body)["detail"]
        except (ValueError, KeyError, TypeError):
            detail = (response.body or b"").decode("utf-8", "replace").strip()[:200] or response.reason_phrase
        return ServiceError(f"{detail} (HTTP {response.status_code})", status=response.status_code,
                            path=url.split("?")[0])
    if isinstance(err, InvalidHandshake):
        return ServiceError(f"the server's WebSocket handshake failed: {err}", path=url.split("?")[0])
    return unreachable(base, err)
