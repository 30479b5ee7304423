"""The .trj trajectory file: round trips, crash recovery, random access, and refusal of bad files."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from efabric.errors import FormatError
from efabric.io.animation import Topology
from efabric.io.trj import TrajectoryReader, TrajectoryWriter, read_trj, write_trj


def _same(a, b) -> None:
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.times, b.times)
    assert np.array_equal(a.topology.triangles, b.topology.triangles)
    assert np.array_equal(a.topology.uv, b.topology.uv)
    assert np.array_equal(a.topology.survivor, b.topology.survivor)
    assert np.array_equal(a.topology.piece, b.topology.piece)
    assert a.topology.piece_names == b.topology.piece_names
    assert a.topology.fields == b.topology.fields
    for name in a.fields:
        assert np.array_equal(a.fields[name], b.fields[name])


def test_round_trip_is_exact(tmp_path, cloth):
    write_trj(tmp_path / "a.trj", cloth)
    _same(cloth, read_trj(tmp_path / "a.trj"))
    assert [p.name for p in tmp_path.iterdir()] == ["a.trj"]


def test_size_is_header_plus_fixed_records(tmp_path, cloth):
    write_trj(tmp_path / "a.trj", cloth)
    r = TrajectoryReader(tmp_path / "a.trj")
    n, m = cloth.n_vertices, len(cloth.triangles)
    record = 8 + 12 * n + 4 * (m + n + 1) + 4
    raw = (tmp_path / "a.trj").read_bytes()
    (header_bytes,) = struct.unpack_from("<I", raw, 12)
    assert header_bytes % 16 == 0
    assert len(raw) == header_bytes + record * cloth.n_frames
    assert struct.unpack_from("<d", raw, header_bytes)[0] == cloth.times[0]
    assert r.trailing_bytes == 0 and len(r) == cloth.n_frames


def test_random_access_and_iteration(tmp_path, cloth):
    write_trj(tmp_path / "a.trj", cloth)
    r = TrajectoryReader(tmp_path / "a.trj")
    assert np.array_equal(r[-1], cloth.positions[-1])
    assert np.array_equal(r[7], cloth.positions[7])
    assert r.time(7) == cloth.times[7]
    assert np.array_equal(r.field("strain", 3), cloth.fields["strain"][3])
    assert sum(1 for _ in r) == cloth.n_frames
    with pytest.raises(IndexError):
        r[cloth.n_frames]


def test_frames_are_readable_while_writing_and_after_a_crash(tmp_path, cloth):
    path = tmp_path / "run.trj"
    w = TrajectoryWriter(path, cloth.topology)
    for k in range(5):
        w.write(cloth.times[k], cloth.positions[k], {n: v[k] for n, v in cloth.fields.items()})
    assert len(TrajectoryReader(path)) == 5  # the writer is still open: every written frame is on disk
    w._file.write(b"\x01" * 100)  # a crash in the middle of frame 6
    w._file.flush()
    r = TrajectoryReader(path)
    assert len(r) == 5 and r.trailing_bytes == 100
    assert np.array_equal(r[4], cloth.positions[4])
    w.close()


def test_writer_refuses_time_going_backwards(tmp_path, cloth):
    with TrajectoryWriter(tmp_path / "a.trj", cloth.topology) as w:
        w.write(1.0, cloth.positions[0], {n: v[0] for n, v in cloth.fields.items()})
        with pytest.raises(ValueError, match="increase"):
            w.write(0.5, cloth.positions[1], {n: v[1] for n, v in cloth.fields.items()})


def test_newer_version_says_so(tmp_path, cloth):
    write_trj(tmp_path / "a.trj", cloth)
    raw = bytearray((tmp_path / "a.trj").read_bytes())
    struct.pack_into("<H", raw, 8, 7)
    (tmp_path / "b.trj").write_bytes(bytes(raw))
    with pytest.raises(FormatError, match="newer .trj format version 7") as err:
        TrajectoryReader(tmp_path / "b.trj")
    assert "b.trj" in str(err.value)


def test_foreign_and_damaged_files(tmp_path, cloth):
    (tmp_path / "x.trj").write_bytes(b"solid cube\nfacet normal 0 0 1\n" * 4)
    with pytest.raises(FormatError, match="not a .trj file"):
        TrajectoryReader(tmp_path / "x.trj")
    write_trj(tmp_path / "a.trj", cloth)
    raw = bytearray((tmp_path / "a.trj").read_bytes())
    raw[-20] ^= 0x10  # a flipped bit in the last frame
    (tmp_path / "d.trj").write_bytes(bytes(raw))
    r = TrajectoryReader(tmp_path / "d.trj")
    assert np.array_equal(r[0], cloth.positions[0])
    with pytest.raises(FormatError, match="frame 47: checksum"):
        r[47]


def _read_all(path) -> None:
    r = TrajectoryReader(path)
    r.animation()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_only_format_errors(tmp_path_factory, make_cloth, mutate, data):
    """Random bytes, random truncations and bit flips of a valid file: FormatError or a valid read."""
    path = tmp_path_factory.mktemp("v") / "v.trj"
    write_trj(path, make_cloth(frames=6, nx=4))
    valid = path.read_bytes()
    blob = mutate(valid, data)
    path = tmp_path_factory.mktemp("f") / "f.trj"
    path.write_bytes(blob)
    try:
        _read_all(path)
    except FormatError as err:
        assert "f.trj" in str(err)


def test_bounded_fuzz_loop(tmp_path, make_cloth, fuzz):
    path = tmp_path / "v.trj"
    write_trj(path, make_cloth(frames=6, nx=4))
    valid = path.read_bytes()
    for k, blob in enumerate(fuzz(valid, 300, seed=1)):
        case = tmp_path / f"c{k}.trj"
        case.write_bytes(blob)
        try:
            anim = TrajectoryReader(case).animation()
            assert anim.n_frames <= 6  # a cut file keeps only its whole frames
        except FormatError as err:
            assert f"c{k}.trj" in str(err)


def test_survivor_map_set_after_frames_were_written(tmp_path, cloth):
    path = tmp_path / "merged.trj"
    survivor = np.arange(cloth.n_vertices)
    survivor[5] = 2  # vertex 5 was merged into vertex 2 during the run
    with TrajectoryWriter(path, cloth.topology) as w:
        for k in range(3):
            w.write(float(cloth.times[k]), cloth.positions[k], {n: v[k] for n, v in cloth.fields.items()})
        w.set_survivor(survivor)
        w.write(float(cloth.times[3]), cloth.positions[3], {n: v[3] for n, v in cloth.fields.items()})
    back = TrajectoryReader(path)
    assert len(back) == 4 and np.array_equal(back.topology.survivor, survivor)
    assert np.array_equal(back[3], cloth.positions[3])
    with pytest.raises(ValueError):
        TrajectoryWriter(tmp_path / "x.trj", cloth.topology).set_survivor(survivor[:-1])


def test_seamed_triangles_follow_the_survivors():
    # two triangles sharing the edge 1-2 once vertex 3 is merged into 0; a third collapses
    topo = Topology(triangles=np.array([[0, 1, 2], [1, 3, 2], [0, 3, 1]]), piece=np.zeros(4, dtype=np.int64),
                    uv=np.zeros((4, 2), dtype=np.float32), survivor=np.array([0, 1, 2, 0]))
    assert topo.seamed_triangles().tolist() == [[0, 1, 2], [1, 0, 2]]
    x = np.arange(12.0).reshape(4, 3)
    assert not topo.shows_seamed(x)  # vertex 3 not yet on vertex 0: before the merge
    x[3] = x[0]
    assert topo.shows_seamed(x)
