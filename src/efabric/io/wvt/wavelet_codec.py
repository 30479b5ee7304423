"""Wavelet codec: each coded coordinate minus its trend line, an L-level orthogonal periodised DWT along
time (PyWavelets), dead-zone quantised bands (steps in m) and the residual layer (docs/compression.md)."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pywt

from efabric.io.animation import Animation
from efabric.io.wavelet_synthesis import synthesis_plan, synthesise
from efabric.io.wvt.bands import code_band
from efabric.io.wvt.container import BAND, RESIDUAL, chunk, stream
from efabric.io.wvt.header import WvtHeader
from efabric.io.wvt.residual import code_residual
from efabric.io.wvt.search import downhill
from efabric.io.wvt.survivors import to_absolute, to_relative

_SEARCH_FACTORS = (0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
_DEAD_ZONE = 0.6  # coefficients below 0.6 steps quantise to zero (rounding would be 0.5)


def _levels_for(n_frames: int, wavelet: str, max_levels: int) -> tuple[int, int]:
    """Decomposition depth and zero-padded length (a multiple of 2^levels)."""
    dec_len = pywt.Wavelet(wavelet).dec_len
    levels = max(0, min(max_levels, pywt.dwt_max_level(n_frames, dec_len))) if n_frames > 1 else 0
    return levels, -(-n_frames // (1 << levels)) * (1 << levels)


def _coefficients(bands: list[np.ndarray], steps: np.ndarray) -> np.ndarray:
    """Integer bands (length, n, 3) -> the float32 coefficient array (padded frames, 3 n), bands stacked
    coarse to fine as the decoder fills it."""
    return np.concatenate([(q.astype(np.float32) * np.float32(s)).reshape(len(q), -1)
                           for q, s in zip(bands, steps, strict=True)])


def wavelet_frames(header: WvtHeader, coef: np.ndarray, threads: int = 1) -> np.ndarray:
    """Frames (F, n_coded, 3) float32 from the coefficient array (padded frames, 3 n_coded)."""
    start, change = header.trend_line()
    plan = synthesis_plan(header.wavelet, header.levels, header.padded_frames)
    frames = synthesise(coef, plan, start, change, header.n_frames, threads)
    return to_absolute(header, frames.reshape(header.n_frames, -1, 3))


def wavelet_streams(anim: Animation, header: WvtHeader, x: np.ndarray, max_levels: int,
                    level: int) -> Iterator[bytes]:
    """Step search at zstd level 3, then the winner at `level`, with ever tighter residual margins: the
    candidates for the encoder to check by decoding."""
    f, tolerance = anim.n_frames, header.tolerance
    levels, padded = _levels_for(f, header.wavelet, max_levels)
    trend_step = tolerance / 4
    target = to_relative(header, x)
    ends = (np.rint(target[[0, -1]].astype(np.float64) / trend_step).astype(np.int64).transpose(1, 0, 2) if f
            else header.ends)
    header = replace(header, levels=levels, padded_frames=padded, band_steps=np.ones(levels + 1), ends=ends,
                     trend_step=trend_step)
    signal = np.zeros((padded, len(header.coded), 3), np.float32)
    signal[:f] = target - header.trend().reshape(f, len(header.coded), 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        coeffs = (pywt.wavedec(signal, header.wavelet, mode="periodization", level=levels, axis=0)
                  if levels else [signal])
    _, layouts = _encode_with_step(anim, header, coeffs, x, tolerance, level=3)  # each band's layout
    best = tolerance * downhill(
        lambda k: len(_encode_with_step(anim, header, coeffs, x, tolerance * k, level=3, layouts=layouts)[0]),
        _SEARCH_FACTORS, 1.0)
    for margin in (1e-3, 1e-2, 1e-1):  # tighten the residual layer until the real decoder meets the bound
        yield _encode_with_step(anim, header, coeffs, x, best, level=level, margin=margin)[0]


def _encode_with_step(anim: Animation, header: WvtHeader, coeffs: list[np.ndarray], x: np.ndarray,
                      step: float, *, level: int, margin: float = 1e-3,
                      layouts: list[tuple[int, ...]] | None = None) -> tuple[bytes, list[tuple[int, ...]]]:
    """The whole stream for one quantiser step: bands, then the residual that enforces the tolerance;
    and the layout each band chose (from `layouts`, default all: temporal ones for the approximation)."""
    steps = np.full(header.levels + 1, step)
    bands = [(np.sign(c) * np.floor(np.abs(c) / step + (1.0 - _DEAD_ZONE))).astype(np.int64) for c in coeffs]
    header = replace(header, band_steps=steps)
    approx = wavelet_frames(header, _coefficients(bands, steps))
    layouts = layouts or [(0, 1, 2, 3)] + [(0, 1)] * header.levels
    coded = [code_band(q, header.pred, tried) for q, tried in zip(bands, layouts, strict=True)]
    chunks = [chunk(BAND, j, raw, level) for j, raw in enumerate(coded)]
    chunks.append(chunk(RESIDUAL, 0, code_residual(approx, x, header.tolerance * (1.0 - margin),
                                                   header.pred), level))
    return stream(anim, header, chunks, level), [(raw[0] & 3,) for raw in coded]
