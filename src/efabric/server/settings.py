"""What a server is configured with: its data folder, database, workers and limits."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from efabric.garment.job import GB, RunLimits

MB = 1_000_000


@dataclass(frozen=True)
class BundleLimits:
    """What an uploaded scene bundle (.zip) may hold before it is refused (zip bombs, floods)."""

    upload_bytes: int = 200 * MB
    unpacked_bytes: int = 1000 * MB
    files: int = 2000
    ratio: float = 100.0  # unpacked size over compressed size, per entry and overall


@dataclass(frozen=True)
class JobLimits:
    """What one job may cost: the CLI's RunLimits plus the service's caps on simulated seconds,
    cloth vertices and avatar triangles."""

    run: RunLimits = field(default_factory=lambda: RunLimits(max_memory_bytes=8 * GB))
    seconds: float = 60.0
    vertices: int = 50_000
    avatar_triangles: int = 200_000


@dataclass(frozen=True)
class ServerConfig:
    """A server's configuration (`efabric serve` options); `database` is a SQLAlchemy URL, by
    default SQLite in `data`/jobs.sqlite."""

    data: Path
    database: str | None = None
    workers: int = 1
    bundle: BundleLimits = field(default_factory=BundleLimits)
    job: JobLimits = field(default_factory=JobLimits)
    cors_origins: tuple[str, ...] = ()
    rate: float = 20.0  # requests a second per token, sustained
    burst: int = 100
    rerun: bool = True  # rerun the jobs a crash interrupted
    max_behind: int = 100  # frames a live viewer may lag before it skips to the newest
    run_jobs: bool = True  # False: accept and list jobs but start none (tests of the API alone)

    @property
    def database_url(self) -> str:
        return self.database or f"sqlite:///{self.data / 'jobs.sqlite'}"

    @property
    def jobs_folder(self) -> Path:
        return self.data / "jobs"
