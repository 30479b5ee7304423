"""The server under test: an app over a temporary data folder, a token, bundles made in memory."""

from __future__ import annotations

import io
import time
import zipfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from efabric.server.app import create_app
from efabric.server.settings import ServerConfig

SKIRT = '[simulation]\nduration = 0.5\n[garment]\nbundled = "skirt"\nspacing = 0.1\n'


def make_bundle(files: dict[str, str | bytes], compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    """A .zip holding `files` (name -> content)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    return buf.getvalue()


class Server:
    """A TestClient over one app, with the token of its owner "alice"."""

    def __init__(self, client: TestClient, token: str):
        self.client, self.token = client, token
        self.headers = {"Authorization": f"Bearer {token}"}
        self.app = client.app

    def token_for(self, owner: str) -> str:
        return self.app.state.store.create_token(owner)

    def submit(self, files: dict[str, str | bytes] | None = None, token: str | None = None, **form):
        bundle = make_bundle(files if files is not None else {"scene.toml": SKIRT})
        headers = {"Authorization": f"Bearer {token}"} if token else self.headers
        return self.client.post("/api/v1/jobs", headers=headers, files={"bundle": ("b.zip", bundle)},
                                data=form)

    def job(self, job_id: str) -> dict:
        response = self.client.get(f"/api/v1/jobs/{job_id}", headers=self.headers)
        assert response.status_code == 200, response.text
        return response.json()

    def wait(self, job_id: str, until=("done", "failed", "cancelled"), timeout: float = 240.0) -> dict:
        """Poll the job until its status is one of `until`."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            job = self.job(job_id)
            if job["status"] in until:
                return job
            time.sleep(0.1)
        raise AssertionError(f"job {job_id} still {job['status']} after {timeout} s")


def serve(data: Path, **settings) -> TestClient:
    return TestClient(create_app(ServerConfig(data=data, **settings)))


@pytest.fixture
def api(tmp_path: Path):
    """The API without workers: jobs are checked and queued, never run."""
    with serve(tmp_path / "data", run_jobs=False) as client:
        yield Server(client, client.app.state.store.create_token("alice"))


@pytest.fixture
def service(tmp_path: Path):
    """The API with one worker process."""
    with serve(tmp_path / "data") as client:
        yield Server(client, client.app.state.store.create_token("alice"))
