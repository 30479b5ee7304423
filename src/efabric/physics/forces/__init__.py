"""Force terms: each is built from a ClothModel and evaluates forces (and Jacobians) of a state."""

from efabric.physics.forces.base import ForceResult, ForceTerm, sum_forces

__all__ = ["ForceResult", "ForceTerm", "sum_forces"]
