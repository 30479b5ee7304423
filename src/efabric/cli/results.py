"""`efabric compress / decompress / export / info`: .trj trajectories, .wvt files and exports."""

from __future__ import annotations

import time
from enum import StrEnum
from pathlib import Path

import typer

from efabric.cli.output import JSON_OPT, check_output_file, emit, progress


class ExportFormat(StrEnum):
    glb = "glb"
    wrl = "wrl"
    iv = "iv"
    obj = "obj"
    tds = "3ds"


def compress(
    src: Path = typer.Argument(..., help="Input .trj trajectory."),
    out: Path = typer.Option(..., "-o", "--out", help="Output .wvt file."),
    tolerance: float = typer.Option(1e-3, "--tolerance", min=1e-5, max=0.1,
                                    help="Guaranteed maximum vertex error, m."),
    as_json: bool = JSON_OPT,
) -> None:
    """Wavelet-compress a trajectory with a guaranteed maximum vertex error (default 1 mm)."""
    from efabric.errors import FormatError
    from efabric.io import trj, wvt
    from efabric.io.animation import raw_float32_bytes
    from efabric.io.read import head

    if not trj.is_trj(head(src)):
        raise FormatError("not a .trj file (wrong magic bytes)", path=src)
    check_output_file(out)
    with progress(f"compress {src.name}"):
        anim = trj.read_trj(src)
        if anim.n_frames == 0:
            raise FormatError("the file holds no whole frames", path=src)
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
    line = (f"{out}: {in_bytes} -> {len(data)} bytes ({figures['ratio']:.1f}:1), max error "
            f"{1e3 * header.max_error:.3f} mm, rms {1e3 * header.rms_error:.3f} mm, "
            f"{figures['bits_per_vertex_frame']:.2f} bits per vertex per frame")
    emit(figures, as_json, [line], files=[out])


def decompress(
    src: Path = typer.Argument(..., help="Input .wvt file."),
    out: Path = typer.Option(..., "-o", "--out", help="Output .trj trajectory."),
    partial: bool = typer.Option(False, "--partial",
                                 help="Accept a cut stream and decode the coarser animation it holds."),
    as_json: bool = JSON_OPT,
) -> None:
    """Decode a .wvt file back into a .trj trajectory."""
    from efabric.errors import FormatError
    from efabric.io import trj, wvt
    from efabric.io.read import head

    if not wvt.is_wvt(head(src)):
        raise FormatError("not a .wvt file (wrong magic bytes)", path=src)
    check_output_file(out)
    with progress(f"decompress {src.name}"):
        dec = _decode_for_decompress(src, partial)
        trj.write_trj(out, dec.animation)
    figures = {"frames": dec.animation.n_frames, "vertices": dec.animation.n_vertices,
               "output_bytes": out.stat().st_size, "chunks_read": dec.chunks_read,
               "chunks_total": dec.header.n_chunks, "complete": dec.complete}
    coarse = "" if dec.complete else f" (coarse: {dec.chunks_read} of {dec.header.n_chunks} chunks)"
    emit(figures, as_json, [f"{out}: {figures['frames']} frames of {figures['vertices']} vertices{coarse}"],
         files=[out])


def _decode_for_decompress(src: Path, partial: bool):
    """read_wvt for `decompress`: a stream cut after its HEAD chunk names --partial in the error; with
    --partial a stream holding only its HEAD chunk (no band or level) is refused rather than written as
    frames without data."""
    from efabric.errors import FormatError
    from efabric.io import wvt

    try:
        dec = wvt.read_wvt(src, partial=partial)
    except FormatError as err:
        if partial or not err.problem.startswith("truncated") or not _head_is_whole(src):
            raise
        raise FormatError(f"{err.problem}; the stream is cut: efabric decompress --partial decodes the "
                          "whole chunks it holds", path=err.path, item=err.item) from err
    if not dec.complete and dec.chunks_read <= 1:
        raise FormatError(f"no frame data: the stream holds only its header ({src.stat().st_size} bytes)",
                          path=src)
    return dec


def _head_is_whole(src: Path) -> bool:
    """Whether the .wvt file's HEAD chunk is whole (so that --partial would decode something)."""
    from efabric.errors import FormatError
    from efabric.io import wvt

    try:
        wvt.read_header(src.read_bytes(), path=src)
    except (FormatError, OSError):
        return False
    return True


def export(
    src: Path = typer.Argument(..., help="Input .trj or .wvt file."),
    fmt: ExportFormat = typer.Option(..., "--format", help="Output format."),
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
    from efabric.errors import ConfigError, FormatError
    from efabric.io.gltf import write_glb
    from efabric.io.inventor import write_iv
    from efabric.io.obj import write_obj, write_obj_frames
    from efabric.io.read import read_animation
    from efabric.io.tds import write_3ds
    from efabric.io.vrml import write_wrl

    folder = fmt is ExportFormat.obj and frame is None
    if folder:
        if out.exists() and not out.is_dir():
            raise ConfigError("exists and is not a folder (obj without --frame writes a folder)", path=out)
        if not out.resolve().parent.is_dir():
            raise ConfigError("the output folder does not exist", path=out.parent)
    else:
        check_output_file(out)
    with progress(f"export {src.name} to {fmt.value}"):
        anim = read_animation(src)
        if anim.n_frames == 0:
            raise FormatError("the file holds no whole frames", path=src)
        try:
            frames = [anim.frame_index(frame)] if frame is not None else list(range(0, anim.n_frames, every))
        except IndexError as err:
            raise ConfigError(str(err), item="--frame") from err
        if fmt is ExportFormat.glb:
            write_glb(out, anim, frames, compress=meshopt)
        elif fmt is ExportFormat.wrl:
            write_wrl(out, anim, frames)
        elif fmt is ExportFormat.iv:
            write_iv(out, anim, frames)
        elif fmt is ExportFormat.tds:
            frames = frames if frame is not None else [anim.n_frames - 1]
            write_3ds(out, anim, frames[0])
        elif frame is not None:
            write_obj(out, anim, frames[0])
        else:
            write_obj_frames(out, anim, frames)
    written = sorted(out.iterdir()) if folder else [out]
    size = sum(p.stat().st_size for p in written)
    figures = {"format": fmt.value, "output": str(out), "frames": len(frames), "bytes": size}
    emit(figures, as_json, [f"{out}: {fmt.value}, {len(frames)} frame(s), {size} bytes"], files=written)


def info(
    src: Path = typer.Argument(..., help="A .trj or .wvt file."),
    as_json: bool = JSON_OPT,
) -> None:
    """Describe a .trj or .wvt file: counts, duration, fields and, for .wvt, the codec figures."""
    from efabric.io import trj, wvt
    from efabric.io.read import result_format

    kind = result_format(src)
    size = src.stat().st_size
    if kind == "trj":
        r = trj.TrajectoryReader(src)
        topo, times = r.topology, r.times
        figures = {"format": "trj", "bytes": size, "trailing_bytes": r.trailing_bytes}
    else:
        h = wvt.read_header(src.read_bytes(), path=src)
        topo, times = h.topology, h.times
        figures = {"format": "wvt", "bytes": size, "tolerance_m": h.tolerance, "max_error_m": h.max_error,
                   "rms_error_m": h.rms_error, "wavelet": h.wavelet, "levels": h.levels, "chunks": h.n_chunks,
                   "coded_vertices": len(h.coded),
                   "bits_per_vertex_frame": 8 * size / max(len(times) * topo.n_vertices, 1),
                   "ratio_vs_raw_float32": 12 * len(times) * topo.n_vertices / size}
    figures.update({
        "vertices": topo.n_vertices, "triangles": topo.n_triangles, "frames": len(times),
        "duration_s": float(times[-1] - times[0]) if len(times) else 0.0,
        "pieces": list(topo.piece_names), "fields": dict(topo.fields),
        "eliminated_vertices": int((topo.survivor != range(topo.n_vertices)).sum()),
    })
    emit(figures, as_json)


def register(app: typer.Typer) -> None:
    """Add the `compress`, `decompress`, `export` and `info` commands to the main app."""
    for fn in (compress, decompress, export, info):
        app.command()(fn)
