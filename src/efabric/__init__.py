"""efabric: physically based virtual textiles and garments.

`import efabric as ef` gives the main objects (loaded on first use, so the import stays cheap):
pattern import and meshing, avatars, garment assembly, the simulation layer, materials, the lab
rigs, trajectory IO and exports. README.md's notebook example shows them together.
"""

from __future__ import annotations

import importlib

from efabric.environment import numba_cache_dir

__version__ = "0.1.0"

numba_cache_dir()  # before any kernel compiles: a writable Numba cache even without a writable HOME

_EXPORTS = {
    # cutting patterns: import, seams, meshing
    "efabric.patterns.dxf": ["read_dxf"],
    "efabric.patterns.garmentcode": ["read_garmentcode"],
    "efabric.patterns.pipeline": ["bundled_garment_files", "prepare_garment", "prepare_pattern"],
    "efabric.patterns.pieces": ["Pattern", "Piece"],
    "efabric.patterns.seams": ["Seam"],
    "efabric.patterns.mesh": ["PieceMesh", "mesh_piece"],
    "efabric.patterns.project": ["load_project"],
    # avatars
    "efabric.avatar.body": ["Avatar"],
    "efabric.avatar.loading": ["load_avatar"],
    "efabric.avatar.parametric": ["default_avatar"],
    # garments: placement, assembly, dressing, scenes and jobs
    "efabric.garment.assemble": ["GarmentCloth", "assemble_garment", "place_garment"],
    "efabric.garment.placement": ["Placement"],
    "efabric.garment.settings": ["DressingSettings"],
    "efabric.garment.dressing": ["DressingResult", "DressingSimulation", "dress"],
    "efabric.garment.scene": ["Scene", "load_scene"],
    "efabric.garment.job": ["PreparedGarment", "default_placements", "garment_cloth", "run_dressing"],
    # the simulation layer
    "efabric.physics.model": ["ClothModel", "State", "build_cloth_model"],
    "efabric.physics.material": ["Material", "PiecewiseLinearCurve"],
    "efabric.physics.forces.cloth": ["cloth_forces"],
    "efabric.physics.solvers": ["BDF2", "BackwardEuler", "Control", "ODESolver", "Solver", "StaticSolver"],
    "efabric.physics.simulation": ["FrameRecorder", "Observer", "OnFrame", "Progress", "Simulation",
                                   "simulate"],
    # materials and the virtual laboratory
    "efabric.lab.library": ["Fabric", "library", "resolve_fabric", "resolve_material"],
    "efabric.lab.tensile": ["tensile_test"],
    "efabric.lab.shear": ["shear_test"],
    "efabric.lab.bending_length": ["bending_length_test"],
    "efabric.lab.pure_bending": ["pure_bending_test"],
    "efabric.lab.fast": ["fast_test"],
    "efabric.lab.buckling": ["compression_buckling", "shear_buckling"],
    "efabric.lab.cusick": ["cusick_test"],
    # results
    "efabric.io.animation": ["Animation", "Topology"],
    "efabric.io.trj": ["TrajectoryReader", "TrajectoryWriter", "read_trj", "write_trj"],
    "efabric.io.gltf": ["write_glb"],
    "efabric.errors": ["EfabricError"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE) + ["__version__"]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'efabric' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
