"""Downhill search for the parameter (quantiser step, grid coarsening) that gives the smallest stream."""

from __future__ import annotations


def downhill(size_at, factors: tuple[float, ...], start: float) -> float:
    """The factor with the smallest size_at(factor), walking from start towards smaller sizes (the size
    is unimodal in the quantiser step in practice); each factor is tried at most once."""
    sizes: dict[int, int] = {}

    def at(i: int) -> int:
        if i not in sizes:
            sizes[i] = size_at(factors[i])
        return sizes[i]

    i = factors.index(start)
    for direction in (1, -1):
        while 0 <= i + direction < len(factors) and at(i + direction) < at(i):
            i += direction
    return factors[i]
