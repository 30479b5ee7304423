"""The HTTP and WebSocket API (FastAPI, prefix /api/v1; docs/server.md)."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from contextlib import asynccontextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from fastapi import Depends, FastAPI, File, Form, HTTPException, Query, Request, UploadFile, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, JSONResponse, Response
from pydantic import TypeAdapter, ValidationError

from efabric import __version__
from efabric.errors import EfabricError, config_error
from efabric.server.bundle import Refused, receive, unpack
from efabric.server.frames import Feeds, stream_frames, trajectory_candidates
from efabric.server.limits import BodyLimit, RateLimiter
from efabric.server.scenes import Variant, check_job_scene, write_variant
from efabric.server.scheduler import Scheduler
from efabric.server.settings import MB, ServerConfig
from efabric.server.store import ACTIVE, CANCELLED, DONE, INTERRUPTED, QUEUED, RECEIVING, JobRow, Store, now
from efabric.server.worker import job_paths, run_label

PREFIX = "/api/v1"
FILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,200}")
MAX_VARIANTS = 500
VARIANTS = TypeAdapter(list[Variant])


@dataclass(frozen=True)
class Caller:
    """Who makes a request: an owner (by API token) or the holder of one job's read link."""

    owner: str | None = None
    link_job: int | None = None


def _iso(when: datetime | None) -> str | None:
    """ISO 8601 UTC; SQLite hands back naive datetimes, stored in UTC."""
    if when is None:
        return None
    return (when if when.tzinfo else when.replace(tzinfo=UTC)).isoformat().replace("+00:00", "Z")


def _one_line(err: RequestValidationError) -> str:
    first = err.errors()[0]
    where = ".".join(str(p) for p in first.get("loc", ())) or "request"
    return f"{where}: {first.get('msg', 'invalid')}"


def create_app(config: ServerConfig) -> FastAPI:
    """The service over `config.data`: its job table, job folders and (unless config.run_jobs is
    False) the worker processes, started and stopped with the app."""
    config.jobs_folder.mkdir(parents=True, exist_ok=True)
    store = Store(config.database_url)
    limiter = RateLimiter(config.rate, config.burst)
    # statuses a job leaves by itself: an interrupted job is rerun when this server runs jobs
    going = ACTIVE + ((INTERRUPTED,) if config.rerun and config.run_jobs else ())
    feeds = Feeds(going)
    scheduler: Scheduler | None = None

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        nonlocal scheduler
        store.mark_interrupted()
        forget(store.receiving())  # uploads a dead server did not finish
        if config.run_jobs:
            scheduler = Scheduler(store, config)
            scheduler.start()
        try:
            yield
        finally:
            if scheduler is not None:
                scheduler.close()
            store.close()

    app = FastAPI(title="efabric", version=__version__, lifespan=lifespan,
                  description="Cutting patterns to garments dressed on avatars, as jobs; live frames "
                              "over WebSocket (docs/server.md).")
    app.state.store, app.state.config = store, config
    app.state.scheduler = lambda: scheduler
    if config.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(config.cors_origins), allow_methods=["*"],
                           allow_headers=["Authorization", "Content-Type"])
    app.add_middleware(BodyLimit, limit=config.bundle.upload_bytes + MB)

    @app.exception_handler(EfabricError)
    async def _refused(_request: Request, err: EfabricError) -> JSONResponse:
        return JSONResponse({"detail": err.message()}, status_code=getattr(err, "status", 400))

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, err: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _one_line(err)}, status_code=422)

    def identify(authorization: str | None, token: str | None, read: str | None) -> Caller:
        """The caller of a bearer token, a `token` or a `read` parameter; 401 or 429 otherwise.
        Called on the event loop: the lookups are single-row reads (the status routes are async too,
        so that 200 status requests a second do not queue for the thread pool)."""
        secret = token
        if authorization:
            scheme, _, secret = authorization.partition(" ")
            if scheme.lower() != "bearer":
                raise HTTPException(401, "use `Authorization: Bearer <token>`")
        caller = None
        if secret:
            owner = store.owner(secret.strip())
            caller = Caller(owner=owner) if owner else None
        elif read:
            number = store.link_job(read)
            caller = Caller(link_job=number) if number is not None else None
        if caller is None:
            raise HTTPException(401, "a valid API token is needed (`efabric token create NAME`)")
        if not limiter.allow(secret or read):
            raise HTTPException(429, f"rate limit of {config.rate:g} requests/s (burst {config.burst}) "
                                     "for this token")
        return caller

    async def caller(request: Request, read: str | None = Query(None, description="a job's read token")
                     ) -> Caller:
        return identify(request.headers.get("authorization"), None, read)

    async def owner(who: Caller = Depends(caller)) -> str:
        if who.owner is None:
            raise HTTPException(401, "a read link only reads its job: this needs the owner's API token")
        return who.owner

    def visible(who: Caller, job_id: str) -> JobRow:
        """The job if `who` may read it; 404 otherwise, so other owners' ids do not leak."""
        row = store.job(job_id)
        if row is None or not (row.owner == who.owner or row.number == who.link_job):
            raise HTTPException(404, f"no job {job_id!r}")
        return row

    def out_folder(row: JobRow) -> Path:
        return job_paths(config.jobs_folder / row.id, row.scene)[1]

    def files(row: JobRow) -> list[str]:
        out = out_folder(row)
        if row.status in ACTIVE or not out.is_dir():
            return []
        return sorted(p.name for p in out.iterdir() if p.is_file() and not p.name.startswith("."))

    def describe(row: JobRow) -> dict:
        done = row.status == DONE
        return {"id": row.id, "number": row.number, "label": row.label, "owner": row.owner,
                "status": row.status, "progress": row.progress, "error": row.error,
                "created": _iso(row.created), "started": _iso(row.started), "finished": _iso(row.finished),
                "frames": row.frames, "attempts": row.attempts, "files": files(row),
                "summary": row.summary if done else None,
                "stopped": row.status not in going and row.status != RECEIVING}

    def unpacked(bundle: UploadFile, scene: str, folder: Path) -> Path:
        """The upload received and unpacked into folder/bundle; the scene file's path there."""
        with tempfile.TemporaryDirectory(dir=config.jobs_folder, prefix=".upload-") as tmp:
            archive = Path(tmp) / "bundle.zip"
            receive(bundle.file, archive, config.bundle.upload_bytes)
            unpack(archive, folder / "bundle", config.bundle)
        return folder / "bundle" / scene

    def checked_scene_name(scene: str) -> str:
        if scene.startswith("/") or ".." in Path(scene).parts or "\\" in scene:
            raise Refused(f"scene {scene!r}: give the scene file's relative path inside the bundle")
        return scene

    def forget(rows: list[JobRow]) -> None:
        for row in rows:
            shutil.rmtree(config.jobs_folder / row.id, ignore_errors=True)
            store.delete_job(row.number)

    @app.get(f"{PREFIX}/health")
    async def health() -> dict:
        """The server is up (no token needed)."""
        return {"status": "ok", "version": __version__}

    @app.post(f"{PREFIX}/jobs", status_code=201)
    def submit(bundle: UploadFile = File(..., description="a .zip with scene.toml and every file it names"),
               scene: str = Form("scene.toml", description="the scene file's path inside the bundle"),
               label: str | None = Form(None, max_length=200), who: str = Depends(owner)) -> dict:
        """Submit a scene bundle as a job: unpacked, its scene checked, then queued."""
        scene = checked_scene_name(scene)
        row = store.add_job(who, label or Path(scene).stem, scene)
        folder = config.jobs_folder / row.id
        try:
            scene_path = unpacked(bundle, scene, folder)
            check_job_scene(scene_path, folder / "bundle", config.job)
        except BaseException:
            forget([row])
            raise
        store.set(row.number, status=QUEUED)
        return describe(store.job_by_number(row.number))

    @app.post(f"{PREFIX}/jobs/batch", status_code=201)
    def submit_batch(bundle: UploadFile = File(...),
                     variants: str = Form(..., description='JSON: [{"label": ..., "set": {"dotted.key": '
                                                           "value}}, ...]"),
                     scene: str = Form("scene.toml"), who: str = Depends(owner)) -> dict:
        """One job per variant of the bundle's scene; every variant is checked before any is queued."""
        scene = checked_scene_name(scene)
        try:
            chosen = VARIANTS.validate_python(json.loads(variants))
        except json.JSONDecodeError as err:
            raise Refused(f"variants: not JSON ({err})") from None
        except ValidationError as err:
            raise Refused(f"variants: not a JSON list of {{\"label\", \"set\"}} objects "
                          f"({config_error(err).message()})") from None
        if not 1 <= len(chosen) <= MAX_VARIANTS:
            raise Refused(f"variants: give 1 to {MAX_VARIANTS} variants, not {len(chosen)}")
        rows = [store.add_job(who, v.label, scene) for v in chosen]
        folders = [config.jobs_folder / r.id for r in rows]
        try:
            source = unpacked(bundle, scene, folders[0])
            if not source.is_file():
                raise Refused(f"{scene}: no such scene file in the bundle")
            for folder in folders[1:]:
                shutil.copytree(folders[0] / "bundle", folder / "bundle", copy_function=_link_or_copy)
            for variant, folder in zip(chosen, folders, strict=True):
                try:
                    write_variant(folder / "bundle" / scene, variant)
                except EfabricError as err:
                    raise Refused(err.message()) from None
                check_job_scene(folder / "bundle" / scene, folder / "bundle", config.job)
        except BaseException:
            forget(rows)
            raise
        for row in rows:
            store.set(row.number, status=QUEUED)
        return {"jobs": [describe(store.job_by_number(r.number)) for r in rows]}

    @app.get(f"{PREFIX}/jobs")
    async def list_jobs(offset: int = Query(0, ge=0, le=2**62), limit: int = Query(50, ge=1, le=500),
                  who: str = Depends(owner)) -> dict:
        """The caller's jobs, newest first."""
        rows, total = store.jobs(who, offset, limit)
        return {"jobs": [describe(r) for r in rows], "total": total}

    @app.get(f"{PREFIX}/jobs/{{job_id}}")
    async def get_job(job_id: str, who: Caller = Depends(caller)) -> dict:
        """A job's status, progress and, when done, its files and summary."""
        return describe(visible(who, job_id))

    @app.post(f"{PREFIX}/jobs/{{job_id}}/cancel")
    def cancel(job_id: str, who: str = Depends(owner)) -> dict:
        """Cancel a queued or running job (its files so far are kept)."""
        row = visible(Caller(owner=who), job_id)
        if store.set(row.number, ACTIVE, status=CANCELLED, finished=now()) and scheduler is not None:
            scheduler.stop_job(row.number)
        return describe(store.job_by_number(row.number))

    @app.delete(f"{PREFIX}/jobs/{{job_id}}", status_code=204)
    def delete(job_id: str, who: str = Depends(owner)) -> Response:
        """Cancel the job if needed, then remove its files and its row."""
        row = visible(Caller(owner=who), job_id)
        store.set(row.number, ACTIVE, status=CANCELLED, finished=now())
        if scheduler is not None:
            scheduler.stop_job(row.number, wait=True)
        forget([row])
        return Response(status_code=204)

    @app.get(f"{PREFIX}/jobs/{{job_id}}/files/{{name}}")
    def download(job_id: str, name: str, who: Caller = Depends(caller)) -> FileResponse:
        """One result file: the trajectory, summary.json, the picture, or any other file the run wrote."""
        row = visible(who, job_id)
        path = out_folder(row) / name
        if not FILE_NAME.fullmatch(name) or name not in files(row):
            raise HTTPException(404, f"job {job_id!r} has no file {name!r}")
        return FileResponse(path, filename=name)

    @app.post(f"{PREFIX}/jobs/{{job_id}}/links", status_code=201)
    def make_link(job_id: str, who: str = Depends(owner)) -> dict:
        """A read link: anyone holding its token may read this job, its files and its frames."""
        row = visible(Caller(owner=who), job_id)
        token = store.create_link(row.number)
        return {"token": token, "url": f"{PREFIX}/jobs/{row.id}?read={token}"}

    @app.websocket(f"{PREFIX}/jobs/{{job_id}}/frames")
    async def frames(websocket: WebSocket, job_id: str, token: str | None = None, read: str | None = None,
                     start: int = Query(0, alias="from", ge=0), encoding: str = "uint16",
                     max_behind: int | None = Query(None, ge=0)) -> None:
        """hello (JSON), then each frame from `from` as one binary message (docs/formats.md, "Live
        frames"), status messages (JSON) when the status changes, and end (JSON)."""
        await websocket.accept()
        try:
            if encoding not in ("uint16", "float32"):
                raise HTTPException(400, f"encoding {encoding!r}: use uint16 or float32")
            row = visible(identify(None, token, read), job_id)
        except HTTPException as err:
            await websocket.send_json({"type": "error", "detail": err.detail})
            await websocket.close(code=4000 + err.status_code, reason=str(err.detail)[:120])
            return
        candidates = trajectory_candidates(out_folder(row), run_label(row.label))
        async with feeds.watch(row.number, lambda: store.job_by_number(row.number), candidates) as feed:
            await stream_frames(websocket, feed, describe, start, encoding,
                                config.max_behind if max_behind is None else max_behind)
        await websocket.close()

    return app


def _link_or_copy(src: str, dst: str) -> None:
    """A variant's copy of the bundle: hard links where the file system allows (the inputs are
    only read; the variant's scene file is replaced, not written through)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)
