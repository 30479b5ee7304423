"""Command line for results: compress, decompress, export, info (.trj / .wvt)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from efabric.errors import ConfigError, FormatError
from efabric.io import trj, wvt
from efabric.io.animation import Animation, raw_float32_bytes

FORMATS = ("glb", "wrl", "iv", "obj", "3ds")
JSON_OPT = typer.Option(False, "--json", help="Print the figures as JSON.")


def read_animation(path: Path, *, partial: bool = False) -> Animation:
    """A .trj or .wvt file, told apart by its magic bytes."""
    head = _head(path)
    if trj.is_trj(head):
        return trj.read_trj(path)
    if wvt.is_wvt(head):
        return wvt.read_wvt(path, partial=partial).animation
    raise FormatError("neither a .trj nor a .wvt file (unknown magic bytes)", path=path)


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(16)
    except OSError as err:
        raise FormatError(f"cannot read: {err.strerror}", path=path) from err


def _emit(as_json: bool, data: dict, line: str) -> None:
    typer.echo(json.dumps(data, indent=2) if as_json else line)


def _output_folder(out: Path) -> None:
    if not out.parent.is_dir():
        raise ConfigError("the output folder does not exist", path=out.parent)


def compress(
    src: Path = typer.Argument(..., help="Input .trj trajectory."),
    out: Path = typer.Option(..., "-o", "--out", help="Output .wvt file."),
    tolerance: float = typer.Option(1e-3, "--tolerance", min=1e-5, max=0.1,
                                    help="Guaranteed maximum vertex error, m."),
    as_json: bool = JSON_OPT,
) -> None:
    """Wavelet-compress a trajectory with a guaranteed maximum vertex error (default 1 mm)."""
    if not trj.is_trj(_head(src)):
        raise FormatError("not a .trj file (wrong magic bytes)", path=src)
    _output_folder(out)
    anim = trj.read_trj(src)
    t0 = time.perf_counter()
    data = wvt.encode(anim, tolerance)
    seconds = time.perf_counter() - t0
    wvt.write_wvt(out, data)
    header = wvt.read_header(data, path=out)
    frames_vertices = max(anim.n_frames * anim.n_vertices, 1)
    in_bytes = src.stat().st_size
    figures = {
        "input_bytes": in_bytes, "output_bytes": len(data), "ratio": in_bytes / len(data),
        "max_error_m": header.max_error, "rms_error_m": header.rms_error,
        "bits_per_vertex_frame": 8 * len(data) / frames_vertices,
        "raw_float32_bytes": raw_float32_bytes(anim),
        "ratio_vs_raw_float32": raw_float32_bytes(anim) / len(data),
        "tolerance_m": tolerance, "frames": anim.n_frames, "vertices": anim.n_vertices, "encode_s": seconds,
    }
    _emit(as_json, figures, f"{out}: {in_bytes} -> {len(data)} bytes ({figures['ratio']:.1f}:1), "
          f"max error {1e3 * header.max_error:.3f} mm, rms {1e3 * header.rms_error:.3f} mm, "
          f"{figures['bits_per_vertex_frame']:.2f} bits per vertex per frame")


def decompress(
    src: Path = typer.Argument(..., help="Input .wvt file."),
    out: Path = typer.Option(..., "-o", "--out", help="Output .trj trajectory."),
    partial: bool = typer.Option(False, "--partial",
                                 help="Accept a cut stream and decode the coarser animation it holds."),
    as_json: bool = JSON_OPT,
) -> None:
    """Decode a .wvt file back into a .trj trajectory."""
    if not wvt.is_wvt(_head(src)):
        raise FormatError("not a .wvt file (wrong magic bytes)", path=src)
    _output_folder(out)
    dec = wvt.read_wvt(src, partial=partial)
    trj.write_trj(out, dec.animation)
    figures = {"frames": dec.animation.n_frames, "vertices": dec.animation.n_vertices,
               "output_bytes": out.stat().st_size, "chunks_read": dec.chunks_read,
               "chunks_total": dec.header.n_chunks, "complete": dec.complete}
    _emit(as_json, figures, f"{out}: {figures['frames']} frames of {figures['vertices']} vertices"
          + ("" if dec.complete else f" (coarse: {dec.chunks_read} of {dec.header.n_chunks} chunks)"))


def export(
    src: Path = typer.Argument(..., help="Input .trj or .wvt file."),
    fmt: str = typer.Option(..., "--format", help="glb, wrl, iv, obj or 3ds."),
    out: Path = typer.Option(..., "-o", "--out",
                             help="Output file; for obj without --frame, a folder of frame_NNNNN.obj."),
    frame: int | None = typer.Option(None, "--frame",
                                     help="Export only this frame (negative counts from the end); "
                                          "3ds defaults to the last frame."),
    every: int = typer.Option(1, "--every", min=1, help="Keep every N-th frame of an animated export."),
    meshopt: bool = typer.Option(True, "--meshopt/--no-meshopt",
                                 help="glb: meshopt-compress the buffers where that is smaller "
                                      "(EXT_meshopt_compression)."),
    as_json: bool = JSON_OPT,
) -> None:
    """Export a simulated garment for the web and 3D tools: animated glTF/VRML/Inventor, OBJ, 3DS."""
    from efabric.io.gltf import write_glb
    from efabric.io.inventor import write_iv
    from efabric.io.obj import write_obj, write_obj_frames
    from efabric.io.tds import write_3ds
    from efabric.io.vrml import write_wrl

    if fmt not in FORMATS:
        raise ConfigError(f"unknown export format {fmt!r}; use one of {', '.join(FORMATS)}", item="--format")
    _output_folder(out)
    anim = read_animation(src)
    if anim.n_frames == 0:
        raise FormatError("the file holds no frames", path=src)
    try:
        frames = [anim.frame_index(frame)] if frame is not None else list(range(0, anim.n_frames, every))
    except IndexError as err:
        raise ConfigError(str(err), item="--frame") from err
    if fmt == "glb":
        write_glb(out, anim, frames, compress=meshopt)
    elif fmt == "wrl":
        write_wrl(out, anim, frames)
    elif fmt == "iv":
        write_iv(out, anim, frames)
    elif fmt == "3ds":
        frames = frames if frame is not None else [anim.n_frames - 1]
        write_3ds(out, anim, frames[0])
    elif frame is not None:
        write_obj(out, anim, frames[0])
    else:
        write_obj_frames(out, anim, frames)
    size = sum(p.stat().st_size for p in out.iterdir()) if out.is_dir() else out.stat().st_size
    figures = {"format": fmt, "output": str(out), "frames": len(frames), "bytes": size}
    _emit(as_json, figures, f"{out}: {fmt}, {len(frames)} frame(s), {size} bytes")


def info(
    src: Path = typer.Argument(..., help="A .trj or .wvt file."),
    as_json: bool = JSON_OPT,
) -> None:
    """Describe a .trj or .wvt file: counts, duration, fields and, for .wvt, the codec figures."""
    head = _head(src)
    size = src.stat().st_size
    if trj.is_trj(head):
        r = trj.TrajectoryReader(src)
        topo, times = r.topology, r.times
        figures = {"format": "trj", "bytes": size, "trailing_bytes": r.trailing_bytes}
    elif wvt.is_wvt(head):
        h = wvt.read_header(src.read_bytes(), path=src)
        topo, times = h.topology, h.times
        figures = {"format": "wvt", "bytes": size, "tolerance_m": h.tolerance, "max_error_m": h.max_error,
                   "rms_error_m": h.rms_error, "wavelet": h.wavelet, "levels": h.levels, "chunks": h.n_chunks,
                   "coded_vertices": len(h.coded),
                   "bits_per_vertex_frame": 8 * size / max(len(times) * topo.n_vertices, 1),
                   "ratio_vs_raw_float32": 12 * len(times) * topo.n_vertices / size}
    else:
        raise FormatError("neither a .trj nor a .wvt file (unknown magic bytes)", path=src)
    figures.update({
        "vertices": topo.n_vertices, "triangles": topo.n_triangles, "frames": len(times),
        "duration_s": float(times[-1] - times[0]) if len(times) else 0.0,
        "pieces": list(topo.piece_names), "fields": dict(topo.fields),
        "eliminated_vertices": int((topo.survivor != range(topo.n_vertices)).sum()),
    })
    _emit(as_json, figures, "\n".join(f"{k}: {v}" for k, v in figures.items()))


def register(app: typer.Typer) -> None:
    """Add the `compress`, `decompress`, `export` and `info` commands to the main app."""
    for fn in (compress, decompress, export, info):
        app.command()(fn)
