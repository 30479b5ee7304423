"""The command line's contract: usage errors are one line on stderr with exit status 2, there is
--version and -h, and every other failure (interrupt, OS error, bug) is one line too."""

from __future__ import annotations

import errno
import json
import sys
import warnings

import numpy as np
import pytest

import efabric
from efabric.cli import main as cli_main
from efabric.errors import MaterialError


def in_process(monkeypatch, capsys, *args) -> tuple[int, str, str]:
    """main() with sys.argv = efabric ARGS: (exit status, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["efabric", *map(str, args)])
    with pytest.raises(SystemExit) as ex:
        cli_main.main()
    out = capsys.readouterr()
    return ex.value.code, out.out, out.err


@pytest.mark.parametrize(("args", "expected"), [
    (["--bogus"], "No such option: --bogus"),
    (["lab", "tensile", "--angle", "3"], "lab tensile: Missing option '-m' / '--material'"),
    (["pattern", "import"], "pattern import: Missing argument"),
    (["export", "x.trj", "--format", "fbx", "-o", "x.fbx"],
     "'fbx' is not one of 'glb', 'wrl', 'iv', 'obj', '3ds'"),
    (["lab", "buckling", "-m", "denim", "--case", "pinned"], "'pinned' is not one of"),
    (["lab", "tensile", "-m", "denim", "--angle", "abc"], "Invalid value for '--angle'"),
    (["demo", "--garment", "coat"], "'coat' is not one of 'skirt', 'dress'"),
    (["frobnicate"], "No such command 'frobnicate'"),
    (["lab", "tensile", "-m", "denim", "extra"], "unexpected extra argument"),
])
def test_usage_errors_are_one_line_with_exit_2(efabric_cmd, tmp_path, args, expected):
    run = efabric_cmd(*args, cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert run.stdout == ""
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("efabric: ")
    assert expected in run.stderr and "Traceback" not in run.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_version(efabric_cmd):
    run = efabric_cmd("--version")
    assert run.returncode == 0 and run.stdout == f"efabric {efabric.__version__}\n" and run.stderr == ""
    assert efabric.__version__ == "0.1.0"


@pytest.mark.parametrize("args", [[], ["lab"], ["lab", "cusick"], ["pattern", "import"], ["export"]])
def test_h_is_help(efabric_cmd, args):
    short, long = efabric_cmd(*args, "-h"), efabric_cmd(*args, "--help")
    assert short.returncode == long.returncode == 0
    assert short.stdout == long.stdout and "Usage: efabric" in short.stdout and short.stderr == ""


def test_help_lists_the_choices(efabric_cmd):
    def help_text(*args):
        return efabric_cmd(*args, "-h", env={"COLUMNS": "200"}).stdout

    assert "glb|wrl|iv|obj|3ds" in help_text("export")
    assert "skirt|dress" in help_text("demo")
    assert "clamped-free|clamped-clamped" in help_text("lab", "buckling")
    assert "mm|cm|m|inch|ft" in help_text("pattern", "import")


def test_a_group_without_its_command_shows_its_help(efabric_cmd):
    run = efabric_cmd("lab")
    assert run.returncode == 0 and "cusick" in run.stdout and run.stderr == ""


@pytest.mark.parametrize("args", [["tensile"], ["bending-length"], ["pure-bending"], ["fast"], ["shear"],
                                  ["buckling"], ["shear-buckling"], ["cusick"], ["report", "-o", "rep"],
                                  ["fit", "--curve", "c.csv", "--start"]])
def test_every_rig_takes_m_material_and_the_same_names(monkeypatch, capsys, args):
    flag = [] if args[-1] == "--start" else ["-m"]
    code, _, err = in_process(monkeypatch, capsys, "lab", *args, *flag, "wang-royal-targe")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("efabric: wang-royal-targe: unknown material") and "wang-royal-target" in err


def test_keyboard_interrupt_is_one_line_exit_130(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr("efabric.lab.library.library", interrupted)
    code, out, err = in_process(monkeypatch, capsys, "lab", "library")
    assert code == 130 and err == "efabric: interrupted\n" and out == ""


def test_internal_error_is_one_line_and_debug_shows_the_traceback(monkeypatch, capsys):
    def broken():
        raise ValueError("boom\nsecond line")

    monkeypatch.setattr("efabric.lab.library.library", broken)
    code, _, err = in_process(monkeypatch, capsys, "lab", "library")
    assert code == 1
    assert err == ("efabric: internal error: ValueError: boom; second line "
                   "(run with --debug for the traceback)\n")
    code, _, err = in_process(monkeypatch, capsys, "--debug", "lab", "library")
    assert code == 1 and "Traceback (most recent call last)" in err and 'raise ValueError("boom' in err
    assert err.splitlines()[-1] == "efabric: internal error: ValueError: boom; second line"


def test_memory_error_is_one_line(monkeypatch, capsys):
    def huge():
        raise MemoryError("Unable to allocate 31.5 GiB for an array with shape (4231234123,)")

    monkeypatch.setattr("efabric.lab.library.library", huge)
    code, _, err = in_process(monkeypatch, capsys, "lab", "library")
    assert code == 2
    assert err == ("efabric: out of memory: Unable to allocate 31.5 GiB for an array with shape "
                   "(4231234123,)\n")


def test_full_disk_is_one_line_naming_the_output(monkeypatch, capsys, tmp_path, trj_file):
    from efabric.files import atomic_file

    def full_disk(path, data):
        with atomic_file(path) as fh:
            fh.write(data[:10])
            raise OSError(errno.ENOSPC, "No space left on device")  # what a write to a full disk raises

    monkeypatch.setattr("efabric.io.wvt.write_wvt", full_disk)
    code, out, err = in_process(monkeypatch, capsys, "compress", trj_file, "-o", tmp_path / "c.wvt")
    assert code == 2 and out == ""
    assert err == f"efabric: {tmp_path / 'c.wvt'}: No space left on device\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.trj"]  # no part file left


def test_output_that_is_a_folder_is_one_line_naming_it(efabric_cmd, tmp_path, skirt_dxf):
    (tmp_path / "pic.png").mkdir()
    run = efabric_cmd("lab", "cantilever", "--lambda", "1", "--elements", "4", "-o", tmp_path / "pic.png")
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert str(tmp_path / "pic.png") in run.stderr and "is a folder" in run.stderr
    (tmp_path / "file").write_text("x")
    run = efabric_cmd("pattern", "import", skirt_dxf, "-o", tmp_path / "file" / "proj")
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and str(tmp_path / "file") in run.stderr
    assert "Traceback" not in run.stderr


def test_warnings_do_not_spill_before_an_error(monkeypatch, capsys):
    def noisy(spec, base=None, nonlinear=False):
        with np.errstate(all="warn"):
            np.log(np.zeros(3)) * np.inf  # noqa: B018 - divide by zero, then inf * 0
        warnings.warn("a second kind", RuntimeWarning, stacklevel=1)
        raise MaterialError("must be finite", item=spec)

    monkeypatch.setattr("efabric.lab.library.resolve_material", noisy)
    code, _, err = in_process(monkeypatch, capsys, "lab", "fast", "-m", "denim")
    assert code == 2 and err == "efabric: denim: must be finite\n"


def test_warnings_after_success_are_one_line_each(monkeypatch, capsys):
    from efabric.lab import library

    real = library.library

    def noisy():
        for _ in range(5):
            with np.errstate(all="warn"):
                np.log(np.zeros(3))
        return real()

    monkeypatch.setattr("efabric.lab.library.library", noisy)
    code, out, err = in_process(monkeypatch, capsys, "lab", "library", "--json")
    assert code == 0 and json.loads(out)["fabrics"]
    assert err == "efabric: warning: RuntimeWarning: divide by zero encountered in log\n"


def test_a_trajectory_without_whole_frames_is_one_line(efabric_cmd, tmp_path):
    from efabric.io.animation import Topology
    from efabric.io.trj import TrajectoryWriter

    topo = Topology(np.array([[0, 1, 2]]), np.zeros(3, np.int64), np.zeros((3, 2), np.float32), np.arange(3))
    with TrajectoryWriter(tmp_path / "empty.trj", topo):
        pass  # a run stopped before its first frame
    for args in (["compress", tmp_path / "empty.trj", "-o", tmp_path / "e.wvt"],
                 ["export", tmp_path / "empty.trj", "--format", "glb", "-o", tmp_path / "e.glb"]):
        run = efabric_cmd(*args)
        assert run.returncode == 2 and run.stderr.count("\n") == 1 and "no whole frames" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.trj"]
