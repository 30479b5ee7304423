"""Seams between boundary ranges of two pieces, and belt/sleeve points."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BoundaryRange:
    """Outline vertices of `piece` from `start` to `end` inclusive.

    `direction` +1 walks with increasing index (wrapping past the last vertex), -1 against it.
    """

    piece: str
    start: int
    end: int
    direction: int = 1

    def indices(self, n_outline: int) -> list[int]:
        """The outline vertex indices of the range, in walking order."""
        out = [self.start % n_outline]
        while out[-1] != self.end % n_outline:
            out.append((out[-1] + self.direction) % n_outline)
        return out


@dataclass(frozen=True)
class Seam:
    """Vertex k of range `a` is sewn to vertex k of range `b`."""

    a: BoundaryRange
    b: BoundaryRange
    name: str = ""
