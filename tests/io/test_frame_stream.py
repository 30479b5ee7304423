"""Live frame messages: round trips against the positions sent, the quantisation bound, the
header layout read independently with struct, and damaged messages refused."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from efabric.errors import FormatError
from efabric.io.frame_stream import decode_frame, encode_frame


def positions(n: int = 500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([-0.3, -0.2, 0.6], [0.3, 0.2, 1.5], size=(n, 3))


def test_float32_round_trip_is_float32_exact():
    x = positions()
    frame = decode_frame(encode_frame(7, 12, 0.4, x, "float32"))
    assert (frame.job, frame.index, frame.time) == (7, 12, 0.4)
    np.testing.assert_array_equal(frame.positions, x.astype(np.float32))


def test_uint16_error_is_within_half_a_grid_step():
    x = positions()
    data = encode_frame(1, 0, 0.0, x)
    frame = decode_frame(data)
    step = (x.max(axis=0) - x.min(axis=0)) / 65535
    err = np.abs(frame.positions - x)
    assert np.all(err <= step / 2 + 2e-7)  # plus float32 rounding of metre-sized values
    assert err.max() <= frame.tolerance
    assert err.max() > 0  # it is quantised: a check that could have said 0 error
    assert len(data) == 32 + 24 + 6 * len(x)


def test_header_layout_read_with_struct():
    data = encode_frame(2**40 + 3, 99, 1.25, positions(4), "float32")
    magic, version, encoding, job, index, time, n = struct.unpack_from("<4sHHQIdI", data)
    assert (magic, version, encoding, job, index, time, n) == (b"EFRM", 1, 0, 2**40 + 3, 99, 1.25, 4)
    assert struct.calcsize("<4sHHQIdI") == 32
    np.testing.assert_array_equal(np.frombuffer(data[32:], "<f4").reshape(4, 3), positions(4).astype("<f4"))


def test_flat_and_empty_frames():
    flat = positions(10)
    flat[:, 2] = 1.0  # no extent along z: a zero grid step must not divide by zero
    np.testing.assert_allclose(decode_frame(encode_frame(0, 0, 0.0, flat)).positions, flat, atol=2e-5)
    assert decode_frame(encode_frame(0, 0, 0.0, np.zeros((0, 3)))).positions.shape == (0, 3)


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        (lambda d: d[:20], "shorter than its 32-byte header"),
        (lambda d: b"XXXX" + d[4:], "wrong magic"),
        (lambda d: d[:4] + struct.pack("<H", 9) + d[6:], "newer version 9"),
        (lambda d: d[:6] + struct.pack("<H", 5) + d[8:], "unknown frame encoding 5"),
        (lambda d: d[:-2], "expected"),
    ],
)
def test_damaged_messages_are_refused(damage, match):
    with pytest.raises(FormatError, match=match):
        decode_frame(damage(encode_frame(1, 2, 0.1, positions(8))))


def test_bad_positions_are_refused_when_sending():
    x = positions(3)
    x[1, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        encode_frame(1, 5, 0.1, x)
    with pytest.raises(ValueError, match="unknown frame encoding"):
        encode_frame(1, 5, 0.1, positions(3), "float16")
