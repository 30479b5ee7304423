"""The asyncio client: httpx.AsyncClient for the API, websockets' asyncio client for live frames."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from pathlib import Path

import httpx
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake

from efabric.client import api
from efabric.client.endpoints import Endpoints
from efabric.client.frames import OPTIONS, FrameFeed, handshake_error
from efabric.client.jobs import Job
from efabric.errors import ServiceError
from efabric.files import atomic_file
from efabric.io.frame_stream import StreamFrame


class AsyncFrameStream(FrameFeed):
    """A job's live frames, with what the stream has told so far (FrameFeed); connects on entering
    or on the first iteration."""

    def __init__(self, job_id: str, url: str, base: str):
        super().__init__(job_id, url, base)
        self._ws: ClientConnection | None = None

    async def _recv(self, ws: ClientConnection) -> str | bytes:
        try:
            return await ws.recv()
        except ConnectionClosed as err:
            raise self.closed(err) from None

    async def open(self) -> AsyncFrameStream:
        """Connect and read the hello message."""
        if self._ws is None:
            try:
                self._ws = await connect(self._connect_url, **OPTIONS)
            except (OSError, InvalidHandshake, TimeoutError) as err:
                raise handshake_error(err, self._base, self._connect_url) from None
            try:
                while not self.greeted(await self._recv(self._ws)):
                    pass
            except BaseException:
                await self.close()
                raise
        return self

    async def __aiter__(self) -> AsyncIterator[StreamFrame]:
        ws = (await self.open())._ws
        try:
            while self.end is None:
                frame = self.take(await self._recv(ws))
                if frame is not None:
                    yield frame
        finally:
            await self.close()

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()
            self._ws = None

    async def __aenter__(self) -> AsyncFrameStream:
        return await self.open()

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


class AsyncClient(Endpoints):
    """Client for asyncio: every call is awaited (`async with AsyncClient(url, token) as c: job =
    await c.submit(...)`)."""

    frame_stream = AsyncFrameStream

    def __init__(self, url: str, token: str | None = None, *, read: str | None = None, timeout: float = 60.0):
        self.url = api.server_url(url)
        self.access = api.Access(token, read)
        self._http = httpx.AsyncClient(**self.access.http(self.url, timeout))

    async def _send(self, call: api.Call):
        with api.reaching(self.url):
            response = await self._http.request(call.method, call.path, **call.options)
        return api.parsed(call, response, self.url)

    async def wait(self, job_id: str, poll: float = 0.5, timeout: float | None = None) -> Job:
        """The job once it has stopped, polled every `poll` s; a ServiceError after `timeout` s."""
        start = time.monotonic()
        while not (job := await self.job(job_id)).final:
            if timeout is not None and time.monotonic() - start > timeout:
                raise ServiceError(f"job {job_id} is still {job.status} after {timeout:g} s", path=self.url)
            await asyncio.sleep(poll)
        return job

    async def download(self, job_id: str, name: str, dest: str | Path | None = None) -> Path:
        """Fetch one result file to `dest` (a file, or a folder to put `name` in) -> its path."""
        target = api.download_target(name, dest)
        path = api.file_path(job_id, name)
        with api.reaching(self.url):
            async with self._http.stream("GET", self.url + path) as response:
                if response.is_error:
                    await response.aread()
                api.checked(response, self.url, f"GET {path}")
                with atomic_file(target) as fh:
                    async for chunk in response.aiter_bytes():
                        fh.write(chunk)
        return target

    async def download_all(self, job_id: str, folder: str | Path) -> list[Path]:
        """Fetch every result file of a finished job into `folder` (made if missing) -> their paths."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        return [await self.download(job_id, name, folder) for name in (await self.job(job_id)).files]

    async def close(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()
