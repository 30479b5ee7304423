"""`efabric serve` and `efabric token create`: the job service and its API tokens."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import typer

from efabric.cli.output import JSON_OPT, emit

DATA = typer.Option(Path("efabric-data"), "--data", help="Folder of the job table (jobs.sqlite) and the "
                    "job folders.")
DATABASE = typer.Option(None, "--database", help="SQLAlchemy URL of the job table (default: SQLite in "
                        "--data).")

token_app = typer.Typer(help="API tokens of the job service.", no_args_is_help=True)


class Backend(StrEnum):
    local = "local"
    ray = "ray"


def _default_port() -> int:
    """The port of the scene's [server] address default."""
    from efabric.garment.scene import ServerSettings

    return int(ServerSettings().address.rpartition(":")[2])


def serve(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    port: int = typer.Option(_default_port(), "--port", min=0, max=65535, help="Port to listen on."),
    workers: int = typer.Option(1, "--workers", min=1, max=256, help="Jobs run at once (worker processes)."),
    data: Path = DATA,
    database: str | None = DATABASE,
    backend: Backend = typer.Option(Backend.local, "--backend", help="Where jobs run: local processes."),
    no_rerun: bool = typer.Option(False, "--no-rerun", help="Leave jobs a crash interrupted as they are "
                                  "instead of running them again."),
    cors_origin: list[str] = typer.Option([], "--cors-origin", help="An origin browsers may call the API "
                                          "from (repeat; none by default)."),
    max_upload_mb: float = typer.Option(200.0, "--max-upload-mb", min=0.001,
                                        help="Largest bundle upload, MB."),
    max_unpacked_mb: float = typer.Option(1000.0, "--max-unpacked-mb", min=0.001,
                                          help="Largest unpacked bundle, MB."),
    max_files: int = typer.Option(2000, "--max-files", min=1, help="Most files in a bundle."),
    max_ratio: float = typer.Option(100.0, "--max-ratio", min=1.0,
                                    help="Highest compression ratio of a bundle's file over 1 MB."),
    max_seconds: float = typer.Option(60.0, "--max-seconds", min=0.0, help="Most simulated seconds a job."),
    max_vertices: int = typer.Option(50_000, "--max-vertices", min=1, help="Most cloth vertices a job."),
    max_avatar_triangles: int = typer.Option(200_000, "--max-avatar-triangles", min=1,
                                             help="Most avatar triangles a job."),
    max_memory_gb: float = typer.Option(8.0, "--max-memory-gb", min=0.0,
                                        help="Refuse a job estimated to need more memory, GB."),
    rate: float = typer.Option(20.0, "--rate", min=0.001, help="Requests a second per token, sustained."),
    burst: int = typer.Option(100, "--burst", min=1, help="Requests per token at once."),
) -> None:
    """Serve the job API (docs/server.md): scene bundles in, results and live frames out, with its
    OpenAPI schema at /openapi.json and docs at /docs."""
    import uvicorn

    from efabric.errors import ConfigError
    from efabric.garment.job import GB, RunLimits
    from efabric.server.app import create_app
    from efabric.server.settings import MB, BundleLimits, JobLimits, ServerConfig

    if backend is Backend.ray:
        raise ConfigError("the Ray backend is not built yet; use --backend local", item="--backend")
    if data.exists() and not data.is_dir():
        raise ConfigError("exists and is not a folder", path=data, item="--data")
    config = ServerConfig(
        data=data, database=database, workers=workers, rerun=not no_rerun, cors_origins=tuple(cors_origin),
        bundle=BundleLimits(int(max_upload_mb * MB), int(max_unpacked_mb * MB), max_files, max_ratio),
        job=JobLimits(RunLimits(max_memory_bytes=max_memory_gb * GB), max_seconds, max_vertices,
                      max_avatar_triangles),
        rate=rate, burst=burst)
    uvicorn.run(create_app(config), host=host, port=port, log_level="info")


def create(
    name: str = typer.Argument(..., help="The token's owner (jobs are listed per owner)."),
    data: Path = DATA,
    database: str | None = DATABASE,
    as_json: bool = JSON_OPT,
) -> None:
    """Create an API token for NAME and print it (only its hash is kept: it is shown once)."""
    from efabric.errors import ConfigError
    from efabric.server.store import Store

    if not name.strip() or len(name) > 200:
        raise ConfigError("give an owner name of 1 to 200 characters", item="NAME")
    data.mkdir(parents=True, exist_ok=True)
    store = Store(database or f"sqlite:///{data / 'jobs.sqlite'}")
    try:
        token = store.create_token(name)
    finally:
        store.close()
    emit({"owner": name, "token": token}, as_json, [token])


def register(app: typer.Typer) -> None:
    """Add `serve` and the `token` group to the main app."""
    app.command()(serve)
    token_app.command()(create)
    app.add_typer(token_app, name="token")
