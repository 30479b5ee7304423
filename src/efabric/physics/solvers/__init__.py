"""Solvers advance a State of a ClothModel under a list of force terms."""
