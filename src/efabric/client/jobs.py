"""The service's job object as the client sees it (the API's JSON, docs/server.md)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from efabric.errors import ServiceError

FINAL_STATUSES = ("done", "failed", "cancelled", "interrupted")


@dataclass(frozen=True)
class Job:
    """One job: its id, number (the frames' job field), status, progress 0..1, the one-line error of
    a failed job, its times (ISO 8601), frames written, and when done its files and summary."""

    id: str
    number: int
    status: str
    progress: float = 0.0
    label: str | None = None
    owner: str | None = None
    error: str | None = None
    created: str | None = None
    started: str | None = None
    finished: str | None = None
    frames: int = 0
    files: list[str] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    stopped: bool | None = None  # the server's word that the job will not change any more

    @classmethod
    def from_json(cls, data: dict) -> Job:
        """The job of an API answer; keys this client does not know are left out."""
        known = {f.name for f in fields(cls)}
        try:
            values = {k: v for k, v in data.items() if k in known and v is not None}
            return cls(**values)
        except (AttributeError, TypeError) as err:
            raise ServiceError(f"the server's answer is not a job object: {err}") from None

    @property
    def final(self) -> bool:
        """True once the job has stopped: done, failed, cancelled, or interrupted on a server that
        will not rerun it (the server's `stopped`; by status alone from a server without it)."""
        return self.status in FINAL_STATUSES if self.stopped is None else self.stopped

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class JobPage:
    """One page of the job list and the number of jobs in all."""

    jobs: list[Job]
    total: int


@dataclass(frozen=True)
class ReadLink:
    """A read link to a job's results: its token and the URL that carries it (`?read=TOKEN`)."""

    token: str
    url: str
