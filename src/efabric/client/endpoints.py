"""The API calls as methods, for both clients: each returns the sync client's answer, or with
AsyncClient an awaitable of it (the class's `_send` decides)."""

from __future__ import annotations

from pathlib import Path

from efabric.client import api


class Endpoints:
    """submit, batch, job, jobs, cancel, delete and link over the client's `_send(call)`, and the
    live frames as the client's `frame_stream` class."""

    url: str
    access: api.Access
    frame_stream: type

    def _send(self, call: api.Call):
        raise NotImplementedError

    def submit(self, scene: str | Path | bytes, label: str | None = None):
        """Submit a scene file (bundled with every file it references) or a bundle's bytes -> Job."""
        return self._send(api.submit(scene, label))

    def batch(self, scene: str | Path | bytes, variants: list[dict]):
        """One job per variant {"label": str, "set": {"dotted.scene.key": value}} -> [Job]."""
        return self._send(api.batch(scene, variants))

    def job(self, job_id: str):
        """The job's current state -> Job."""
        return self._send(api.job(job_id))

    def jobs(self, offset: int = 0, limit: int = 50):
        """One page of the token's jobs -> JobPage."""
        return self._send(api.jobs(offset, limit))

    def cancel(self, job_id: str):
        """Cancel a queued or running job -> Job."""
        return self._send(api.cancel(job_id))

    def delete(self, job_id: str):
        """Delete a job and its results."""
        return self._send(api.delete(job_id))

    def link(self, job_id: str):
        """A read link to the job's results -> ReadLink."""
        return self._send(api.link(job_id))

    def frames(self, job_id: str, from_: int = 0, encoding: str = "uint16", max_behind: int | None = None):
        """The job's frames from index `from_` as they are made: a context manager and an iterator of
        StreamFrame (`async with` / `async for` with AsyncClient) ending with the server's end
        message. A viewer lagging more than `max_behind` frames (default: the server's) skips to
        the newest; 0: every frame."""
        url = self.access.frames_url(self.url, job_id, from_, encoding, max_behind)
        return self.frame_stream(job_id, url, self.url)
