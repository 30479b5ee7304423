"""A scene bundle (.zip) unpacked safely into a job's folder: no absolute paths, no `..`, no
links, nothing outside the folder, and limits on size, file count and compression ratio."""

from __future__ import annotations

import shutil
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import BinaryIO

from efabric.errors import EfabricError
from efabric.server.settings import MB, BundleLimits

CHUNK = 1 << 20
RATIO_FROM_BYTES = MB  # smaller entries (a scene, a seam file) compress well and cannot bomb


class Refused(EfabricError):
    """A request the server will not take: `status` 400 (malformed) or 413 (too large)."""

    def __init__(self, problem: str, status: int = 400, **where):
        self.status = status
        super().__init__(problem, **where)


def receive(upload: BinaryIO, dest: Path, limit: int) -> int:
    """Copy an uploaded file to `dest`, refusing (413) beyond `limit` bytes; its size."""
    size = 0
    with open(dest, "wb") as out:
        while chunk := upload.read(CHUNK):
            size += len(chunk)
            if size > limit:
                raise Refused(f"upload larger than the limit of {limit / MB:g} MB", 413)
            out.write(chunk)
    return size


def _member_path(info: zipfile.ZipInfo) -> PurePosixPath:
    """The entry's relative path, or Refused naming what is wrong with it."""
    name = info.filename
    if "\\" in name or name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise Refused(f"{name!r}: absolute or Windows paths are not allowed in a bundle")
    path = PurePosixPath(name)
    if any(part == ".." for part in path.parts):
        raise Refused(f"{name!r}: '..' is not allowed in a bundle's paths")
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise Refused(f"{name!r}: symbolic links are not allowed in a bundle")
    if stat.S_IFMT(mode) not in (0, stat.S_IFREG, stat.S_IFDIR):  # 0: no type recorded (a plain file)
        raise Refused(f"{name!r}: only plain files and folders are allowed in a bundle")
    return path


def _check_entries(entries: list[zipfile.ZipInfo], limits: BundleLimits) -> None:
    files = [e for e in entries if not e.is_dir()]
    if len(entries) > limits.files:
        raise Refused(f"{len(entries):,} entries, beyond the limit of {limits.files:,} files", 413)
    total = sum(e.file_size for e in files)
    if total > limits.unpacked_bytes:
        raise Refused(f"unpacks to {total / MB:.4g} MB, beyond the limit of "
                      f"{limits.unpacked_bytes / MB:g} MB", 413)
    for e in files:
        if e.file_size > RATIO_FROM_BYTES and e.file_size > limits.ratio * max(e.compress_size, 1):
            raise Refused(f"{e.filename!r}: compression ratio {e.file_size / max(e.compress_size, 1):.0f}:1, "
                          f"beyond the limit of {limits.ratio:g}:1 (a zip bomb?)", 413)
    names = [e.filename.rstrip("/") for e in entries]
    if len(set(names)) != len(names):
        raise Refused("two entries have the same name")


def _extract(archive: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path) -> None:
    """One entry, never more bytes than it declares (a lying header is refused)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    with archive.open(info) as src, open(target, "xb") as out:
        while chunk := src.read(CHUNK):
            written += len(chunk)
            if written > info.file_size:
                raise Refused(f"{info.filename!r}: holds more bytes than its header declares", 413)
            out.write(chunk)


def unpack(archive_path: Path, dest: Path, limits: BundleLimits) -> list[str]:
    """Unpack the bundle at `archive_path` into `dest` (created); the files' relative paths.
    Every entry is checked before anything is written; a refused bundle leaves no `dest`."""
    if not zipfile.is_zipfile(archive_path):
        raise Refused("the bundle is not a zip archive")
    try:
        with zipfile.ZipFile(archive_path) as archive:
            entries = archive.infolist()
            paths = [_member_path(e) for e in entries]
            _check_entries(entries, limits)
            root = dest.resolve()
            dest.mkdir(parents=True)
            try:
                for info, rel in zip(entries, paths, strict=True):
                    target = (root / rel).resolve()
                    if target != root and root not in target.parents:
                        raise Refused(f"{info.filename!r}: lands outside the job's folder")
                    if info.is_dir():
                        target.mkdir(parents=True, exist_ok=True)
                    else:
                        _extract(archive, info, target)
            except BaseException:
                shutil.rmtree(dest, ignore_errors=True)
                raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, NotImplementedError, EOFError) as err:
        raise Refused(f"the bundle is a damaged or unsupported zip archive: {err}") from None
    return [str(p) for p, e in zip(paths, entries, strict=True) if not e.is_dir()]
