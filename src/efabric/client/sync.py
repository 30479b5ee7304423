"""The blocking client: httpx for the API, websockets' sync client for the live frames."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import httpx
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.sync.client import ClientConnection, connect

from efabric.client import api
from efabric.client.endpoints import Endpoints
from efabric.client.frames import OPTIONS, FrameFeed, handshake_error
from efabric.client.jobs import Job
from efabric.errors import ServiceError
from efabric.files import atomic_file
from efabric.io.frame_stream import StreamFrame


class FrameStream(FrameFeed):
    """A job's live frames, with what the stream has told so far (FrameFeed: hello, triangles,
    status, end, dropped); connects on entering or on the first iteration."""

    def __init__(self, job_id: str, url: str, base: str):
        super().__init__(job_id, url, base)
        self._ws: ClientConnection | None = None
        self._connection = ExitStack()  # websockets >= 17.1 wants its sync connection as a context

    def _recv(self, ws: ClientConnection) -> str | bytes:
        try:
            return ws.recv()
        except ConnectionClosed as err:
            raise self.closed(err) from None

    def open(self) -> FrameStream:
        """Connect and read the hello message."""
        if self._ws is None:
            try:
                self._ws = self._connection.enter_context(connect(self._connect_url, **OPTIONS))
            except (OSError, InvalidHandshake, TimeoutError) as err:
                raise handshake_error(err, self._base, self._connect_url) from None
            try:
                while not self.greeted(self._recv(self._ws)):
                    pass
            except BaseException:
                self.close()
                raise
        return self

    def __iter__(self) -> Iterator[StreamFrame]:
        ws = self.open()._ws
        try:
            while self.end is None:
                frame = self.take(self._recv(ws))
                if frame is not None:
                    yield frame
        finally:
            self.close()

    def close(self) -> None:
        self._ws = None
        self._connection.close()

    def __enter__(self) -> FrameStream:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


class Client(Endpoints):
    """The efabric service at `url` (http://host:port) as the owner of an API `token`, or as the
    holder of one job's read link (`read`: ReadLink.token); a context manager."""

    frame_stream = FrameStream

    def __init__(self, url: str, token: str | None = None, *, read: str | None = None, timeout: float = 60.0):
        self.url = api.server_url(url)
        self.access = api.Access(token, read)
        self._http = httpx.Client(**self.access.http(self.url, timeout))

    def _send(self, call: api.Call):
        with api.reaching(self.url):
            response = self._http.request(call.method, call.path, **call.options)
        return api.parsed(call, response, self.url)

    def wait(self, job_id: str, poll: float = 0.5, timeout: float | None = None) -> Job:
        """The job once it has stopped (done, failed, cancelled, interrupted), polled every `poll` s;
        a ServiceError after `timeout` s."""
        start = time.monotonic()
        while not (job := self.job(job_id)).final:
            if timeout is not None and time.monotonic() - start > timeout:
                raise ServiceError(f"job {job_id} is still {job.status} after {timeout:g} s", path=self.url)
            time.sleep(poll)
        return job

    def download(self, job_id: str, name: str, dest: str | Path | None = None) -> Path:
        """Fetch one result file to `dest` (a file, or a folder to put `name` in) -> its path."""
        target = api.download_target(name, dest)
        path = api.file_path(job_id, name)
        with api.reaching(self.url), self._http.stream("GET", self.url + path) as response:
            if response.is_error:
                response.read()
            api.checked(response, self.url, f"GET {path}")
            with atomic_file(target) as fh:
                for chunk in response.iter_bytes():
                    fh.write(chunk)
        return target

    def download_all(self, job_id: str, folder: str | Path) -> list[Path]:
        """Fetch every result file of a finished job into `folder` (made if missing) -> their paths."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        return [self.download(job_id, name, folder) for name in self.job(job_id).files]

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
