"""Seam vertex pairs of a dart: both legs end at its tip, which is sewn to nothing."""

from __future__ import annotations

import numpy as np

from efabric.garment.assemble import seam_vertex_pairs
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.pieces import Piece
from efabric.patterns.seams import BoundaryRange, Seam


def test_a_darts_tip_is_not_paired_with_itself():
    # a 1 m square with a dart cut into its top edge: legs 3 -> 4 and 5 -> 4, tip 4
    outline = np.array([(0, 0), (1, 0), (1, 1), (0.6, 1), (0.5, 0.6), (0.4, 1), (0, 1)], dtype=float)
    mesh = mesh_piece(Piece("p", outline), 28.0, edge_length=0.2)
    dart = Seam(BoundaryRange("p", 3, 4), BoundaryRange("p", 5, 4, -1), "dart")
    pairs = seam_vertex_pairs({"p": mesh}, [dart], {"p": 10})
    legs = 10 + mesh.boundary[[3, 5]]
    assert pairs.tolist() == [sorted(legs.tolist())]
