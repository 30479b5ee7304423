"""Output files that appear whole or not at all, created with the user's umask.

Everything efabric writes goes to a temporary sibling (`.NAME.xxxx.part...`) that is renamed into
place at the end. `tempfile` creates those with mode 0600 (folders 0700); here they get the modes
an ordinary `open`/`mkdir` would give (0666 / 0777 less the umask), so a web server running as
another user can serve the results. OSErrors name the output, not the temporary file.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

_umask: int | None = None


def umask() -> int:
    """The process umask, read once (from /proc where it can be, so the umask is never changed)."""
    global _umask
    if _umask is None:
        try:
            with open("/proc/self/status", encoding="ascii") as fh:
                _umask = next(int(line.split()[1], 8) for line in fh if line.startswith("Umask:"))
        except (OSError, StopIteration, ValueError, IndexError):
            old = os.umask(0o022)
            os.umask(old)
            _umask = old
    return _umask


def file_mode() -> int:
    """Mode of a new file: 0666 less the umask (0644 under umask 022)."""
    return 0o666 & ~umask()


def folder_mode() -> int:
    """Mode of a new folder: 0777 less the umask (0755 under umask 022)."""
    return 0o777 & ~umask()


def _named(err: OSError, path: Path) -> OSError:
    """`err` naming `path` (same errno, so the same OSError subclass)."""
    if err.errno is None:
        return err
    named = OSError(err.errno, err.strerror, str(path))
    named.__cause__ = err
    return named


def sibling_folder(path: str | Path) -> Path:
    """A new empty temporary folder beside `path`, with the umask's folder mode."""
    path = Path(path)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent))
    except OSError as err:
        raise _named(err, path.parent) from None
    os.chmod(tmp, folder_mode())
    return tmp


def _replace(tmp: str | Path, path: Path) -> None:
    try:
        os.replace(tmp, path)
    except OSError as err:
        raise _named(err, path) from None


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """The name of a new temporary file beside `path` (same extension, for writers that go by it);
    on success it replaces `path`, on error it is removed. An OSError without a file name (a full
    disk) is raised naming `path`."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)
    except OSError as err:
        raise _named(err, path.parent) from None
    try:
        try:
            os.fchmod(fd, file_mode())
        finally:
            os.close(fd)
        yield Path(tmp)
        _replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        if err.filename is None:
            raise _named(err, path) from None
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_file(path: str | Path, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside `path`; on success it replaces `path`, on error it is removed."""
    with atomic_path(path) as tmp, open(tmp, mode, **({} if "b" in mode else {"encoding": "utf-8",
                                                                                 "newline": "\n"})) as fh:
        yield fh


@contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """A temporary folder beside `path` that becomes `path` (replacing an old one) on success."""
    path = Path(path)
    tmp = sibling_folder(path)
    try:
        yield tmp
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        _replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
