"""The .wvt codec: the guaranteed maximum error, progressive decoding, seam survivors, bad streams."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import pywt
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import FormatError
from efabric.io import wvt
from efabric.io.animation import kg_error, max_vertex_error, raw_float32_bytes, rms_vertex_error
from efabric.io.mesh_prediction import predictors, reconstruct, residuals
from efabric.io.range_coding import decode_band, decode_corrections, encode_band, encode_corrections
from efabric.io.temporal_prediction import forward, inverse, level_frames
from efabric.io.wavelet_synthesis import synthesis_plan, synthesise
from efabric.physics.grid import rectangle_mesh


@pytest.mark.parametrize("codec", ["wavelet", "grid"])
@pytest.mark.parametrize("tolerance", [1e-4, 1e-3, 5e-3])
def test_max_error_is_guaranteed(cloth, tolerance, codec):
    data = wvt.encode(cloth, tolerance, codec=codec)
    dec = wvt.decode(data)
    assert dec.header.grid == (codec == "grid")
    err = max_vertex_error(dec.animation.positions, cloth.positions)
    assert err <= tolerance
    assert dec.header.max_error == pytest.approx(err)  # the file states what the encoder measured
    assert dec.header.rms_error == pytest.approx(rms_vertex_error(dec.animation.positions, cloth.positions))
    assert dec.complete


def test_auto_keeps_the_smaller_codec(make_cloth):
    anim = make_cloth(frames=40, nx=6, fields=False)
    sizes = [len(wvt.encode(anim, 1e-3, codec=c, level=3)) for c in ("wavelet", "grid")]
    assert len(wvt.encode(anim, 1e-3, level=3)) == min(sizes)


@settings(max_examples=40, deadline=None)
@given(frames=st.integers(0, 70), levels=st.integers(0, 6), seed=st.integers(0, 2**31),
       drop=st.integers(0, 7))
def test_temporal_prediction_round_trip(frames, levels, seed, drop):
    """Lossless in integers; the levels partition the frames; a missing level is its prediction alone."""
    rng = np.random.default_rng(seed)
    q = rng.integers(-10**6, 10**6, size=(frames, 3, 3))
    res = forward(q, levels)
    assert np.array_equal(np.sort(np.concatenate(level_frames(frames, levels))), np.arange(frames))
    assert np.array_equal(inverse(res, frames, levels, (3, 3)), q)
    if 1 <= drop <= levels:  # exact up to the dropped level, then predicted from it
        cut = inverse(res[:drop] + [None] * (levels + 1 - drop), frames, levels, (3, 3))
        kept = np.concatenate(level_frames(frames, levels)[:drop])
        assert np.array_equal(cut[kept], q[kept])


def test_temporal_prediction_is_exact_on_cubic_motion():
    """The 4-point interpolation reproduces cubics: only the level-0 frames and the ends carry residuals."""
    f = np.arange(65)
    q = (2 * f**3 - 5 * f**2 + 7 * f)[:, None, None] * 16
    res = forward(q, 4)
    interior = [r[(fr >= 3 * h) & (fr + 3 * h <= 64)] for r, fr, h in
                zip(res[1:], level_frames(65, 4)[1:], (8, 4, 2, 1), strict=True)]
    assert all(np.count_nonzero(r) == 0 for r in interior)


def test_noisy_motion_still_meets_the_bound(make_cloth):
    """White noise defeats the wavelets; the residual layer must still enforce the bound."""
    anim = make_cloth(frames=33, nx=6, fields=False)
    rng = np.random.default_rng(3)
    noisy = anim.positions + rng.normal(scale=4e-3, size=anim.positions.shape).astype(np.float32)
    noisy[:, anim.topology.survivor] = noisy  # keep eliminated particles on their survivors
    anim = type(anim)(anim.topology, anim.times, noisy[:, anim.topology.survivor])
    dec = wvt.decode(wvt.encode(anim, 1e-3)).animation
    assert max_vertex_error(dec.positions, anim.positions) <= 1e-3


def test_smooth_cloth_compresses_well(make_cloth):
    anim = make_cloth(frames=96, nx=12, fields=False)
    data = wvt.encode(anim, 1e-3)
    assert raw_float32_bytes(anim) / len(data) > 15


def test_eliminated_particles_follow_their_survivors(cloth):
    dec = wvt.decode(wvt.encode(cloth, 1e-3))
    topo = cloth.topology
    assert len(dec.header.coded) < topo.n_vertices
    pos = dec.animation.positions
    assert np.array_equal(pos, pos[:, topo.survivor])


@pytest.mark.parametrize("codec", ["wavelet", "grid"])
def test_particles_that_merge_during_the_run_are_coded_relative_to_survivors(cloth, codec):
    """Seams close while the run goes on: before frame 10 the eliminated particles are elsewhere."""
    topo = cloth.topology
    eliminated = np.flatnonzero(topo.survivor != np.arange(topo.n_vertices))
    pos = cloth.positions.copy()
    pos[:10, eliminated] += np.linspace(0.05, 0.0, 10, dtype=np.float32)[:, None, None]
    anim = type(cloth)(topo, cloth.times, pos, cloth.fields)
    dec = wvt.decode(wvt.encode(anim, 1e-3, codec=codec))
    assert dec.header.relative and len(dec.header.coded) == topo.n_vertices
    assert max_vertex_error(dec.animation.positions, pos) <= 1e-3
    after = dec.animation.positions[10:]
    assert max_vertex_error(after[:, eliminated], after[:, topo.survivor[eliminated]]) <= 2e-3


def test_topology_times_and_fields_are_lossless(cloth):
    anim = wvt.decode(wvt.encode(cloth, 1e-3)).animation
    assert np.array_equal(anim.times, cloth.times)
    assert np.array_equal(anim.topology.triangles, cloth.topology.triangles)
    assert np.array_equal(anim.topology.uv, cloth.topology.uv)
    assert np.array_equal(anim.topology.survivor, cloth.topology.survivor)
    assert np.array_equal(anim.topology.piece, cloth.topology.piece)
    assert anim.topology.piece_names == ("front", "back")
    for name, values in cloth.fields.items():
        assert np.array_equal(anim.fields[name], values)
    irregular = np.cumsum(np.random.default_rng(1).exponential(0.03, cloth.n_frames)) + 1e5
    odd = type(cloth)(cloth.topology, irregular, cloth.positions, cloth.fields)
    assert np.array_equal(wvt.decode(wvt.encode(odd, 1e-3, level=3)).animation.times, irregular)


@pytest.mark.parametrize("codec", ["wavelet", "grid"])
def test_progressive_prefixes_refine_monotonically(make_cloth, codec):
    anim = make_cloth(frames=96, nx=10, fields=True)
    data = wvt.encode(anim, 1e-3, codec=codec)
    ends = wvt.chunk_boundaries(data)
    rms, maxes = [], []
    for end in ends[:-1]:  # the last chunk holds the fields, not geometry
        dec = wvt.decode(data[:end], partial=True)
        rms.append(rms_vertex_error(dec.animation.positions, anim.positions))
        maxes.append(max_vertex_error(dec.animation.positions, anim.positions))
        assert not dec.complete and dec.animation.topology.fields == {}
    assert all(b <= a for a, b in zip(rms, rms[1:], strict=False))
    assert rms[0] > 10 * rms[-1]
    assert maxes[-1] <= 1e-3 < maxes[0]
    # a cut inside a chunk decodes as the prefix of whole chunks before it
    mid = wvt.decode(data[: (ends[1] + ends[2]) // 2], partial=True)
    assert mid.chunks_read == 2


@pytest.mark.parametrize(("wavelet", "levels", "frames"), [("sym8", 3, 121), ("db2", 2, 16), ("haar", 0, 5)])
def test_synthesis_inverts_pywavelets(wavelet, levels, frames):
    """The compiled multi-level synthesis plus trend equals pywt.waverec (float32 rounding), over more
    columns than one block, with any number of threads."""
    rng = np.random.default_rng(2)
    padded = -(-frames // 2**levels) * 2**levels
    signal = rng.normal(size=(padded, 1100)).astype(np.float32)
    coeffs = pywt.wavedec(signal, wavelet, mode="periodization", level=levels, axis=0) if levels else [signal]
    base, slope = rng.normal(size=(2, 1100)).astype(np.float32)
    plan = synthesis_plan(wavelet, levels, padded)
    coef = np.concatenate(coeffs).astype(np.float32)
    out = synthesise(coef, plan, base, slope, frames)
    t = np.arange(frames)[:, None] / max(frames - 1, 1)
    assert np.allclose(out, signal[:frames] + base + slope * t, atol=1e-5)
    assert np.array_equal(out, synthesise(coef, plan, base, slope, frames, threads=3))


@pytest.mark.parametrize("codec", ["wavelet", "grid"])
def test_threads_do_not_change_the_result(make_cloth, codec):
    """Bands decoded in a thread pool and the transform split over column ranges give the same bits."""
    anim = make_cloth(frames=64, nx=8, fields=False)
    data = wvt.encode(anim, 1e-3, codec=codec, level=3)
    one = wvt.decode(data, threads=1).animation.positions
    assert np.array_equal(one, wvt.decode(data, threads=3).animation.positions)
    assert max_vertex_error(one, anim.positions) <= 1e-3


def test_truncated_stream_is_refused_unless_partial(cloth):
    data = wvt.encode(cloth, 1e-3)
    with pytest.raises(FormatError, match="truncated"):
        wvt.decode(data[:-10], path="x.wvt")
    with pytest.raises(FormatError, match="HEAD"):
        wvt.decode(data[:30], partial=True)


def test_newer_version_and_foreign_files(cloth):
    data = bytearray(wvt.encode(cloth, 1e-3))
    struct.pack_into("<H", data, 8, wvt.VERSION + 1)
    with pytest.raises(FormatError, match=f"newer .wvt format version {wvt.VERSION + 1}"):
        wvt.decode(bytes(data), path="n.wvt")
    with pytest.raises(FormatError, match="not a .wvt file"):
        wvt.decode(b"glTF" + bytes(40), path="f.wvt")


def test_kg_error_reference():
    """KG error of a uniform offset d on frames whose vertices spread r from the centroid is 100 d / r."""
    a = np.zeros((2, 2, 3))
    a[:, 0, 0], a[:, 1, 0] = -1.0, 1.0
    assert kg_error(a, a + [0.0, 0.0, 0.01]) == pytest.approx(1.0)


@settings(max_examples=25, deadline=None)
@given(nx=st.integers(2, 7), ny=st.integers(1, 6), seed=st.integers(0, 2**31),
       pattern=st.sampled_from(["right", "alternating"]))
def test_mesh_prediction_round_trip(nx, ny, seed, pattern):
    rng = np.random.default_rng(seed)
    v2, tris = rectangle_mesh(1.0, 1.0, nx, ny, pattern)
    perm = rng.permutation(len(v2))
    tris = np.argsort(perm)[tris]  # vertex numbering scrambled
    values = rng.integers(-1000, 1000, size=(len(v2), 4))
    p = predictors(tris, len(v2))
    assert np.array_equal(reconstruct(residuals(values, p), p), values)
    if pattern == "right":  # every pair of neighbouring triangles is a parallelogram
        affine = (v2[perm] @ [[3.0], [5.0]] * 2 * nx * ny).round().astype(np.int64) + 7
        assert np.count_nonzero(residuals(affine, p)) <= 3  # exact except on the seed triangle


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_fuzz_only_format_errors(make_cloth, mutate, data):
    """Random bytes, truncations and bit flips of a valid stream: FormatError or a clean decode."""
    valid = _small_stream(make_cloth, data.draw(st.sampled_from(["wavelet", "grid", "sparse"])))
    blob = mutate(valid, data)
    for partial in (False, True):
        try:
            wvt.decode(blob, path="fuzz.wvt", partial=partial)
        except FormatError as err:
            assert "fuzz.wvt" in str(err)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_damaged_payloads_with_valid_checksums(make_cloth, data):
    """Garbage inside range-coded chunks whose checksums were recomputed (so that the decoders see it,
    group decisions included): FormatError naming the file, or a clean decode, never a crash."""
    valid = _small_stream(make_cloth, "sparse")
    ends = wvt.chunk_boundaries(valid)
    k = data.draw(st.integers(1, len(ends) - 1))  # a band or the residual, not HEAD
    start, end = ends[k - 1] + 16, ends[k]  # 16-byte chunk header: tag, index, size, CRC
    raw = bytearray(valid)
    for _ in range(data.draw(st.integers(1, 8))):
        raw[data.draw(st.integers(start, end - 1))] = data.draw(st.integers(0, 255))
    struct.pack_into("<I", raw, start - 4, zlib.crc32(bytes(raw[start:end])))
    for partial in (False, True):
        try:
            dec = wvt.decode(bytes(raw), path="garbage.wvt", partial=partial)
            assert dec.animation.positions.shape == (64, make_cloth(frames=64, nx=6).n_vertices, 3)
        except FormatError as err:
            assert "garbage.wvt" in str(err)


_CACHE: dict[str, bytes] = {}


def _small_stream(make_cloth, codec: str = "wavelet") -> bytes:
    """A small stream of each codec; "sparse": a wavelet stream whose fine bands use group decisions."""
    if codec not in _CACHE:
        anim = make_cloth(frames=64, nx=6, fields=False) if codec == "sparse" else make_cloth(frames=20, nx=4)
        _CACHE[codec] = wvt.encode(anim, 1e-3, codec="wavelet" if codec == "sparse" else codec, level=3)
    return _CACHE[codec]


@pytest.mark.parametrize("codec", ["wavelet", "grid", "sparse"])
def test_bounded_fuzz_loop(make_cloth, fuzz, codec):
    valid = _small_stream(make_cloth, codec)
    outcomes = {"format_error": 0, "decoded": 0}
    for blob in fuzz(valid, 300):
        try:
            wvt.decode(blob, path="loop.wvt")
            outcomes["decoded"] += 1
        except FormatError:
            outcomes["format_error"] += 1
    assert outcomes["format_error"] >= 290  # checksums catch flips; truncations and noise are refused


@pytest.mark.parametrize(("version", "codec", "frames", "nx", "fields"),
                         [(2, "wavelet", 20, 4, True), (2, "grid", 20, 4, True), (3, "wavelet", 64, 6, False),
                          (3, "grid", 20, 4, True)])
def test_older_versions_still_decode(make_cloth, version, codec, frames, nx, fields):
    """Streams written by format version 2 (zstd byte planes) and 3 (range coder without group flags;
    the version 3 wavelet stream has sparse bands) decode within their bound (tests/io/data)."""
    data = (Path(__file__).parent / "data" / f"v{version}_{codec}.wvt").read_bytes()
    assert struct.unpack_from("<H", data, 8)[0] == version
    anim = make_cloth(frames=frames, nx=nx, fields=fields)
    dec = wvt.decode(data)
    assert dec.complete and dec.header.grid == (codec == "grid")
    err = max_vertex_error(dec.animation.positions, anim.positions)
    assert err <= 1e-3 and dec.header.max_error == pytest.approx(err)
    if fields:
        assert np.array_equal(dec.animation.fields["strain"], anim.fields["strain"])


@settings(max_examples=40, deadline=None)
@given(nx=st.integers(1, 6), length=st.integers(0, 9), seed=st.integers(0, 2**31),
       scale=st.sampled_from([0, 1, 3, 40, 10**5, 10**15]), zeros=st.sampled_from([0.0, 0.9, 0.99]))
def test_range_coded_bands_round_trip(nx, length, seed, scale, zeros):
    """Every integer field, from all zeros to 50-bit escapes, decodes exactly, with or without the mesh,
    in the version 3 layouts and with version 4's group flags."""
    rng = np.random.default_rng(seed)
    v2, tris = rectangle_mesh(1.0, 1.0, nx, nx)
    p = predictors(tris, len(v2))
    q = np.rint(rng.laplace(scale=max(scale, 1e-9), size=(length, len(v2), 3))).astype(np.int64)
    q[rng.random(q.shape[:2]) < zeros] = 0  # whole vertices zero, as in the fine bands
    res = residuals(q.transpose(1, 0, 2), p).transpose(1, 0, 2)
    diff = np.diff(res, axis=0, prepend=0)
    for sparse, groups in ((False, False), (True, False), (True, True)):
        for values, spatial, temporal in ((res, True, False), (q, False, False), (diff, True, True)):
            coded = encode_band(values, p, sparse, groups)
            got = decode_band(coded, length, p, spatial, temporal, sparse, None, groups=groups)
            assert np.array_equal(got, q)
    floats = decode_band(encode_band(q, p, True), length, p, False, False, True, 0.5)
    assert np.array_equal(floats, (q * np.float32(0.5)).astype(np.float32).reshape(length, 3 * len(v2)))
    flat = np.flatnonzero(rng.random(length * len(v2)) < rng.choice([0.01, 0.3]))
    values = rng.integers(-3, 4, size=(len(flat), 3))
    for groups in (False, True):
        coded = encode_corrections(flat, values, length, p, groups)
        got = decode_corrections(coded, length, len(flat), p, groups)
        assert np.array_equal(got[0], flat) and np.array_equal(got[1], values)
        if len(flat):  # a stream that holds a different number of corrections is refused
            assert decode_corrections(coded, length, len(flat) - 1, p, groups) is None


def test_group_flags_shrink_sparse_bands():
    """A patch of 2 % of the vertices moving over a still sheet (a fine band of settling cloth): one
    decision per 16 vertices costs less than one per vertex, for band values and corrections."""
    rng = np.random.default_rng(5)
    v2, tris = rectangle_mesh(1.0, 1.0, 30, 30)
    p = predictors(tris, len(v2))
    centre = 0.5 + 0.3 * np.stack([np.cos(np.arange(40) / 6), np.sin(np.arange(40) / 6)], 1)
    near = np.linalg.norm(v2[None] - centre[:, None], axis=2) < 0.08
    q = rng.integers(-2, 3, size=(40, len(v2), 3)) * near[..., None]
    assert len(encode_band(q, p, True, True)) < len(encode_band(q, p, True, False))
    flat = np.flatnonzero(near.reshape(-1) & (rng.random(near.size) < 0.5))
    values = rng.integers(-3, 4, size=(len(flat), 3))
    with_groups, without = (len(encode_corrections(flat, values, 40, p, g)) for g in (True, False))
    assert with_groups < without


@settings(max_examples=40, deadline=None)
@given(blob=st.binary(max_size=300), length=st.integers(0, 6))
def test_range_decoder_survives_random_bytes(blob, length):
    v2, tris = rectangle_mesh(1.0, 1.0, 3, 3)
    p = predictors(tris, len(v2))
    for groups in (False, True):
        out = decode_band(blob, length, p, True, True, True, None, groups=groups)
        assert out is None or out.shape == (length, len(v2), 3)
        got = decode_corrections(blob, length, 5, p, groups)
        assert got is None or len(got[0]) == 5
