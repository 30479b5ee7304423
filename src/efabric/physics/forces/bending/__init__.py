"""Bending: E-Fabric hinges whose angles each triangle reads as a curvature rosette (docs/bending.md)."""

from efabric.physics.forces.bending.clamp import mirror_points
from efabric.physics.forces.bending.force import BendingForce
from efabric.physics.forces.bending.plate import plate_law

__all__ = ["BendingForce", "mirror_points", "plate_law"]
