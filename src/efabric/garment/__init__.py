"""Pieces placed in 3D + seams + materials -> one simulation-ready cloth."""
