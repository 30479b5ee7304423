"""Files the command line writes: the user's umask decides their modes, the command says which it
wrote (in the JSON under "files" with --json), and progress goes to stderr only."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import pytest


def modes(root: Path) -> dict[str, int]:
    """Permission bits of root and everything below it, by path relative to root's parent."""
    paths = [root, *root.rglob("*")] if root.is_dir() else [root]
    return {str(p.relative_to(root.parent)): stat.S_IMODE(p.stat().st_mode) for p in paths}


@pytest.mark.parametrize(("umask", "file_mode", "folder_mode"),
                         [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775)])
def test_outputs_follow_the_umask(efabric_cmd, tmp_path, skirt_dxf, trj_file, umask, file_mode, folder_mode):
    proj = tmp_path / "skirt"
    for args in (["pattern", "import", skirt_dxf, "-o", proj, "--spacing", "0.05"],
                 ["mesh", proj, "--edge-length", "0.08"],
                 ["pattern", "plot", proj, "-o", tmp_path / "skirt.png"],
                 ["compress", trj_file, "-o", tmp_path / "c.wvt"],
                 ["export", tmp_path / "c.wvt", "--format", "glb", "-o", tmp_path / "c.glb"],
                 ["export", trj_file, "--format", "obj", "-o", tmp_path / "frames"],
                 ["lab", "cantilever", "--lambda", "1", "--elements", "4",
                  "-o", tmp_path / "cantilever.png"]):
        run = efabric_cmd(*args, umask=umask)
        assert run.returncode == 0, (args, run.stderr)
    found = {}
    for name in ("skirt", "skirt.png", "c.wvt", "c.glb", "frames", "cantilever.png"):
        found.update(modes(tmp_path / name))
    assert {"skirt/garment.toml", "skirt/skirt_front.poly", "skirt/skirt_front.1.ele",
            "frames/frame_00000.obj"} <= found.keys()
    for name, mode in found.items():
        expected = folder_mode if (tmp_path / name).is_dir() else file_mode
        assert mode == expected, (name, oct(mode))
    assert not [p for p in tmp_path.rglob(".*")]  # no temporary file left


def test_the_command_says_what_it_wrote(efabric_cmd, tmp_path, skirt_dxf, trj_file):
    proj = tmp_path / "skirt"
    run = efabric_cmd("pattern", "import", skirt_dxf, "-o", proj, "--json")
    files = json.loads(run.stdout)["files"]
    assert files == sorted(str(p) for p in proj.iterdir()) and str(proj / "garment.toml") in files
    run = efabric_cmd("compress", trj_file, "-o", tmp_path / "c.wvt")
    assert run.returncode == 0 and run.stdout.splitlines()[-1] == f"wrote {tmp_path / 'c.wvt'}"
    run = efabric_cmd("export", trj_file, "--format", "obj", "-o", tmp_path / "frames", "--json")
    assert json.loads(run.stdout)["files"] == [str(p) for p in sorted((tmp_path / "frames").iterdir())]
    run = efabric_cmd("export", trj_file, "--format", "obj", "-o", tmp_path / "frames")
    frames = ", ".join(str(tmp_path / "frames" / f"frame_{k:05d}.obj") for k in range(6))
    assert run.stdout.splitlines()[-1] == f"wrote {frames}"
    run = efabric_cmd("lab", "cantilever", "--lambda", "1", "--elements", "4", "--json")
    assert "files" not in json.loads(run.stdout)  # nothing written, nothing listed


def test_progress_goes_to_stderr_and_json_stays_clean(efabric_cmd, tmp_path, trj_file):
    terminal = {"TTY_INTERACTIVE": "1", "TTY_COMPATIBLE": "1", "COLUMNS": "100"}
    for env, shown in (({}, False), (terminal, True)):
        run = efabric_cmd("compress", trj_file, "-o", tmp_path / "c.wvt", "--json", env=env)
        assert run.returncode == 0, run.stderr
        figures = json.loads(run.stdout)  # stdout is the JSON and nothing else
        assert figures["files"] == [str(tmp_path / "c.wvt")] and figures["frames"] == 6
        assert ("compress c.trj" in run.stderr) is shown and (run.stderr == "") is not shown


def test_a_wrote_line_names_six_files_at_most():
    from efabric.cli.output import wrote_line

    assert wrote_line(["a", "b"]) == "wrote a, b"
    assert wrote_line([f"f{k}" for k in range(6)]) == "wrote f0, f1, f2, f3, f4, f5"
    assert wrote_line([f"f{k}" for k in range(10)]) == "wrote f0, f1, f2, f3, f4 and 5 more files"


def test_lab_report_reports_progress_and_its_files(monkeypatch, capsys, tmp_path):
    """`lab report` through main(), with the rigs replaced by a stub that reports as they do."""
    import sys

    from efabric.cli import main as cli_main
    from efabric.files import folder_mode
    from efabric.lab import report

    seen = []

    def stub_rigs(fabric, folder, cusick_h=None, progress=None):
        for k, rig in enumerate(("bending-length warp", "cusick")):
            progress(rig, k, report.RIG_RUNS)
            seen.append((rig, k))
        (folder / "cusick.png").write_bytes(b"\x89PNG")
        return [], {"cusick": 0.1}, ["cusick.png"]

    monkeypatch.setattr(report, "run_rigs", stub_rigs)
    monkeypatch.setattr(sys, "argv", ["efabric", "lab", "report", "-m", "suiting-wool-plain", "-o",
                                      str(tmp_path / "rep"), "--json"])
    with pytest.raises(SystemExit) as ex:
        cli_main.main()
    out = capsys.readouterr()
    assert ex.value.code == 0 and out.err == "" and seen == [("bending-length warp", 0), ("cusick", 1)]
    data = json.loads(out.out)
    assert data["files"] == [str(tmp_path / "rep" / "report.md"), str(tmp_path / "rep" / "cusick.png")]
    assert "suiting-wool-plain" in (tmp_path / "rep" / "report.md").read_text()
    assert stat.S_IMODE((tmp_path / "rep").stat().st_mode) == folder_mode()  # not tempfile's 0700
