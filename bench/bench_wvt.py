"""Benchmark of the .wvt codec: ratios at 1 mm against raw float32 and two baselines, rate-distortion
with the KG error, and decode speed at 10,000 vertices. Prints a table, or JSON with --json.

Sequences are cloth animations made here by a small position-based-dynamics simulator (a cape in
gusting wind pinned to a moving bar; a sheet settling over a sphere, like a dressing run), a sheet
draping under gravity with efabric's implicit solver when the mechanics core is in the tree, and any
.trj given with --trj (the dressing demo's skirt and dress: `efabric demo --garment skirt -o DIR
--duration 18`). Those also get a rate-distortion table and their .glb sizes with and without meshopt.
Usage: python bench/bench_wvt.py [--json] [--quick] [--speed-only] [--trj A.trj B.trj ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zstandard

from efabric.errors import EfabricError
from efabric.io import wvt
from efabric.io.animation import (
    Animation,
    Topology,
    kg_error,
    max_vertex_error,
    raw_float32_bytes,
    rms_vertex_error,
)
from efabric.io.gltf import glb_bytes, glb_document
from efabric.io.trj import TrajectoryWriter, read_trj
from efabric.physics.grid import rectangle_mesh

TOLERANCES_MM = (0.1, 0.5, 1.0, 2.0, 5.0)


def _constraints(nx: int, ny: int) -> np.ndarray:
    """Structural, shear and bending vertex pairs of an nx x ny grid (row-major vertex numbering)."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    pairs = [(idx[:, :-1], idx[:, 1:]), (idx[:-1, :], idx[1:, :]), (idx[:-1, :-1], idx[1:, 1:]),
             (idx[:-1, 1:], idx[1:, :-1]), (idx[:, :-2], idx[:, 2:]), (idx[:-2, :], idx[2:, :])]
    return np.concatenate([np.stack([a.ravel(), b.ravel()], 1) for a, b in pairs])


def pbd_cloth(nx: int, size: float, frames: int, fps: float, scene: str, seed: int = 0) -> Animation:
    """Position-based dynamics (Jacobi distance constraints, sphere collider), float32 frames."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.linspace(0, size, nx), np.linspace(0, size, nx))
    uv = np.stack([gx.ravel(), gy.ravel()], 1)
    n = nx * nx
    pairs = _constraints(nx, nx)
    if scene == "cape":
        x = np.stack([uv[:, 0] - size / 2, np.zeros(n), 1.8 - uv[:, 1]], 1)
        pinned = np.flatnonzero(uv[:, 1] == 0)
        centre, radius = np.array([0.0, 0.25, 1.0]), 0.3
    else:
        x = np.stack([uv[:, 0] - size / 2, uv[:, 1] - size / 2, np.full(n, 1.0)], 1)
        pinned = np.array([0, nx - 1])
        centre, radius = np.array([0.0, 0.0, 0.6]), 0.3
    rest = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
    pin0 = x[pinned].copy()
    v = np.zeros_like(x)
    sub, iters = 4, 6
    dt = 1.0 / fps / sub
    gust_phase = rng.uniform(0, 2 * np.pi, 3)
    out = np.zeros((frames, n, 3), np.float32)
    count = np.bincount(pairs.ravel(), minlength=n)[:, None].astype(float)
    t = 0.0
    for f in range(frames):
        for _ in range(sub):
            t += dt
            acc = np.array([0.0, 0.0, -9.81])
            if scene == "cape":
                gust = 3.0 * (1 + np.sin(0.7 * t + gust_phase[0]))
                gust *= 0.6 + 0.4 * np.sin(2.3 * t + gust_phase[1])
                wind = np.array([0.3 * np.sin(0.4 * t), gust, 0.0])
                v += dt * (acc + 0.5 * wind[None] * (1 + 0.3 * np.sin(4 * uv[:, :1] + 3 * t)))
            else:
                v += dt * acc
            v *= 0.995
            p = x + dt * v
            for _ in range(iters):
                d = p[pairs[:, 1]] - p[pairs[:, 0]]
                length = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
                corr = (0.5 * (length - rest) / length)[:, None] * d
                delta = np.zeros_like(p)
                for c in range(3):
                    delta[:, c] = np.bincount(pairs[:, 0], corr[:, c], n)
                    delta[:, c] -= np.bincount(pairs[:, 1], corr[:, c], n)
                p += 1.5 * delta / count
                r = p - centre
                dist = np.linalg.norm(r, axis=1)
                inside = dist < radius
                p[inside] = centre + r[inside] * (radius / dist[inside])[:, None]
                if scene == "cape":
                    yaw = 0.5 * np.sin(0.5 * t)
                    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
                    p[pinned] = pin0 @ rot.T + np.array([0.4 * np.sin(0.3 * t), 0.6 * np.sin(0.2 * t), 0.0])
                else:
                    p[pinned] = pin0
            v = (p - x) / dt
            x = p
        out[f] = x
    tris = rectangle_mesh(size, size, nx - 1, nx - 1)[1]
    return Animation(Topology.plain(tris, uv), np.arange(frames) / fps, out)


def implicit_drape(seconds: float, fps: float = 30.0) -> Animation | None:
    """A 1 m cotton sheet pinned at two corners falling under gravity, simulated by efabric's mechanics
    core (membrane + bending + gravity, backward Euler) and recorded through a .trj file; None if absent."""
    try:
        from efabric.lab.library import resolve_material
        from efabric.physics.forces.bending import BendingForce
        from efabric.physics.forces.loads import Gravity
        from efabric.physics.forces.membrane import MembraneForce
        from efabric.physics.model import build_cloth_model
        from efabric.physics.simulation import OnFrame, Simulation, simulate
        from efabric.physics.solvers.implicit import BackwardEuler
    except ImportError:
        return None
    v2, tris = rectangle_mesh(1.0, 1.0, 16, 16)
    n = len(v2)
    fixed = np.zeros(n, bool)
    fixed[[int(np.argmin(v2[:, 0] + v2[:, 1])), int(np.argmin(-v2[:, 0] + v2[:, 1]))]] = True
    model = build_cloth_model(v2, tris, resolve_material("cotton-shirting"), fixed=fixed)
    solver = BackwardEuler(model, [MembraneForce(model), BendingForce(model), Gravity(model)])
    topo = Topology.plain(tris, v2)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "drape.trj"
        with TrajectoryWriter(path, topo) as w:
            try:
                sim = Simulation(solver, model.state(np.column_stack([v2, np.full(n, 1.0)])))
                simulate(sim, seconds, 1.0 / (2 * fps), frame_dt=1.0 / fps,
                         observers=[OnFrame(lambda s: w.write(s.t, s.x))])
            except EfabricError as err:  # the frames written before the failure stay readable
                print(f"(implicit drape stopped early: {err}; using the frames written before it)",
                      file=sys.stderr)
        anim = read_trj(path)
    return anim if anim.n_frames >= 16 else None


def upsample(anim: Animation, nx_from: int, nx_to: int) -> Animation:
    """Bilinear resampling of a square-grid animation to nx_to x nx_to vertices (for decode-speed runs)."""
    s = np.linspace(0, nx_from - 1, nx_to)
    i0 = np.minimum(s.astype(int), nx_from - 2)
    w = np.zeros((nx_to, nx_from))
    w[np.arange(nx_to), i0] = 1 - (s - i0)
    w[np.arange(nx_to), i0 + 1] = s - i0
    g = anim.positions.reshape(anim.n_frames, nx_from, nx_from, 3)
    pos = np.einsum("ai,fijc,bj->fabc", w, g, w, optimize=True).reshape(anim.n_frames, -1, 3)
    v2, tris = rectangle_mesh(1.0, 1.0, nx_to - 1, nx_to - 1)
    return Animation(Topology.plain(tris, v2), anim.times, pos.astype(np.float32))


def zstd_raw(anim: Animation) -> int:
    """Baseline B0: zstd -19 on the raw float32 frames (frame-major, as stored in a .trj)."""
    return len(zstandard.ZstdCompressor(level=19).compress(anim.positions.tobytes()))


def grid_order2(anim: Animation, tolerance: float) -> tuple[int, np.ndarray]:
    """Baseline B1: grid step 2 tol / sqrt(3) (max error <= tol), order-2 temporal prediction, zstd -19."""
    step = 2.0 * tolerance / np.sqrt(3.0) * (1 - 1e-6)
    q = np.rint(anim.positions.astype(np.float64) / step).astype(np.int64)
    pred = np.zeros_like(q)
    pred[1] = q[0]
    pred[2:] = 2 * q[1:-1] - q[:-2]
    res = (q - pred).transpose(1, 2, 0)  # trajectory-major
    top = np.abs(res).max()
    dt = np.int8 if top < 128 else np.int16 if top < 32768 else np.int32
    size = len(zstandard.ZstdCompressor(level=19).compress(res.astype(dt).tobytes()))
    return size, (q * step).astype(np.float32)


def measure(name: str, anim: Animation) -> dict:
    raw = raw_float32_bytes(anim)
    t0 = time.perf_counter()
    data = wvt.encode(anim, 1e-3)
    enc_s = time.perf_counter() - t0
    dec = wvt.decode(data).animation.positions
    b1, b1_pos = grid_order2(anim, 1e-3)
    b0 = zstd_raw(anim)
    frames_v = anim.n_frames * anim.n_vertices
    row = {
        "sequence": name, "vertices": anim.n_vertices, "frames": anim.n_frames,
        "codec": wvt.read_header(data).wavelet,
        "raw_bytes": raw, "wvt_bytes": len(data), "ratio_vs_raw": raw / len(data),
        "b0_zstd_raw_bytes": b0, "b0_ratio": raw / b0, "b1_grid_order2_bytes": b1, "b1_ratio": raw / b1,
        "gain_vs_b0": b0 / len(data), "gain_vs_b1": b1 / len(data),
        "max_error_mm": 1e3 * max_vertex_error(dec, anim.positions),
        "rms_error_mm": 1e3 * rms_vertex_error(dec, anim.positions),
        "kg_error_pct": kg_error(anim.positions, dec),
        "b1_max_error_mm": 1e3 * max_vertex_error(b1_pos, anim.positions),
        "b1_kg_error_pct": kg_error(anim.positions, b1_pos),
        "bpvf": 8 * len(data) / frames_v, "b1_bpvf": 8 * b1 / frames_v, "encode_s": enc_s,
    }
    return row


def rate_distortion(name: str, anim: Animation) -> list[dict]:
    rows = []
    frames_v = anim.n_frames * anim.n_vertices
    for mm in TOLERANCES_MM:
        data = wvt.encode(anim, mm * 1e-3)
        dec = wvt.decode(data).animation.positions
        b1, b1_pos = grid_order2(anim, mm * 1e-3)
        rows.append({
            "sequence": name, "tolerance_mm": mm, "codec": wvt.read_header(data).wavelet,
            "bpvf": 8 * len(data) / frames_v,
            "ratio_vs_raw": raw_float32_bytes(anim) / len(data),
            "max_error_mm": 1e3 * max_vertex_error(dec, anim.positions),
            "rms_error_mm": 1e3 * rms_vertex_error(dec, anim.positions),
            "kg_error_pct": kg_error(anim.positions, dec),
            "b1_bpvf": 8 * b1 / frames_v, "b1_kg_error_pct": kg_error(anim.positions, b1_pos),
        })
    return rows


def glb_sizes(name: str, anim: Animation) -> dict:
    frames = list(range(anim.n_frames))
    plain = len(glb_bytes(*glb_document(anim, frames, compress=False)))
    packed = len(glb_bytes(*glb_document(anim, frames)))
    return {"sequence": name, "plain_bytes": plain, "meshopt_bytes": packed,
            "meshopt_fraction": packed / plain}


def decode_speed(anim: Animation, repeats: int = 5, threads: tuple[int, ...] = (1, 2)) -> dict:
    """Best of `repeats` decodes with each thread count (alternating), in wall and in CPU seconds (a
    shared machine inflates the wall; CPU time sums over threads), with the load average before."""
    data = wvt.encode(anim, 1e-3, level=9)
    wvt.decode(data)  # compile
    load = os.getloadavg()[0]
    runs: dict[int, list[tuple[float, float]]] = {k: [] for k in threads}
    for _ in range(repeats):
        for k in threads:
            runs[k].append(_timed(lambda k=k: wvt.decode(data, threads=k)))
    rows = []
    for k, times in runs.items():
        wall, cpu = (min(t) for t in zip(*times, strict=True))
        rows.append({"threads": k, "decode_s": wall, "decode_cpu_s": cpu,
                     "frames_per_s": anim.n_frames / wall, "frames_per_cpu_s": anim.n_frames / cpu})
    return {"vertices": anim.n_vertices, "frames": anim.n_frames, "codec": wvt.read_header(data).wavelet,
            "bytes": len(data), "load_average_1min": load, "runs": rows}


def _timed(fn) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    ap.add_argument("--quick", action="store_true", help="shorter sequences (a smoke run)")
    ap.add_argument("--trj", nargs="*", default=[], help="also measure these trajectories (e.g. the demo's)")
    ap.add_argument("--speed-only", action="store_true", help="only the decode speed at 10,000 vertices")
    args = ap.parse_args()
    frames = 150 if args.quick else 600
    if args.speed_only:
        speed = decode_speed(upsample(pbd_cloth(40, 1.2, frames, 30.0, "cape"), 40, 100))
        print(json.dumps({"decode_speed_10k": speed}, indent=1)) if args.json else _print_speed(speed)
        return
    seqs = {"cape-wind 40x40": pbd_cloth(40, 1.2, frames, 30.0, "cape"),
            "settle-sphere 20x20": pbd_cloth(20, 1.0, frames * 6 // 10, 20.0, "settle")}
    drape = implicit_drape(1.0 if args.quick else 2.0)
    if drape is not None:
        seqs["implicit-drape 17x17"] = drape
    else:
        print("(efabric.physics mechanics core not in the tree: implicit drape skipped)", file=sys.stderr)
    for path in args.trj:
        seqs[Path(path).name] = read_trj(path)
    table = [measure(k, a) for k, a in seqs.items()]
    demos = [Path(path).name for path in args.trj]
    rd = [row for name in ["cape-wind 40x40", *demos] for row in rate_distortion(name, seqs[name])]
    glb = [glb_sizes(name, seqs[name]) for name in demos]
    big = upsample(seqs["cape-wind 40x40"], 40, 100)
    speed = decode_speed(big)
    result = {"at_1mm": table, "rate_distortion": rd, "glb": glb, "decode_speed_10k": speed}
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print("At 1 mm maximum vertex error (ratios vs raw float32 = 96 bpvf)")
    _table(table, [("sequence", "sequence", ""), ("vertices", "vertices", "d"), ("frames", "frames", "d"),
                   ("codec", "codec", ""), ("wvt", "ratio_vs_raw", ".1f"), ("B0 zstd", "b0_ratio", ".2f"),
                   ("B1 grid2", "b1_ratio", ".1f"),
                   ("vs B0", "gain_vs_b0", ".1f"), ("vs B1", "gain_vs_b1", ".2f"),
                   ("max mm", "max_error_mm", ".3f"), ("rms mm", "rms_error_mm", ".3f"),
                   ("KG %", "kg_error_pct", ".3f"), ("bpvf", "bpvf", ".2f"), ("B1 bpvf", "b1_bpvf", ".2f"),
                   ("enc s", "encode_s", ".1f")])
    print("\nRate-distortion (wvt vs B1 at the same maximum error)")
    _table(rd, [("sequence", "sequence", ""), ("tol mm", "tolerance_mm", ".1f"), ("codec", "codec", ""),
                ("bpvf", "bpvf", ".2f"),
                ("ratio", "ratio_vs_raw", ".1f"),
                ("max mm", "max_error_mm", ".3f"), ("rms mm", "rms_error_mm", ".3f"),
                ("KG %", "kg_error_pct", ".3f"), ("B1 bpvf", "b1_bpvf", ".2f"),
                ("B1 KG %", "b1_kg_error_pct", ".3f")])
    if glb:
        print("\n.glb of every frame (morph targets, KHR_mesh_quantization)")
        _table(glb, [("sequence", "sequence", ""), ("plain bytes", "plain_bytes", "d"),
                     ("meshopt bytes", "meshopt_bytes", "d"), ("meshopt / plain", "meshopt_fraction", ".3f")])
    _print_speed(speed)


def _print_speed(speed: dict) -> None:
    print(f"\nDecode ({speed['codec']} codec, {speed['bytes']} bytes): {speed['vertices']} vertices x "
          f"{speed['frames']} frames, load average {speed['load_average_1min']:.1f} before")
    for run in speed["runs"]:
        print(f"  {run['threads']} thread(s): {run['decode_s'] * 1e3:.1f} ms wall = "
              f"{run['frames_per_s']:.0f} frames/s; {run['decode_cpu_s'] * 1e3:.1f} ms CPU = "
              f"{run['frames_per_cpu_s']:.0f} frames/s")


def _table(rows: list[dict], columns: list[tuple[str, str, str]]) -> None:
    """Print rows as aligned columns (title, key, format spec)."""
    cells = [[format(r[key], spec) for _, key, spec in columns] for r in rows]
    width = [max(len(c[0]), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    print("  ".join(f"{c[0]:>{w}}" for c, w in zip(columns, width, strict=True)))
    for row in cells:
        print("  ".join(f"{v:>{w}}" for v, w in zip(row, width, strict=True)))


if __name__ == "__main__":
    main()
