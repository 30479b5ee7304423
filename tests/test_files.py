"""efabric.files: outputs appear whole or not at all, with the umask's modes, and errors name them."""

from __future__ import annotations

import errno
import os
import stat

import pytest

from efabric import files
from efabric.files import atomic_file, atomic_folder, atomic_path


@pytest.fixture
def umask_027():
    """The process umask 027 while the test runs (efabric.files reads it afresh)."""
    old = os.umask(0o027)
    files._umask = None
    yield
    os.umask(old)
    files._umask = None


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_modes_come_from_the_umask(tmp_path, umask_027):
    assert files.umask() == 0o027
    with atomic_file(tmp_path / "a.bin") as fh:
        fh.write(b"x")
    with atomic_path(tmp_path / "b.png") as tmp:
        assert tmp.suffix == ".png" and tmp.name.startswith(".b.")  # writers that go by the extension
        tmp.write_bytes(b"y")
    with atomic_folder(tmp_path / "c") as folder:
        (folder / "f.txt").write_text("z")
    assert mode(tmp_path / "a.bin") == mode(tmp_path / "b.png") == 0o640
    assert mode(tmp_path / "c") == 0o750
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.png", "c"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_file(tmp_path / "a.txt", "w") as fh:
        fh.write("new")
        raise RuntimeError("interrupted")
    assert (tmp_path / "a.txt").read_text() == "old" and len(list(tmp_path.iterdir())) == 1


def test_os_errors_name_the_output_not_the_temporary_file(tmp_path):
    (tmp_path / "out.glb").mkdir()
    with pytest.raises(IsADirectoryError) as ex, atomic_file(tmp_path / "out.glb") as fh:
        fh.write(b"x")
    assert ex.value.filename == str(tmp_path / "out.glb")
    with pytest.raises(FileNotFoundError) as ex, atomic_file(tmp_path / "missing" / "x.glb"):
        pass
    assert ex.value.filename == str(tmp_path / "missing")
    with pytest.raises(OSError) as ex, atomic_file(tmp_path / "full.bin"):
        raise OSError(errno.ENOSPC, "No space left on device")
    assert ex.value.errno == errno.ENOSPC and ex.value.filename == str(tmp_path / "full.bin")
    (tmp_path / "file").write_text("")
    with pytest.raises(NotADirectoryError) as ex, atomic_folder(tmp_path / "file"):
        pass
    assert ex.value.filename == str(tmp_path / "file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "out.glb"]  # no temporary left
