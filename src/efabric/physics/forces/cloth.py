"""The cloth's force set built from its model, with the Jacobians a solver asks for."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from efabric.physics.forces.base import ForceTerm
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity, MassDamping, ScaledForce, Wind
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.model import ClothModel

JACOBIANS = ("definite", "exact")


def cloth_forces(
    model: ClothModel, jacobian: str, *, gravity: Sequence[float] | None = (0.0, 0.0, -9.81),
    damping: float | None = None, wind: Sequence[float] = (0.0, 0.0, 0.0), wind_drag: float = 1.0,
    clamp: dict | None = None,
) -> list[ForceTerm]:
    """Membrane, bending, gravity (a ScaledForce, first after the two: phases switch it), mass
    damping (`damping` 1/s; None: the materials' own; 0: none) and wind where it blows (m/s).

    jacobian: a solver's `jacobian`, "definite" (projected membrane, Gauss-Newton bending: positive
    semi-definite stiffness for implicit steps) or "exact"; clamp: BendingForce's clamp keywords."""
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    definite = jacobian == "definite"
    forces: list[ForceTerm] = [MembraneForce(model, projected=definite),
                               BendingForce(model, psd=definite, **(clamp or {}))]
    if gravity is not None:
        forces.append(ScaledForce(Gravity(model, gravity)))
    if damping != 0.0:
        forces.append(MassDamping(model, damping))
    if np.any(np.asarray(wind, dtype=float) != 0.0):
        forces.append(Wind(model, wind, wind_drag))
    return forces
