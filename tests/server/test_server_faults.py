"""Faults: a server that died with a job running (the job is interrupted, then rerun unless told
not to), a worker process killed mid-job (retried once, then failed with the reason)."""

from __future__ import annotations

import os
import signal
import time

from efabric.io.trj import TrajectoryReader
from efabric.server.store import RUNNING
from tests.server.conftest import SKIRT, Server, serve

LONGER = SKIRT.replace("duration = 0.5", "duration = 1.0")


def _running_pid(server: Server, job: dict) -> int:
    """The worker's process id once the job is running with a frame written."""
    scheduler = server.app.state.scheduler()
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        now = server.job(job["id"])
        pid = scheduler.pid(job["number"])
        if now["status"] == "running" and now["frames"] >= 1 and pid is not None:
            return pid
        time.sleep(0.05)
    raise AssertionError("the job did not start")


def test_a_job_running_when_the_server_died_is_interrupted_then_rerun(tmp_path):
    data = tmp_path / "data"
    with serve(data, run_jobs=False) as client:
        server = Server(client, client.app.state.store.create_token("alice"))
        job = server.submit().json()
        client.app.state.store.set(job["number"], status=RUNNING, attempts=1)  # as a dead server left it
    with serve(data, run_jobs=False) as client:
        assert Server(client, server.token).job(job["id"])["status"] == "interrupted"
    with serve(data, rerun=False) as client:
        time.sleep(1.0)  # ten looks of the scheduler at the queue
        left = Server(client, server.token).job(job["id"])
        assert left["status"] == "interrupted" and left["stopped"]
    with serve(data) as client:
        assert not Server(client, server.token).job(job["id"])["stopped"]  # it will be rerun
        done = Server(client, server.token).wait(job["id"])
        assert done["status"] == "done" and done["attempts"] == 1
        reader = TrajectoryReader(data / "jobs" / job["id"] / "out" / "scene.trj")
        assert len(reader) == done["frames"] == 16


def test_a_killed_worker_is_retried_once_then_the_job_fails(service: Server):
    job = service.submit({"scene.toml": LONGER}).json()
    os.kill(_running_pid(service, job), signal.SIGKILL)
    done = service.wait(job["id"])
    assert done["status"] == "done" and done["attempts"] == 2
    reader = TrajectoryReader(service.app.state.config.jobs_folder / job["id"] / "out" / "scene.trj")
    assert len(reader) == done["frames"] == 31 and reader.trailing_bytes == 0
    assert list(reader.times) == sorted(set(reader.times))

    job = service.submit({"scene.toml": LONGER}).json()
    os.kill(_running_pid(service, job), signal.SIGKILL)
    while service.job(job["id"])["attempts"] < 2:
        time.sleep(0.05)
    os.kill(_running_pid(service, job), signal.SIGKILL)
    failed = service.wait(job["id"])
    assert failed["status"] == "failed"
    assert failed["error"] == "the worker process died (killed by signal 9) in each of 2 attempts"
