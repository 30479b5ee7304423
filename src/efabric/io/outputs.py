"""Output files that appear whole or not at all (efabric.files, where every writer finds them)."""

from __future__ import annotations

from efabric.files import atomic_file, atomic_folder, atomic_path

__all__ = ["atomic_file", "atomic_folder", "atomic_path"]
