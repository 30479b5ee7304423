"""The process environment efabric needs before its compiled kernels load.

Numba caches compiled kernels (`cache=True`) next to each source file, in its `__pycache__`, or else in
the user's cache folder (`$XDG_CACHE_HOME/numba`, `~/.cache/numba`); where neither can be written (an
installed, read-only package and no writable HOME: a container, a CI runner, a service account) every
kernel fails at decoration with "no locator available" and so does every command. `numba_cache_dir()`
then points NUMBA_CACHE_DIR at a writable per-user temporary folder. A NUMBA_CACHE_DIR the user set is
never changed.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def _writable_folder(path: Path) -> bool:
    """Whether files can be created in `path`, made if missing (as numba does: makedirs + a temp file)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except (OSError, ValueError):
        return False
    return True


def _in_tree_writable(package: Path) -> bool:
    """Whether numba can cache beside every source folder of the package (each folder's __pycache__)."""
    for folder, dirs, files in os.walk(package):
        dirs[:] = [d for d in dirs if d not in ("__pycache__", "data")]
        if any(f.endswith(".py") for f in files) and not _writable_folder(Path(folder) / "__pycache__"):
            return False
    return True


def user_cache_folder() -> Path:
    """Numba's user-wide cache folder on this system (numba.misc.appdirs.user_cache_dir('numba'))."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.expanduser("~/AppData/Local")
        return Path(base) / "numba" / "numba" / "Cache"
    if sys.platform == "darwin":
        return Path(os.path.expanduser("~/Library/Caches")) / "numba"
    return Path(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")) / "numba"


def fallback_cache_folder() -> Path:
    """The per-user temporary cache folder: tempfile.gettempdir()/efabric-numba-<uid>."""
    uid = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"efabric-numba-{uid}"


def numba_cache_dir(package: Path = PACKAGE) -> str | None:
    """Set NUMBA_CACHE_DIR to fallback_cache_folder() when it is unset and numba could cache neither
    beside the sources nor in the user's cache folder; the folder set, or None when nothing was done."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    if _in_tree_writable(package) or _writable_folder(user_cache_folder()):
        return None
    folder = fallback_cache_folder()
    if not _writable_folder(folder):
        return None  # nothing writable at all: numba's own error stands
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    _reload_numba_config()
    return str(folder)


def _reload_numba_config() -> None:
    """Where numba was imported before efabric, have it read NUMBA_CACHE_DIR again."""
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()
