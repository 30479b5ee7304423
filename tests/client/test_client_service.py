"""The SDK and the client commands against a real server: frames streamed equal to the server's own
.trj, a resumed stream, the results downloaded, and one-line errors."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import numpy as np
import pytest

from efabric.cli.main import run
from efabric.client import AsyncClient, Client, bundle_scene
from efabric.errors import ServiceError
from efabric.io.trj import TrajectoryReader
from tests.client.conftest import LiveServer, free_port


def _assert_frames_match(frames, reader: TrajectoryReader) -> None:
    for frame in frames:
        assert frame.time == reader.time(frame.index)
        assert np.abs(frame.positions - reader[frame.index]).max() <= frame.tolerance + 1e-7


def test_the_skirt_streamed_through_the_sdk_equals_the_servers_trajectory(live_server: LiveServer,
                                                                          skirt_scene, tmp_path):
    with Client(live_server.url, live_server.token) as client:
        job = client.submit(skirt_scene, label="skirt")
        assert job.status == "queued" and job.label == "skirt"
        first = []
        with client.frames(job.id) as stream:
            for frame in stream:
                first.append(frame)
                if len(first) == 6:
                    break  # a viewer that goes away and comes back
        resumed = client.frames(job.id, from_=6)
        rest = list(resumed)
        done = client.wait(job.id, poll=0.2, timeout=300)
        files = client.download_all(job.id, tmp_path / "results")
    assert done.status == "done" and done.error is None
    assert sorted(p.name for p in files) == sorted(done.files) and "skirt.trj" in done.files
    reader = TrajectoryReader(tmp_path / "results" / "skirt.trj")
    assert len(reader) == done.frames == resumed.end["frames"] > 6 and resumed.end["status"] == "done"
    assert [f.index for f in first + rest] == list(range(len(reader)))
    assert all(f.job == done.number and f.positions.shape == (reader.topology.n_vertices, 3) for f in rest)
    np.testing.assert_array_equal(stream.triangles, reader.topology.triangles)
    _assert_frames_match(first + rest, reader)
    assert json.loads((tmp_path / "results" / "summary.json").read_text()) == done.summary


def test_the_async_client_streams_float32_frames_from_k(live_server: LiveServer, skirt_scene, tmp_path):
    async def follow():
        async with AsyncClient(live_server.url, live_server.token) as client:
            job = await client.submit(bundle_scene(skirt_scene), label="async")
            async with client.frames(job.id, from_=3, encoding="float32") as stream:
                frames = [f async for f in stream]
            done = await client.wait(job.id, poll=0.2, timeout=300)
            trj = await client.download(job.id, "async.trj", tmp_path)
            page = await client.jobs(0, 500)
        async with AsyncClient(live_server.url, "not-a-token") as stranger:
            for refused in (stranger.job(job.id), stranger.frames(job.id).open()):
                with pytest.raises(ServiceError, match="API token"):
                    await refused
        return stream, frames, done, trj, page

    stream, frames, done, trj, page = asyncio.run(follow())
    reader = TrajectoryReader(trj)
    assert stream.hello["from"] == 3 and [f.index for f in frames] == list(range(3, len(reader)))
    assert all(np.array_equal(f.positions, reader[f.index]) for f in frames)
    assert done.id in [j.id for j in page.jobs] and page.total >= 1


def test_submit_watch_writes_the_results_and_watch_keeps_the_frames(live_server: LiveServer, skirt_scene,
                                                                    tmp_path, capsys):
    server = ["--server", live_server.url, "--token", live_server.token]
    out = tmp_path / "out"
    code = run(["submit", str(skirt_scene), *server, "--watch", "-o", str(out), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == (3 if report["failed_checks"] else 0)
    assert report == {**json.loads((out / "summary.json").read_text()), "files": report["files"]}
    assert sorted(report["files"]) == sorted(str(p) for p in out.iterdir())
    assert {"skirt.trj", "skirt.png", "summary.json"} <= {p.name for p in out.iterdir()}
    assert run(["jobs", *server, "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    summary = {k: v for k, v in report.items() if k != "files"}
    job = next(j for j in listed["jobs"] if j["summary"] == summary)
    kept = tmp_path / "kept.trj"
    assert run(["watch", job["id"], *server, "--from", "2", "-o", str(kept), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    reference = TrajectoryReader(out / "skirt.trj")
    received = TrajectoryReader(kept)
    assert figures["frames_received"] == len(received) == len(reference) - 2
    assert figures["frames_in_trajectory"] == len(reference)
    assert figures["status"] == "done" and figures["first_frame"] == 2 and figures["dropped"] == 0
    np.testing.assert_array_equal(received.topology.triangles, reference.topology.triangles)
    for k in range(len(received)):
        positions = reference[k + 2]
        step = np.ptp(positions, axis=0).max() / 65535
        assert received.time(k) == reference.time(k + 2)
        assert np.abs(received[k] - positions).max() <= step + 1e-7


def test_a_bad_token_and_another_owners_job_are_one_line_errors(live_server: LiveServer, skirt_scene, capsys):
    with Client(live_server.url, "not-a-token") as client, pytest.raises(ServiceError) as err:
        client.jobs()
    assert err.value.status == 401 and "API token" in err.value.message()
    with Client(live_server.url, live_server.token) as alice:
        job = alice.submit(skirt_scene)
        alice.cancel(job.id)
    with Client(live_server.url, live_server.token_for("bob")) as bob:
        with pytest.raises(ServiceError) as err:
            bob.job(job.id)
        assert err.value.status == 404
        with pytest.raises(ServiceError) as err:
            bob.job("../jobs")  # an id is one path segment, not a way to another route
        assert err.value.status == 404
        with pytest.raises(ServiceError, match="no job"):
            list(bob.frames(job.id))
    assert run(["jobs", "--server", live_server.url, "--token", "not-a-token"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efabric: ") and "(HTTP 401)" in lines[0]


def test_an_unreachable_server_is_one_line_naming_it(skirt_scene, capsys):
    url = f"http://127.0.0.1:{free_port()}"
    with Client(url, "t") as client, pytest.raises(ServiceError, match=f"cannot reach the server at {url}"):
        client.job("x")
    with pytest.raises(ServiceError, match=f"cannot reach the server at {url}"):
        Client(url, "t").frames("x").open()
    assert run(["submit", str(skirt_scene), "--server", url, "--token", "t", "--watch"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"efabric: cannot reach the server at {url} ({lines[0].split('(', 1)[1]}"]


def test_a_result_name_that_is_not_a_plain_file_name_is_refused(live_server: LiveServer, tmp_path):
    with Client(live_server.url, live_server.token) as client:
        for name in ("../x.trj", "a/b", "..", ""):
            with pytest.raises(ServiceError, match="not a plain file name"):
                client.download("x", name, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_submit_prints_the_job_and_a_watched_job_cancelled_is_one_line_exit_2(live_server: LiveServer,
                                                                              skirt_scene, tmp_path, capsys):
    server = ["--server", live_server.url, "--token", live_server.token]
    long = tmp_path / "long.toml"
    long.write_text(skirt_scene.read_text().replace("duration = 0.5", "duration = 30"))
    assert run(["submit", str(long), *server, "--json"]) == 0
    busy = json.loads(capsys.readouterr().out)
    assert busy["status"] == "queued" and busy["label"] == "long" and busy["id"]
    out = tmp_path / "out"
    code = []
    watching = threading.Thread(target=lambda: code.append(
        run(["submit", str(skirt_scene), *server, "--label", "cancel-me", "--watch", "-o", str(out)])))
    watching.start()
    with Client(live_server.url, live_server.token) as client:
        deadline = time.monotonic() + 60
        while not (mine := [j for j in client.jobs(0, 500).jobs if j.label == "cancel-me"]):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        client.cancel(mine[0].id)  # queued behind the long job: its stream ends without a frame
        watching.join(120)
        client.cancel(busy["id"])
    assert code == [2] and not out.exists()
    assert capsys.readouterr().err.splitlines() == [f"efabric: {skirt_scene}: job {mine[0].id} cancelled"]


def test_batch_watch_downloads_each_variant_then_a_read_link_reads_one(live_server: LiveServer, skirt_scene,
                                                                        tmp_path, capsys):
    server = ["--server", live_server.url, "--token", live_server.token]
    variants = tmp_path / "variants.json"
    variants.write_text(json.dumps([{"label": "coarse", "set": {"garment.spacing": 0.1}},
                                    {"label": "silk", "set": {"materials.default": "silk"}}]))
    out = tmp_path / "out"
    code = run(["batch", str(skirt_scene), str(variants), *server, "--watch", "-o", str(out), "--json",
                "--allow-crossings"])
    jobs = json.loads(capsys.readouterr().out)["jobs"]
    assert code == 0 and [(j["label"], j["status"]) for j in jobs] == [("coarse", "done"), ("silk", "done")]
    for job in jobs:
        assert sorted(p.name for p in (out / job["label"]).iterdir()) == sorted(job["files"])
        assert json.loads((out / job["label"] / "summary.json").read_text()) == job["summary"]
        assert len(TrajectoryReader(out / job["label"] / f"{job['label']}.trj")) == job["frames"] > 0

    coarse, silk = (job["id"] for job in jobs)
    with Client(live_server.url, live_server.token) as client:
        link = client.link(coarse)
        assert link.token in link.url
        with Client(live_server.url, read=link.token) as reader:
            trj = reader.download(coarse, "coarse.trj", tmp_path / "shared.trj")
            frames = list(reader.frames(coarse, encoding="float32"))
            with pytest.raises(ServiceError) as err:
                reader.job(silk)
            assert err.value.status == 404
        assert run(["watch", coarse, "--server", live_server.url, "--read", link.token, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["frames_received"] == len(frames)
        reference = TrajectoryReader(trj)
        assert [f.index for f in frames] == list(range(len(reference))) and len(reference) > 0
        assert all(np.array_equal(f.positions, reference[f.index]) for f in frames)
        client.delete(silk)
        with pytest.raises(ServiceError, match="no job") as err:
            client.job(silk)
        assert err.value.status == 404 and silk not in [j.id for j in client.jobs(0, 500).jobs]

    variants.write_text(json.dumps([{"label": "../up", "set": {}}]))
    with Client(live_server.url, live_server.token) as client:
        before = client.jobs().total
        assert run(["batch", str(skirt_scene), str(variants), *server]) == 2
        assert client.jobs().total == before
    assert capsys.readouterr().err == f"efabric: {variants}: 0.label: every variant needs a label that can " \
                                      "name a folder (no / or ..)\n"
