"""Jobs run by worker processes: a bundled-skirt job end to end (results, the live stream against
the server's own .trj), cancel, a restart over the same data folder."""

from __future__ import annotations

import json
import time

import numpy as np

from efabric.io.frame_stream import decode_frame
from efabric.io.read import read_animation
from efabric.io.trj import TrajectoryReader
from efabric.server.settings import JobLimits
from efabric.server.worker import EXPORT_TOLERANCE_M
from tests.server.conftest import Server, serve

LONGER = '[simulation]\nduration = 20\n[garment]\nbundled = "skirt"\nspacing = 0.1\n'


def receive_stream(server: Server, job_id: str, **params) -> tuple[list[dict], list]:
    """Every message of the job's frame stream: the JSON ones and the decoded frames."""
    query = "&".join(f"{k}={v}" for k, v in {"token": server.token, **params}.items())
    texts, frames = [], []
    with server.client.websocket_connect(f"/api/v1/jobs/{job_id}/frames?{query}") as ws:
        while True:
            message = ws.receive()
            if message.get("bytes") is not None:
                frames.append(decode_frame(message["bytes"]))
                continue
            texts.append(json.loads(message["text"]))
            if texts[-1]["type"] in ("end", "error"):
                return texts, frames


def test_a_skirt_job_end_to_end_with_its_live_frames(service: Server, tmp_path):
    job = service.submit(label="skirt").json()
    assert job["status"] == "queued"
    texts, frames = receive_stream(service, job["id"])
    hello, end = texts[0], texts[-1]
    assert hello["type"] == "hello" and end == {"type": "end", "status": "done", "frames": len(frames),
                                                  "dropped": 0}
    assert "running" in [t.get("status") for t in texts if t["type"] == "status"]
    done = service.wait(job["id"])
    assert done["status"] == "done" and done["error"] is None and done["frames"] == len(frames)
    assert set(done["files"]) == {"skirt.trj", "skirt.png", "skirt.glb", "skirt.wvt", "summary.json"}
    trj = tmp_path / "skirt.trj"
    trj.write_bytes(service.client.get(f"/api/v1/jobs/{job['id']}/files/skirt.trj",
                                       headers=service.headers).content)
    reader = TrajectoryReader(trj)
    assert len(reader) == len(frames) == 16 and reader.trailing_bytes == 0
    assert hello["vertices"] == reader.topology.n_vertices
    assert np.array_equal(hello["triangles"], reader.topology.triangles)
    assert [f.index for f in frames] == list(range(len(reader)))
    for frame in frames:
        assert frame.job == done["number"] and frame.time == reader.time(frame.index)
        assert np.abs(frame.positions - reader[frame.index]).max() <= frame.tolerance + 1e-7
    summary = service.client.get(f"/api/v1/jobs/{job['id']}/files/summary.json", headers=service.headers)
    assert summary.json() == done["summary"] and done["summary"]["trajectory"] == "skirt.trj"
    for name in ("skirt.wvt", "skirt.glb"):
        (tmp_path / name).write_bytes(service.client.get(f"/api/v1/jobs/{job['id']}/files/{name}",
                                                         headers=service.headers).content)
    compressed = read_animation(tmp_path / "skirt.wvt")
    assert compressed.n_frames == len(reader)
    assert np.abs(compressed.positions - reader.animation().positions).max() <= EXPORT_TOLERANCE_M + 1e-6
    glb = (tmp_path / "skirt.glb").read_bytes()
    assert glb[:4] == b"glTF" and int.from_bytes(glb[8:12], "little") == len(glb)

    texts, resumed = receive_stream(service, job["id"], **{"from": 10, "encoding": "float32"})
    assert texts[0]["from"] == 10 and [f.index for f in resumed] == list(range(10, len(reader)))
    assert all(np.array_equal(f.positions, reader[f.index]) for f in resumed)

    service.client.close()  # the same data folder, a new server: the job and its files are still there
    with serve(service.app.state.config.data, run_jobs=False) as client:
        again = client.get(f"/api/v1/jobs/{job['id']}", headers=service.headers).json()
        assert again["status"] == "done" and again["files"] == done["files"]
        served = client.get(f"/api/v1/jobs/{job['id']}/files/skirt.trj", headers=service.headers)
        assert served.content == trj.read_bytes()


def test_cancel_stops_a_running_job_and_keeps_its_frames(service: Server):
    job = service.submit({"scene.toml": LONGER}).json()
    running = service.wait(job["id"], until=("running",))
    while running["frames"] < 3:
        time.sleep(0.1)
        running = service.job(job["id"])
    cancelled = service.client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=service.headers).json()
    assert cancelled["status"] == "cancelled"
    scheduler = service.app.state.scheduler()
    number = cancelled["number"]
    while scheduler.pid(number) is not None:  # the worker stops (within a second or so)
        time.sleep(0.05)
    final = service.job(job["id"])
    assert final["status"] == "cancelled" and final["files"] == ["scene.partial.trj"]
    kept = service.app.state.config.jobs_folder / job["id"] / "out" / "scene.partial.trj"
    assert len(TrajectoryReader(kept)) >= 3


def test_a_job_that_cannot_run_fails_with_its_one_line_reason(tmp_path):
    with serve(tmp_path / "data", job=JobLimits(vertices=100)) as client:
        server = Server(client, client.app.state.store.create_token("alice"))
        too_fine = server.submit().json()
        missing = server.submit({"scene.toml": '[garment]\npattern = "pieces/skirt.dxf"\n'}).json()
        failed = [server.wait(job["id"]) for job in (too_fine, missing)]
    assert [f["status"] for f in failed] == ["failed", "failed"]
    assert failed[0]["error"] == ("bundle/scene.toml: garment.spacing: the garment has 201 vertices, beyond "
                                  "this server's limit of 100; a coarser garment.spacing makes fewer")
    assert failed[1]["error"].startswith("bundle/pieces/skirt.dxf: ")
    assert all("\n" not in f["error"] and str(tmp_path) not in f["error"] for f in failed)
    assert failed[0]["files"] == failed[1]["files"] == []
