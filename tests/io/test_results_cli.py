"""`efabric compress / decompress / export / info`: figures as JSON, one-line errors with exit 2,
nothing half-written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from efabric.cli.main import run as cli_run
from efabric.io.animation import max_vertex_error
from efabric.io.trj import read_trj, write_trj


def run(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """`efabric ARGS` in this process: (exit status, stdout, stderr)."""
    code = cli_run([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def trj_file(tmp_path, cloth):
    write_trj(tmp_path / "c.trj", cloth)
    return tmp_path / "c.trj"


def test_compress_decompress_round_trip(monkeypatch, capsys, tmp_path, trj_file, cloth):
    code, out, _ = run(monkeypatch, capsys, "compress", str(trj_file), "-o", str(tmp_path / "c.wvt"),
                       "--tolerance", "0.002", "--json")
    assert code == 0
    figures = json.loads(out)
    assert {"input_bytes", "output_bytes", "ratio", "max_error_m", "rms_error_m",
            "bits_per_vertex_frame"} <= set(figures)
    assert figures["output_bytes"] == (tmp_path / "c.wvt").stat().st_size
    assert figures["ratio"] == pytest.approx(trj_file.stat().st_size / figures["output_bytes"])
    assert 0 < figures["max_error_m"] <= 0.002
    code, out, _ = run(monkeypatch, capsys, "decompress", str(tmp_path / "c.wvt"), "-o",
                       str(tmp_path / "d.trj"), "--json")
    assert code == 0 and json.loads(out)["complete"] is True
    back = read_trj(tmp_path / "d.trj")
    assert max_vertex_error(back.positions, cloth.positions) == pytest.approx(figures["max_error_m"])
    assert np.array_equal(back.fields["strain"], cloth.fields["strain"])


def test_info_for_both_formats(monkeypatch, capsys, tmp_path, trj_file, cloth):
    code, out, _ = run(monkeypatch, capsys, "info", str(trj_file), "--json")
    info = json.loads(out)
    assert code == 0 and info["format"] == "trj" and info["frames"] == cloth.n_frames
    assert info["eliminated_vertices"] == int((cloth.topology.survivor != np.arange(cloth.n_vertices)).sum())
    run(monkeypatch, capsys, "compress", str(trj_file), "-o", str(tmp_path / "c.wvt"))
    code, out, _ = run(monkeypatch, capsys, "info", str(tmp_path / "c.wvt"), "--json")
    info = json.loads(out)
    assert info["format"] == "wvt" and info["tolerance_m"] == 1e-3 and info["max_error_m"] <= 1e-3


@pytest.mark.parametrize("fmt", ["glb", "wrl", "iv", "obj", "3ds"])
def test_export_every_format_from_wvt(monkeypatch, capsys, tmp_path, trj_file, fmt):
    run(monkeypatch, capsys, "compress", str(trj_file), "-o", str(tmp_path / "c.wvt"))
    out_path = tmp_path / f"out.{fmt}"
    code, out, err = run(monkeypatch, capsys, "export", str(tmp_path / "c.wvt"), "--format", fmt,
                         "--frame", "-1", "-o", str(out_path), "--json")
    assert code == 0, err
    assert json.loads(out)["frames"] == 1 and out_path.stat().st_size == json.loads(out)["bytes"]


def test_bad_inputs_are_one_line_errors(monkeypatch, capsys, tmp_path, trj_file):
    (tmp_path / "junk.trj").write_bytes(b"\x00" * 50)
    code, _, err = run(monkeypatch, capsys, "compress", str(tmp_path / "junk.trj"), "-o",
                       str(tmp_path / "j.wvt"))
    assert code == 2 and err.count("\n") == 1 and "junk.trj" in err and "not a .trj" in err
    raw = trj_file.read_bytes()
    (tmp_path / "cut.trj").write_bytes(raw[:100])
    code, _, err = run(monkeypatch, capsys, "info", str(tmp_path / "cut.trj"))
    assert code == 2 and "cut.trj" in err and "truncated" in err
    code, _, err = run(monkeypatch, capsys, "export", str(trj_file), "--format", "fbx", "-o",
                       str(tmp_path / "x.fbx"))
    assert code == 2 and "--format" in err and "is not one of" in err and err.count("\n") == 1
    code, _, err = run(monkeypatch, capsys, "export", str(trj_file), "--format", "glb", "--frame", "999",
                       "-o", str(tmp_path / "x.glb"))
    assert code == 2 and "--frame" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.trj", "cut.trj", "junk.trj"]


def test_truncated_wvt_needs_partial(monkeypatch, capsys, tmp_path, trj_file):
    run(monkeypatch, capsys, "compress", str(trj_file), "-o", str(tmp_path / "c.wvt"))
    raw = (tmp_path / "c.wvt").read_bytes()
    (tmp_path / "cut.wvt").write_bytes(raw[: len(raw) // 2])
    code, _, err = run(monkeypatch, capsys, "decompress", str(tmp_path / "cut.wvt"), "-o",
                       str(tmp_path / "d.trj"))
    assert code == 2 and "cut.wvt" in err and not (tmp_path / "d.trj").exists()
    code, out, _ = run(monkeypatch, capsys, "decompress", str(tmp_path / "cut.wvt"), "-o",
                       str(tmp_path / "d.trj"), "--partial", "--json")
    assert code == 0 and json.loads(out)["complete"] is False
