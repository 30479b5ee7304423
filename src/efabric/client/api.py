"""The HTTP calls of the service's API (prefix /api/v1), shared by the sync and async clients: what
each request is, how its answer is read, and how failures become one-line ServiceErrors."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlencode

import httpx

from efabric.client.bundle import bundle_scene
from efabric.client.jobs import Job, JobPage, ReadLink
from efabric.errors import ConfigError, ServiceError
from efabric.io.frame_stream import ENCODINGS

API = "/api/v1"


def server_url(url: str) -> str:
    """The server's base URL: `http://` added to a bare host:port, no trailing slash."""
    url = url.strip().rstrip("/")
    return url if "://" in url else f"http://{url}"


def check_encoding(encoding: str) -> str:
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown frame encoding {encoding!r}: use {', '.join(ENCODINGS)}")
    return encoding


@dataclass(frozen=True)
class Access:
    """Who the client is: an owner's API token (a Bearer header; `token=` on WebSockets), or the token
    of one job's read link (`read=` on every request: that job's state, files and frames only)."""

    token: str | None = None
    read: str | None = None

    def http(self, base: str, timeout: float) -> dict:
        """The options of the client's httpx.Client or httpx.AsyncClient."""
        return {"base_url": base + API, "timeout": timeout,
                "headers": {"Authorization": f"Bearer {self.token}"} if self.token else {},
                "params": {"read": self.read} if self.read else {}}

    def frames_url(self, base: str, job_id: str, from_: int, encoding: str, max_behind: int | None) -> str:
        """The WebSocket URL of a job's live frames (ws:// for http://, wss:// for https://)."""
        query = {"from": from_, "encoding": check_encoding(encoding)}
        query |= {} if max_behind is None else {"max_behind": max_behind}
        query |= {"token": self.token} if self.token else {"read": self.read} if self.read else {}
        return f"ws{base.removeprefix('http')}{API}{_job_path(job_id, 'frames')}?{urlencode(query)}"


@dataclass(frozen=True)
class Call:
    """One request: method, path under /api/v1, httpx options, and the reading of its JSON answer."""

    method: str
    path: str
    parse: Callable[[Any], Any]
    options: dict = field(default_factory=dict)


def _job_path(job_id: str, *rest: str) -> str:
    """The path of a job's route, every part escaped (an id or name cannot reach another route)."""
    return "/".join(["/jobs", *(quote(part, safe="") for part in (job_id, *rest))])


def _bundle(scene: str | Path | bytes) -> bytes:
    return scene if isinstance(scene, bytes) else bundle_scene(scene)


def _jobs(data: dict) -> list[Job]:
    return [Job.from_json(j) for j in data["jobs"]]


def submit(scene: str | Path | bytes, label: str | None = None) -> Call:
    form = {"label": label} if label else {}
    return Call("POST", "/jobs", Job.from_json,
                {"files": {"bundle": ("scene.zip", _bundle(scene), "application/zip")}, "data": form})


def batch(scene: str | Path | bytes, variants: list[dict]) -> Call:
    return Call("POST", "/jobs/batch", _jobs,
                {"files": {"bundle": ("scene.zip", _bundle(scene), "application/zip")},
                 "data": {"variants": json.dumps(variants)}})


def job(job_id: str) -> Call:
    return Call("GET", _job_path(job_id), Job.from_json)


def jobs(offset: int = 0, limit: int = 50) -> Call:
    return Call("GET", "/jobs", lambda d: JobPage(_jobs(d), int(d["total"])),
                {"params": {"offset": offset, "limit": limit}})


def cancel(job_id: str) -> Call:
    return Call("POST", _job_path(job_id, "cancel"), Job.from_json)


def delete(job_id: str) -> Call:
    return Call("DELETE", _job_path(job_id), lambda _: None)


def link(job_id: str) -> Call:
    return Call("POST", _job_path(job_id, "links"), lambda d: ReadLink(d["token"], d["url"]))


def file_path(job_id: str, name: str) -> str:
    return API + _job_path(job_id, "files", name)


def plain_name(name: str) -> bool:
    """True for a name that is one file name in a folder (no separators, not . or ..)."""
    return bool(name) and Path(name).name == name and name not in (".", "..") and "\\" not in name


def download_target(name: str, dest: str | Path | None) -> Path:
    """Where a result file `name` goes: `dest` itself, or `name` in the folder `dest` (default: the
    working folder); a name that is not a plain file name is refused."""
    if not plain_name(name):
        raise ServiceError(f"refusing the result file name {name!r}: not a plain file name")
    target = Path(dest) if dest is not None else Path(name)
    if target.is_dir():
        target = target / name
    if not target.parent.is_dir():
        raise ConfigError("the output folder does not exist", path=target.parent)
    return target


def detail(response: httpx.Response) -> str:
    """The server's one-line reason of an error answer ({"detail": ...}, else the body)."""
    try:
        text = response.json().get("detail")
    except (ValueError, AttributeError):
        text = None
    if not isinstance(text, str):
        text = response.text.strip()[:200] or response.reason_phrase
    return " ".join(text.split())


def parsed(call: Call, response: httpx.Response, base: str) -> Any:
    """The answer to `call` read with its parser; an error status is a ServiceError with the server's
    detail and the status."""
    checked(response, base, f"{call.method} {API}{call.path}")
    if response.status_code == 204 or not response.content:
        return call.parse(None)
    try:
        return call.parse(response.json())
    except (ValueError, KeyError, TypeError) as err:
        raise ServiceError(f"the server's answer cannot be read: {err}", path=base,
                           item=f"{call.method} {API}{call.path}") from None


def checked(response: httpx.Response, base: str, what: str) -> httpx.Response:
    """`response` unless its status is an error (400 and above): a ServiceError then."""
    if response.is_error:
        raise ServiceError(f"{detail(response)} (HTTP {response.status_code})",
                           status=response.status_code, path=base, item=what)
    return response


def unreachable(base: str, err: Exception) -> ServiceError:
    """A connection failure as one line naming the server: not reached, or reached and silent."""
    reason = str(err) or type(err).__name__
    if isinstance(err, httpx.TimeoutException) and not isinstance(err, httpx.ConnectTimeout):
        return ServiceError(f"no answer from the server at {base} in time ({type(err).__name__})")
    return ServiceError(f"cannot reach the server at {base} ({reason})")


@contextmanager
def reaching(base: str) -> Iterator[None]:
    """Transport failures (refused, reset, timed out) inside the block as one-line ServiceErrors."""
    try:
        yield
    except httpx.TransportError as err:
        raise unreachable(base, err) from None
