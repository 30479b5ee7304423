"""`efabric submit`, `batch`, `watch` and `jobs`: the job service from the command line."""

from __future__ import annotations

import time
from enum import StrEnum
from pathlib import Path

import typer

from efabric.cli.output import JSON_OPT, check_output_file, emit, progress, table
from efabric.cli.simulate import ALLOW_CROSSINGS, _report, _simulating, checks_failed

SERVER = typer.Option(None, "--server", envvar="EFABRIC_SERVER", show_default=False,
                      help="The service's URL, http://HOST:PORT (default: the scene's \\[server] address, "
                           "else 127.0.0.1:8765).")
TOKEN = typer.Option(None, "--token", envvar="EFABRIC_TOKEN", show_default=False,
                     help="API token from `efabric token create`.")


class Encoding(StrEnum):
    uint16 = "uint16"
    float32 = "float32"


JOB_COLUMNS = ("id", "number", "label", "status", "progress", "frames", "created", "error")


def _default_server() -> str:
    from efabric.garment.scene import ServerSettings

    return ServerSettings().address


def submit(
    scene_file: Path = typer.Argument(..., help="Scene configuration TOML; it and every file it names "
                                      "are sent as one bundle."),
    server: str | None = SERVER,
    token: str | None = TOKEN,
    label: str | None = typer.Option(None, "--label", help="The job's label, naming its result files "
                                     "(default: the scene file's name)."),
    watch: bool = typer.Option(False, "--watch", help="Follow the live frames, wait for the end and "
                               "download the results into OUT."),
    out: Path = typer.Option(Path("out"), "-o", "--out", help="With --watch: folder for the results."),
    as_json: bool = JSON_OPT,
    allow_crossings: bool = ALLOW_CROSSINGS,
) -> None:
    """Submit a scene to the job service; with --watch, show its progress and write its results.

    Without --watch it prints the job's id (follow it with `efabric watch JOB`). With --watch the
    output is `efabric simulate`'s: the summary, then exit status 3 when the final state fails a
    check."""
    from efabric.client import Client, bundle_scene
    from efabric.errors import ConfigError, ServiceError
    from efabric.garment.scene import load_scene

    scene = load_scene(scene_file)
    if watch and out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", path=out, item="--out")
    bundle = bundle_scene(scene_file)
    with Client(server or scene.server.address, token) as client:
        job = client.submit(bundle, label or scene_file.stem)
        if not watch:
            emit(job.as_dict(), as_json, [f"job {job.id} (number {job.number}) {job.status}"])
            return
        with _simulating(scene.simulation.duration, f"job {job.id}") as tick, client.frames(job.id) as stream:
            for frame in stream:
                tick(frame.time)
        job = client.job(job.id)
        if job.status != "done":
            raise ServiceError(f"job {job.id} {job.status}{': ' + job.error if job.error else ''}",
                               path=scene_file)
        files = client.download_all(job.id, out)
    _report(job.summary, out, as_json, allow_crossings, scene_file, files=files)


def batch(
    scene_file: Path = typer.Argument(..., help="Scene configuration TOML, bundled with the files it names."),
    variants_file: Path = typer.Argument(..., help='JSON list of variants: [{"label": "denim", "set": '
                                         '{"materials.default": "denim"}}, ...] (dotted scene keys).'),
    server: str | None = SERVER,
    token: str | None = TOKEN,
    watch: bool = typer.Option(False, "--watch", help="Wait for every job and download each one's "
                               "results into OUT/LABEL."),
    out: Path = typer.Option(Path("out"), "-o", "--out", help="With --watch: folder for the results."),
    as_json: bool = JSON_OPT,
    allow_crossings: bool = ALLOW_CROSSINGS,
) -> None:
    """Submit one job per variant of a scene (sizes, fabrics, ...); with --watch, wait for them all.

    Prints the jobs (id, label, status, failed checks). With --watch: exit status 2 when a job
    failed or was cancelled, else 3 when a final state fails a check (--allow-crossings: warn)."""
    import json

    from efabric.client import Client, bundle_scene
    from efabric.client.api import plain_name
    from efabric.errors import ConfigError, ServiceError
    from efabric.garment.scene import load_scene

    try:
        variants = json.loads(variants_file.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise ConfigError(f"not valid JSON: {err}", path=variants_file) from None
    labels = [v.get("label") if isinstance(v, dict) else None for v in variants] \
        if isinstance(variants, list) else [None]
    for k, name in enumerate(labels):
        if not isinstance(name, str) or not plain_name(name):
            raise ConfigError("every variant needs a label that can name a folder (no / or ..)",
                              path=variants_file, item=f"{k}.label")
    if watch and out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a folder", path=out, item="--out")
    scene = load_scene(scene_file)
    with Client(server or scene.server.address, token) as client:
        jobs = client.batch(bundle_scene(scene_file), variants)
        if watch:
            finished = []
            counter = "{task.completed:g}/{task.total:g} jobs"
            with progress(f"batch of {len(jobs)}", len(jobs), counter) as tick:
                for job in jobs:
                    finished.append(client.wait(job.id))
                    tick(len(finished))
            jobs = finished
            for job in jobs:
                if job.status == "done":
                    client.download_all(job.id, out / job.label)
    figures = {"jobs": [j.as_dict() for j in jobs]}
    if as_json:
        emit(figures, True)
    else:
        table([[j.id, j.label, j.status, ", ".join(j.summary.get("failed_checks", [])), j.error or ""]
               for j in jobs], ("id", "label", "status", "failed checks", "error"))
    if not watch:
        return
    unfinished = [f"{j.label} {j.status}" for j in jobs if j.status != "done"]
    if unfinished:
        raise ServiceError(f"{len(unfinished)} of {len(jobs)} jobs did not finish: {', '.join(unfinished)}",
                           path=scene_file)
    failing = [j.label for j in jobs if j.summary.get("failed_checks")]
    if failing:
        checks_failed(f"the final state of {', '.join(failing)} fails its checks (results in {out})",
                      allow_crossings, scene_file)


def watch(
    job_id: str = typer.Argument(..., help="The job's id (from `efabric submit` or `efabric jobs`)."),
    server: str | None = SERVER,
    token: str | None = TOKEN,
    read: str | None = typer.Option(None, "--read", help="Watch with a read link's token (from the job's "
                                    "owner) instead of an API token."),
    start: int = typer.Option(0, "--from", min=0, help="The first frame to receive."),
    encoding: Encoding = typer.Option(Encoding.uint16, "--encoding", help="uint16 (quantised on each "
                                      "frame's box) or float32 (the server's float32 positions)."),
    out: Path | None = typer.Option(None, "-o", "--out", help="Write the frames to this .trj (topology "
                                    "from the stream: one piece, no uv); every frame, never skipped for a "
                                    "slow reader."),
    as_json: bool = JSON_OPT,
) -> None:
    """Stream a job's live frames until it ends; print what arrived (frames, times, frames dropped
    for a slow reader) and optionally keep the frames as a .trj."""
    from contextlib import nullcontext

    from efabric.client import Client
    from efabric.errors import ServiceError
    from efabric.files import atomic_path
    from efabric.io.trj import TrajectoryWriter

    check_output_file(out, "--out", (".trj",))
    wall0 = time.perf_counter()
    times: list[float] = []
    indices: list[int] = []
    with Client(server or _default_server(), token, read=read) as client, progress(f"job {job_id}") as tick, \
            client.frames(job_id, start, encoding.value, 0 if out else None) as stream:
        with atomic_path(out) if out else nullcontext() as tmp:
            writer = TrajectoryWriter(tmp, stream.topology) if out and stream.hello else None
            for frame in stream:
                if writer is not None:
                    writer.write(frame.time, frame.positions)
                times.append(frame.time)
                indices.append(frame.index)
                tick(label=f"job {job_id}: frame {frame.index}, {frame.time:.2f} s")
            if writer is not None:
                writer.close()
            elif out:
                raise ServiceError(f"job {job_id} sent no frames: nothing written", path=out)
    wall = time.perf_counter() - wall0
    end = stream.end or {}
    figures = {"job": job_id, "status": end.get("status"), "frames_received": len(indices),
               "first_frame": indices[0] if indices else None, "last_frame": indices[-1] if indices else None,
               "first_time_s": times[0] if times else None, "last_time_s": times[-1] if times else None,
               "frames_in_trajectory": end.get("frames"), "dropped": end.get("dropped", stream.dropped),
               "vertices": stream.vertices, "wall_seconds": round(wall, 3),
               "frames_per_second": round(len(indices) / wall, 2) if wall > 0 else None}
    emit(figures, as_json, files=[out] if out else ())


def jobs(
    server: str | None = SERVER,
    token: str | None = TOKEN,
    offset: int = typer.Option(0, "--offset", min=0, help="Skip this many jobs (newest first)."),
    limit: int = typer.Option(50, "--limit", min=1, max=500, help="List at most this many jobs."),
    as_json: bool = JSON_OPT,
) -> None:
    """List the token's jobs, newest first: id, status, progress, frames, when created."""
    from efabric.client import Client

    with Client(server or _default_server(), token) as client:
        page = client.jobs(offset, limit)
    if as_json:
        emit({"jobs": [j.as_dict() for j in page.jobs], "total": page.total}, True)
        return
    rows = [[j.id, j.number, j.label or "", j.status, f"{j.progress:.0%}", j.frames, j.created or "",
             j.error or ""] for j in page.jobs]
    table(rows, JOB_COLUMNS, right=("number", "progress", "frames"))
    print(f"{len(page.jobs)} of {page.total} jobs (from {offset})")


def register(app: typer.Typer) -> None:
    """Add `submit`, `batch`, `watch` and `jobs` to the main app."""
    app.command()(submit)
    app.command()(batch)
    app.command()(watch)
    app.command()(jobs)
