"""`efabric decompress` on cut .wvt streams: a head-only stream is refused with --partial (nothing
written), a cut stream without --partial names --partial, every longer prefix decodes with it."""

from __future__ import annotations

import json

import pytest

from efabric.cli.main import run as cli_run
from efabric.io import wvt


def run(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """`efabric ARGS` in this process: (exit status, stdout, stderr)."""
    code = cli_run([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def stream(make_cloth) -> bytes:
    data = wvt.encode(make_cloth(frames=24, nx=6, fields=True), 1e-3)
    return data


def test_head_only_stream_is_refused_with_partial(monkeypatch, capsys, tmp_path, stream):
    ends = wvt.chunk_boundaries(stream)
    assert len(ends) > 2
    src, out = tmp_path / "head.wvt", tmp_path / "d.trj"
    wvt.write_wvt(src, stream[: ends[0]])
    code, stdout, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out), "--partial")
    assert code == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert f"{src}: no frame data: the stream holds only its header ({ends[0]} bytes)" in lines[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["head.wvt"]
    # a cut inside the first band is the same: only the header is whole
    wvt.write_wvt(src, stream[: (ends[0] + ends[1]) // 2])
    code, _, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out), "--partial")
    assert code == 2 and "no frame data" in err and not out.exists()


def test_cut_stream_without_partial_names_partial(monkeypatch, capsys, tmp_path, stream):
    ends = wvt.chunk_boundaries(stream)
    out = tmp_path / "d.trj"
    for k, end in enumerate(ends[:-1]):
        src = tmp_path / f"cut{k}.wvt"
        wvt.write_wvt(src, stream[:end])
        code, _, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out))
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
        assert str(src) in lines[0] and "truncated" in lines[0] and "--partial" in lines[0]
        assert not out.exists()
        if k == 0:
            continue
        code, stdout, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out), "--partial",
                                "--json")
        figures = json.loads(stdout)
        assert code == 0 and figures["complete"] is False and figures["chunks_read"] == k + 1
        out.unlink()


def test_cut_inside_head_does_not_offer_partial(monkeypatch, capsys, tmp_path, stream):
    ends = wvt.chunk_boundaries(stream)
    src, out = tmp_path / "h.wvt", tmp_path / "d.trj"
    wvt.write_wvt(src, stream[: ends[0] - 5])
    code, _, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--partial" not in err
    code, _, err = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out), "--partial")
    assert code == 2 and "HEAD" in err and not out.exists()


def test_whole_stream_decodes(monkeypatch, capsys, tmp_path, stream):
    src, out = tmp_path / "w.wvt", tmp_path / "d.trj"
    wvt.write_wvt(src, stream)
    code, stdout, _ = run(monkeypatch, capsys, "decompress", str(src), "-o", str(out), "--partial", "--json")
    assert code == 0 and json.loads(stdout)["complete"] is True and out.exists()
