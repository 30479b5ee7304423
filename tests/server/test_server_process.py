"""`efabric serve` as a real process on a free port: killed with -9 mid-job and started again over
the same data folder, the job is listed, rerun and finished; a viewer that disconnects and
reconnects with ?from=K gets every frame once."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from websockets.asyncio.client import connect

from efabric.io.frame_stream import decode_frame
from efabric.io.trj import TrajectoryReader
from efabric.server.store import Store
from tests.server.conftest import make_bundle

SCENE = '[simulation]\nduration = 1.5\n[garment]\nbundled = "skirt"\nspacing = 0.1\n'


def start_server(data: Path, log: Path) -> tuple[subprocess.Popen, str]:
    """`efabric serve --port 0` and its address, read from uvicorn's log."""
    with open(log, "w") as sink:
        process = subprocess.Popen([sys.executable, "-m", "efabric", "serve", "--data", str(data), "--port",
                                    "0"], stderr=sink, stdout=sink)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        found = re.search(r"running on (http://\S+)", log.read_text(), re.IGNORECASE)
        if found:
            return process, found.group(1)
        time.sleep(0.1)
    raise AssertionError(f"the server did not start: {log.read_text()[-500:]}")


def wait_for(client: httpx.Client, job_id: str, check, timeout: float = 240.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/api/v1/jobs/{job_id}").json()
        if check(job):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id}: {job}")


async def frames_of(url: str, stop_after: int | None = None) -> list[int]:
    """The frame indices one viewer receives (disconnecting after `stop_after` of them)."""
    indices = []
    async with connect(url, max_size=None) as ws:
        async for message in ws:
            if isinstance(message, bytes):
                indices.append(decode_frame(message).index)
                if len(indices) == stop_after:
                    return indices
            elif json.loads(message)["type"] == "end":
                return indices
    return indices


@pytest.mark.slow
def test_a_server_killed_mid_job_reruns_it_after_a_restart(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    store = Store(f"sqlite:///{data / 'jobs.sqlite'}")
    token = store.create_token("alice")
    store.close()
    headers = {"Authorization": f"Bearer {token}"}
    process, base = start_server(data, tmp_path / "first.log")
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=30) as client:
            bundle = make_bundle({"scene.toml": SCENE})
            job = client.post("/api/v1/jobs", files={"bundle": ("b.zip", bundle)}).json()
            wait_for(client, job["id"], lambda j: j["status"] == "running" and j["frames"] >= 2)
        process.send_signal(signal.SIGKILL)
        process.wait()
        out = data / "jobs" / job["id"] / "out"
        assert _appears(out / "scene.partial.trj")  # its orphan worker stopped, keeping its frames
        assert not (out / ".scene.trj.part").exists()
        process, base = start_server(data, tmp_path / "second.log")
        with httpx.Client(base_url=base, headers=headers, timeout=30) as client:
            listed = client.get("/api/v1/jobs").json()
            assert [j["id"] for j in listed["jobs"]] == [job["id"]]
            assert listed["jobs"][0]["status"] in ("interrupted", "running")
            url = f"{base.replace('http', 'ws')}/api/v1/jobs/{job['id']}/frames?token={token}&max_behind=0"
            first = asyncio.run(frames_of(url, stop_after=5))
            rest = asyncio.run(frames_of(f"{url}&from={first[-1] + 1}"))
            done = wait_for(client, job["id"], lambda j: j["status"] == "done")
            assert done["attempts"] == 1 and done["frames"] == 46
            assert first + rest == list(range(46))
            trj = client.get(f"/api/v1/jobs/{job['id']}/files/scene.trj").content
        path = tmp_path / "scene.trj"
        path.write_bytes(trj)
        assert len(TrajectoryReader(path)) == 46
    finally:
        process.terminate()
        process.wait(30)


def _appears(path: Path, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            return True
        time.sleep(0.1)
    return False
