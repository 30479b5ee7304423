"""Cloth mechanics: model/state, materials, forces, collisions, solvers (SI units)."""
