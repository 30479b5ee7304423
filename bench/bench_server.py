"""Load on the job service over loopback: V viewers streaming the live frames of J jobs while status
requests come at R a second.

A real `efabric serve` (uvicorn, worker processes) on a free port over a temporary data folder.
Figures: frame latency p50/p99 from the frame's flush into the job's .trj (seen by a watcher
process polling the file every millisecond) to its arrival at a viewer; the time from submit to a
job's first frame at a viewer; frames/s streamed; frames dropped for slow viewers (and that the
.trj kept every frame); status request latency and refusals; the server's peak memory.
Run: nice .venv/bin/python bench/bench_server.py [--jobs 4] [--viewers 50] [--slow 5] [--json]
(the machine's load matters most: every figure is shared CPU between the server, the workers
and this script's viewers)
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosedError

from efabric.io.frame_stream import decode_frame
from efabric.server.frames import FrameFile, trajectory_candidates
from efabric.server.store import Store
from efabric.server.worker import run_label


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bundle(duration: float, spacing: float) -> bytes:
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as archive:
        archive.writestr("scene.toml", f'[simulation]\nduration = {duration}\n[garment]\nbundled = "skirt"\n'
                                       f"spacing = {spacing}\n")
    return buf.getvalue()


def trajectory(out: str, label: str) -> FrameFile:
    return FrameFile(trajectory_candidates(Path(out), run_label(label)))


def watch_files(outs: list[tuple[str, str]], stop, seen) -> None:
    """A watcher process: the wall time each frame of each job first shows in its trajectory."""
    files = [trajectory(out, label) for out, label in outs]
    times: dict[str, float] = {}
    while not stop.is_set():
        for j, source in enumerate(files):
            n = source.refresh()
            clock = time.time()
            for k in range(n):
                times.setdefault(f"{j}:{k}", clock)
        time.sleep(0.001)
    seen.put(times)


def children(pid: int) -> list[int]:
    """The processes whose parent is `pid` (the server's workers)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    return found


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


async def viewer(url: str, delay: float, received: list, ends: list) -> None:
    try:
        await follow(url, delay, received, ends)
    except ConnectionClosedError as closed:  # a viewer too slow to answer the server's keepalive pings
        ends.append({"type": "closed", "code": closed.rcvd.code if closed.rcvd else closed.sent.code})


async def follow(url: str, delay: float, received: list, ends: list) -> None:
    async with connect(url, max_size=None) as ws:
        async for message in ws:
            clock = time.time()
            if isinstance(message, bytes):
                frame = decode_frame(message)
                received.append((frame.job, frame.index, clock))
                if delay:
                    await asyncio.sleep(delay)
                continue
            data = json.loads(message)
            if data["type"] in ("end", "error"):
                ends.append(data)
                return


def status_process(base: str, headers: dict, ids: list[str], rate: float, stop, out) -> None:
    """`status_load` in a process of its own (spawned), so that the 50 viewers' decoding does not
    slow the request rate; its (code, seconds) pairs go back through the queue `out`."""
    async def main() -> list:
        done, results = asyncio.Event(), []

        async def watch_stop() -> None:
            while not stop.is_set():
                await asyncio.sleep(0.05)
            done.set()

        watcher = asyncio.create_task(watch_stop())
        await status_load(base, headers, ids, rate, done, results)
        await watcher
        return results

    out.put(asyncio.run(main()))


async def status_load(base: str, headers: dict, ids: list[str], rate: float, stop: asyncio.Event,
                      results: list) -> None:
    pool = httpx.Limits(max_connections=20)
    async with httpx.AsyncClient(base_url=base, headers=headers, limits=pool, timeout=30) as c:
        async def one(job_id: str) -> None:
            t0 = time.perf_counter()
            try:
                code = (await c.get(f"/api/v1/jobs/{job_id}")).status_code
            except httpx.TimeoutException:
                code = 0  # no answer within the client's 30 s
            except httpx.TransportError:
                code = -1  # the connection failed (a keep-alive closed as the request went out)
            results.append((code, time.perf_counter() - t0))

        pending, k = set(), 0
        start = time.perf_counter()
        while not stop.is_set():
            k += 1
            pending.add(asyncio.create_task(one(ids[k % len(ids)])))
            pending = {p for p in pending if not p.done()}
            await asyncio.sleep(max(0.0, start + k / rate - time.perf_counter()))
        await asyncio.gather(*pending)


async def run(args, base: str, token: str, data: Path, server_pid: int) -> dict:
    headers = {"Authorization": f"Bearer {token}"}
    payload = bundle(args.duration, args.spacing)
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=60) as client:
        submitted, jobs = [], []
        for k in range(args.jobs):
            submitted.append(time.time())
            response = await client.post("/api/v1/jobs", files={"bundle": ("b.zip", payload)},
                                         data={"label": f"bench {k}"})
            response.raise_for_status()
            jobs.append(response.json())
    outs = [(str(data / "jobs" / j["id"] / "out"), j["label"]) for j in jobs]
    context = multiprocessing.get_context("spawn")
    stop_watch, seen = context.Event(), context.Queue()
    watcher = context.Process(target=watch_files, args=(outs, stop_watch, seen))
    watcher.start()
    received: list[list] = [[] for _ in range(args.viewers)]
    ends: list[dict] = []
    ws_base = base.replace("http", "ws")
    viewers = [asyncio.create_task(viewer(f"{ws_base}/api/v1/jobs/{jobs[v % args.jobs]['id']}/frames"
                                          f"?token={token}&max_behind={args.max_behind}",
                                          args.slow_delay if v < args.slow else 0.0,
                                          received[v], ends))
               for v in range(args.viewers)]
    stop_load, load_out, load_start = context.Event(), context.Queue(), time.perf_counter()
    load = context.Process(target=status_process, args=(base, headers, [j["id"] for j in jobs],
                                                        args.status_rate, stop_load, load_out))
    load.start()
    peak_server = peak_workers = 0.0
    while not all(v.done() for v in viewers):
        peak_server = max(peak_server, rss_mb(server_pid))
        peak_workers = max(peak_workers, sum(rss_mb(p) for p in children(server_pid)))
        await asyncio.sleep(0.2)
    stop_load.set()
    statuses = load_out.get(timeout=120)
    load.join()
    load_span = time.perf_counter() - load_start
    await asyncio.gather(*viewers)
    stop_watch.set()
    flushed = seen.get(timeout=30)
    watcher.join()
    async with httpx.AsyncClient(base_url=base, headers=headers) as client:
        final = [(await client.get(f"/api/v1/jobs/{j['id']}")).json() for j in jobs]

    number_to_job = {j["number"]: k for k, j in enumerate(jobs)}
    latencies, first = [], [np.inf] * args.jobs
    for frames in received[args.slow:]:
        for number, index, clock in frames:
            j = number_to_job[number]
            first[j] = min(first[j], clock)
            key = f"{j}:{index}"
            if key in flushed:
                latencies.append(clock - flushed[key])
    total = sum(len(f) for f in received)
    span = max(c for f in received for _, _, c in f) - min(c for f in received for _, _, c in f)
    fast = [f for v, f in enumerate(received) if v >= args.slow]
    codes = [c for c, _ in statuses]
    trj_frames = [trajectory(out, label).refresh() for out, label in outs]
    return {
        "jobs": args.jobs, "viewers": args.viewers, "slow_viewers": args.slow,
        "slow_delay_s": args.slow_delay, "workers": args.workers,
        "simulated_seconds_per_job": args.duration, "spacing_m": args.spacing,
        "job_status": sorted({f["status"] for f in final}),
        "frames_per_job_trj": trj_frames, "frames_per_job_reported": [f["frames"] for f in final],
        "max_behind": args.max_behind,
        "frame_latency_ms_p50": 1e3 * float(np.percentile(latencies, 50)),
        "frame_latency_ms_p99": 1e3 * float(np.percentile(latencies, 99)),
        "frame_latency_ms_max": 1e3 * float(np.max(latencies)),
        "submit_to_first_frame_s": [round(first[j] - submitted[j], 2) for j in range(args.jobs)],
        "frames_streamed": total, "frames_per_second_streamed": total / span if span else None,
        "fast_viewers_missing_frames": sum(len(f) != trj_frames[number_to_job[f[0][0]]] for f in fast if f),
        "frames_dropped_for_slow_viewers": sum(e.get("dropped", 0) for e in ends),
        "viewers_closed_by_keepalive": sum(e["type"] == "closed" for e in ends),
        "duplicate_frames": sum(len(f) - len({(n, i) for n, i, _ in f}) for f in received),
        "status_requests": len(statuses), "status_per_second": len(statuses) / load_span,
        "status_ok": codes.count(200), "status_429": codes.count(429),
        "status_timeouts": codes.count(0), "status_connection_errors": codes.count(-1),
        "status_latency_ms_p50": 1e3 * float(np.percentile([t for _, t in statuses], 50)),
        "status_latency_ms_p99": 1e3 * float(np.percentile([t for _, t in statuses], 99)),
        "server_peak_rss_mb": round(peak_server, 1), "workers_peak_rss_mb": round(peak_workers, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--viewers", type=int, default=50)
    parser.add_argument("--slow", type=int, default=5, help="viewers that take --slow-delay over each frame")
    parser.add_argument("--slow-delay", type=float, default=1.0, help="seconds a slow viewer takes a frame")
    parser.add_argument("--workers", type=int, default=4)
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per job")
    parser.add_argument("--spacing", type=float, default=0.06)
    parser.add_argument("--status-rate", type=float, default=200.0)
    parser.add_argument("--max-behind", type=int, default=10, help="frames a viewer may lag before skipping")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        data.mkdir()
        store = Store(f"sqlite:///{data / 'jobs.sqlite'}")
        token = store.create_token("bench")
        store.close()
        port = free_port()
        server = subprocess.Popen([sys.executable, "-m", "efabric", "serve", "--data", str(data), "--port",
                                   str(port), "--workers", str(args.workers), "--rate", "10000", "--burst",
                                   "10000"], stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        base = f"http://127.0.0.1:{port}"
        try:
            deadline = time.time() + 60
            while time.time() < deadline:
                try:
                    if httpx.get(f"{base}/api/v1/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.2)
            figures = asyncio.run(run(args, base, token, data, server.pid))
        finally:
            server.terminate()
            server.wait(30)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            print(f"{key:34s} {value}")


if __name__ == "__main__":
    main()
