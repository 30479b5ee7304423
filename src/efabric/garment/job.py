"""A dressing job end to end: pattern pipeline, avatar, placement, simulation, trajectory, summary."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from efabric.errors import ConfigError, EfabricError, MaterialError, config_error
from efabric.garment.assemble import GarmentCloth, assemble_garment, place_garment
from efabric.garment.auto_placement import automatic_placements
from efabric.garment.dressing import DressingSimulation, failed_checks, final_checks
from efabric.garment.placement import Placement, placement_from_entry
from efabric.garment.render import render_dressed
from efabric.garment.scene import Scene
from efabric.io.animation import Topology
from efabric.io.outputs import atomic_file
from efabric.io.trj import TrajectoryWriter, _header, _record_dtype
from efabric.lab.library import resolve_material
from efabric.patterns.mesh import PieceMesh
from efabric.patterns.pieces import Pattern
from efabric.patterns.seams import Seam
from efabric.physics.material import Material
from efabric.physics.simulation import Observer, Progress, Simulation

# Rough peak memory of a dressing run (docs/reliability.md, "Cost estimate"): per cloth vertex the
# state, forces, three block-sparse Jacobians (about 20 3x3 blocks a row: membrane neighbours and
# bending patches), the direct solver's fill and the collision structures; per avatar triangle its
# mesh, normals and BVH. Measured: peak RSS 341 MB at 287 vertices, 504 MB at 5,826, 739 MB at
# 13,043 (skirt on the 18,136-triangle default avatar), 28-31 kB a vertex.
BYTES_PER_VERTEX = 30_000
BYTES_PER_AVATAR_TRIANGLE = 600
BASE_BYTES = 320_000_000  # the interpreter, numpy, scipy, Numba and their caches
GB = 1e9


@dataclass(frozen=True)
class RunLimits:
    """What a run may cost before it is refused (`efabric simulate --max-steps ...` raises them)."""

    max_steps: int = 2_000_000
    max_frames: int = 100_000
    max_trajectory_bytes: float = 2 * GB
    max_memory_bytes: float = 16 * GB


@dataclass(frozen=True)
class RunEstimate:
    """The cost of a dressing run known before it starts: steps, frames and, once meshed, the
    vertices, the trajectory's size in bytes and the peak memory."""

    steps: int
    frames: int
    vertices: int | None = None
    trajectory_bytes: int | None = None
    memory_bytes: int | None = None

    def __str__(self) -> str:
        parts = [f"{self.steps:,} steps", f"{self.frames:,} frames"]
        if self.vertices is not None:
            parts.append(f"{self.vertices:,} vertices")
        if self.trajectory_bytes is not None:
            parts.append(f"trajectory {self.trajectory_bytes / GB:.3g} GB")
        if self.memory_bytes is not None:
            parts.append(f"memory {self.memory_bytes / GB:.3g} GB")
        return ", ".join(parts)


def _count(value: float) -> int:
    """A count estimate as an int, saturating instead of overflowing."""
    return int(min(value, 1e18))


def validated_scene(scene: Scene) -> Scene:
    """The scene validated again (settings assigned in code after loading, as the demo does, are
    checked too): a ConfigError naming the field, before any work."""
    try:
        return Scene.model_validate(scene.model_dump())
    except ValidationError as err:
        raise config_error(err) from None


def schedule_estimate(scene: Scene) -> RunEstimate:
    """Steps and frames of the scene's run: duration over the smaller solver step (seam joining or
    draping; step halvings add more), and one frame per 1/frame_rate s (at most one a step)."""
    sim = scene.simulation
    dt = min(sim.time_step, sim.drape_time_step or sim.time_step)
    steps = _count(math.ceil(sim.duration / dt))
    frames = _count(min(math.floor(sim.duration * sim.frame_rate), steps) + 1)
    return RunEstimate(steps, frames)


def run_estimate(scene: Scene, topology: Topology, avatar_triangles: int) -> RunEstimate:
    """schedule_estimate with the vertices, the exact trajectory size (header + frames x record of
    float32 positions, 12 bytes a vertex) and the rough peak memory."""
    base = schedule_estimate(scene)
    n = len(topology.survivor)
    size = len(_header(topology)) + base.frames * _record_dtype(topology).itemsize
    memory = BASE_BYTES + BYTES_PER_VERTEX * n + BYTES_PER_AVATAR_TRIANGLE * avatar_triangles
    return RunEstimate(base.steps, base.frames, n, int(size), int(memory))


def check_limits(estimate: RunEstimate, limits: RunLimits | None = None) -> RunEstimate:
    """Refuse a run whose estimate is beyond the limits: a ConfigError with the estimate and the
    option that raises the limit."""
    limits = limits or RunLimits()
    checks = [
        (estimate.steps, limits.max_steps, "steps", "--max-steps N", "simulation.time_step"),
        (estimate.frames, limits.max_frames, "frames", "--max-frames N", "simulation.frame_rate"),
        (estimate.trajectory_bytes, limits.max_trajectory_bytes, "GB of trajectory",
         "--max-trajectory-gb GB", "simulation.frame_rate"),
        (estimate.memory_bytes, limits.max_memory_bytes, "GB of memory", "--max-memory-gb GB",
         "garment.spacing"),
    ]
    for value, limit, what, option, item in checks:
        if value is not None and value > limit:
            scale = GB if what.startswith("GB") else 1
            shown = f"{value / scale:.3g}" if scale != 1 else f"{value:,}"
            cap = f"{limit / scale:.3g} GB" if scale != 1 else f"{limit:,}"
            raise ConfigError(f"the run would need {shown} {what}, beyond the limit of {cap} "
                              f"(estimate: {estimate}); shorten it or raise the limit with "
                              f"`efabric simulate {option}`", item=item)
    return estimate


def check_fixed(scene: Scene, garment: PreparedGarment) -> list[tuple[str, int]]:
    """The scene's fixed vertices as (piece, index), each one a vertex of a meshed piece."""
    fixed = []
    for k, spec in enumerate(scene.fixed):
        piece, _, index = spec.rpartition(":")
        mesh = garment.meshes.get(piece)
        if mesh is None:
            raise ConfigError(f"{spec!r}: no such piece in the garment (pieces: {', '.join(garment.meshes)})",
                              item=f"fixed.{k}")
        if int(index) >= len(mesh.vertices):
            raise ConfigError(f"{spec!r}: piece {piece} has vertices 0..{len(mesh.vertices) - 1}",
                              item=f"fixed.{k}")
        fixed.append((piece, int(index)))
    return fixed


@dataclass(frozen=True)
class PreparedGarment:
    """Meshed pieces and their seams; `materials` holds the pieces' own materials (a project's),
    `placements` the pieces' automatic placements where the source gives them (GarmentCode's)."""

    pattern: Pattern
    seams: list[Seam]
    meshes: dict[str, PieceMesh]
    materials: dict[str, Material] = field(default_factory=dict)
    placements: dict[str, Placement] = field(default_factory=dict)

    def __repr__(self) -> str:
        nodes = sum(len(m.vertices) for m in self.meshes.values())
        return (f"PreparedGarment({len(self.meshes)} meshed pieces, {nodes} nodes, {len(self.seams)} seams, "
                f"{len(self.materials)} piece materials)")


def scene_materials(scene: Scene, garment: PreparedGarment, base: Path | None = None) -> dict[str, Material]:
    """Each piece's material: the scene's [materials.pieces] entry, else the piece's own (project
    file), else the scene's default; names and files through resolve_material, paths from `base`."""
    unknown = sorted(set(scene.materials.pieces) - set(garment.meshes))
    if unknown:
        raise ConfigError(f"no such piece in the garment (pieces: {', '.join(garment.meshes)})",
                          item=f"materials.pieces.{unknown[0]}")
    default = resolve_material(scene.materials.default, base)
    chosen = {n: resolve_material(spec, base) for n, spec in scene.materials.pieces.items()}
    return {n: chosen.get(n) or garment.materials.get(n) or default for n in garment.meshes}


def default_placements(garment: PreparedGarment) -> dict[str, Placement]:
    """The source's own placements (GarmentCode's), else slots from the pieces' names, DXF
    categories and seams (`auto_placement`): sleeves and trouser legs on their limbs, bands and
    collars around, front and back torso pieces at the waist or, sewn at the shoulders, from the neck."""
    categories = {p.name: p.category for p in garment.pattern.pieces} if garment.pattern else {}
    return automatic_placements(garment.meshes, garment.seams, categories) | garment.placements


def scene_placements(scene: Scene, garment: PreparedGarment, avatar) -> dict[str, Placement]:
    """Each piece's placement: its scene [placement.NAME] entry (placement_from_entry), else the
    automatic default (default_placements); a name the garment lacks or a landmark the avatar
    lacks is a ConfigError naming the key."""
    unknown = sorted(set(scene.placement) - set(garment.meshes))
    if unknown:
        raise ConfigError(f"no such piece in the garment (pieces: {', '.join(garment.meshes)})",
                          item=f"placement.{unknown[0]}")
    placements = default_placements(garment)
    for name, entry in scene.placement.items():
        mesh = garment.meshes[name]
        placed = placement_from_entry(entry.model_dump(exclude_none=True), placements[name], mesh.vertices,
                                      mesh.grain)
        if placed.transform is None and placed.height not in avatar.landmarks:
            raise ConfigError(f"unknown landmark {placed.height!r} (avatar has: "
                              f"{', '.join(sorted(avatar.landmarks))})", item=f"placement.{name}.landmark")
        placements[name] = placed
    return placements


def garment_cloth(
    garment: PreparedGarment, avatar, materials: Material | dict[str, Material],
    placements: dict[str, Placement] | None = None, fixed: list[tuple[str, int]] = (),
) -> GarmentCloth:
    """The garment's pieces placed around `avatar` (default_placements unless given) and assembled
    into one cloth, in one material or one per piece; `fixed` (piece, vertex) pairs are held."""
    placements = placements or default_placements(garment)
    positions = place_garment(garment.meshes, placements, avatar)
    if isinstance(materials, Material):
        materials = {n: materials for n in garment.meshes}
    return assemble_garment(garment.meshes, garment.seams, materials, positions, list(fixed))


class _TrajectoryFrames(Observer):
    """Writes each frame of a dressing simulation to a .trj as it is made (positions as float32)."""

    def __init__(self, writer: TrajectoryWriter):
        self.writer = writer

    def on_frame(self, sim: Simulation) -> None:
        self.writer.write(sim.state.t, sim.frame_positions().astype(np.float32))

    def on_end(self, sim: DressingSimulation) -> None:
        self.writer.set_survivor(sim.original_survivor())


def run_dressing(
    garment: PreparedGarment, avatar, scene: Scene, out: Path,
    placements: dict[str, Placement] | None = None,
    progress: Callable[[float], None] | None = None, label: str = "garment", base: Path | None = None,
    observers: list[Observer] | tuple = (), limits: RunLimits | None = None,
) -> dict:
    """Dress `avatar`, write out/<label>.trj, out/<label>.png and return the summary figures; material
    paths are taken from `base` (the scene file's folder); `placements` default to the scene's
    (scene_placements).

    Everything is checked before out/ is touched; the trajectory is written under a temporary name
    and renamed at the end, so a failed or interrupted run leaves earlier results as they were and
    keeps what it simulated as out/<label>.partial.trj. The settings are checked first, then the
    steps and frames against `limits` (RunLimits), then fixed vertices and materials, then the
    trajectory size and memory once the cloth is assembled."""
    wall0 = time.perf_counter()
    scene = validated_scene(scene)
    check_limits(schedule_estimate(scene), limits)
    fixed = check_fixed(scene, garment)
    placements = placements or scene_placements(scene, garment, avatar)
    cloth = garment_cloth(garment, avatar, scene_materials(scene, garment, base), placements, fixed)
    model = cloth.model
    topology = Topology(
        triangles=model.triangles, piece=model.piece, uv=model.uv.astype(np.float32),
        survivor=np.arange(model.n_vertices), piece_names=model.piece_names,
    )
    check_limits(run_estimate(scene, topology, len(avatar.faces)), limits)
    sim = DressingSimulation(cloth, avatar.vertices, avatar.faces, scene.dressing)
    out.mkdir(parents=True, exist_ok=True)
    trj = out / f"{label}.trj"
    part = out / f".{label}.trj.part"
    watchers = [*observers] + ([Progress(progress)] if progress is not None else [])
    try:
        with TrajectoryWriter(part, topology) as writer:
            sim.run(observers=[_TrajectoryFrames(writer), *watchers])
    except BaseException as err:
        if part.exists() and part.stat().st_size:
            kept = out / f"{label}.partial.trj"
            part.replace(kept)
            if isinstance(err, EfabricError):
                raise type(err)(f"{err.problem} (the frames so far are in {kept})", path=err.path,
                                item=err.item) from None
            if isinstance(err, KeyboardInterrupt):
                raise KeyboardInterrupt(f"the frames so far are in {kept}") from None
        part.unlink(missing_ok=True)
        raise
    checks = final_checks(sim)
    sim.emit("checks", **checks)
    wall = time.perf_counter() - wall0
    sim_settings = scene.simulation
    summary = {
        "garment": label,
        "vertices": int(model.n_vertices),
        "triangles": int(model.n_triangles),
        "vertices_after_seaming": int(sim.model.n_vertices),
        "avatar_triangles": int(len(avatar.faces)),
        "simulated_seconds": float(sim.state.t),
        "wall_seconds": round(wall, 3),
        "time_step_s": sim_settings.time_step,
        "drape_time_step_s": sim_settings.drape_time_step or sim_settings.time_step,
        "steps": sim.steps,
        "newton_iterations": sim.newton,
        "seam_pairs": int(len(sim.original_pairs)),
        **checks,
        "failed_checks": failed_checks(checks),
        "time_split_s": {k: round(v, 3) for k, v in sim.timings.items()},
        "trajectory": trj.name,
        "picture": f"{label}.png",
    }
    with atomic_file(out / f"{label}.png") as fh:
        render_dressed(fh, (avatar.vertices, avatar.faces), (sim.state.x, sim.model.triangles),
                       title=f"{label}: {summary['simulated_seconds']:.1f} s simulated")
    part.replace(trj)
    with atomic_file(out / "summary.json", "w") as fh:
        fh.write(json.dumps(summary, indent=2) + "\n")
    return summary


def check_scene(scene: Scene, base: Path | None = None, limits: RunLimits | None = None) -> RunEstimate:
    """What can be checked of a scene before its garment is meshed: the settings, the steps and
    frames against `limits`, and every material it names (library names or files from `base`)."""
    scene = validated_scene(scene)
    estimate = check_limits(schedule_estimate(scene), limits)
    named = [("materials.default", scene.materials.default),
             *((f"materials.pieces.{k}", v) for k, v in scene.materials.pieces.items())]
    for item, spec in named:
        try:
            resolve_material(spec, base)
        except MaterialError as err:
            if err.path is not None:  # a material file: the error names it and its field
                raise
            raise ConfigError(f"{spec}: {err.problem}", item=item) from None
    return estimate


def scene_garment(scene: Scene, base: Path) -> PreparedGarment:
    """The scene's garment: a project folder, pattern files or a bundled sample (paths relative to
    the scene file's folder `base`). A GarmentCode JSON pattern brings its panels' own placement."""
    from efabric.patterns.pipeline import prepare_garment, prepare_pattern
    from efabric.patterns.project import load_project

    settings = scene.garment
    if settings.project:
        project = load_project(base / settings.project)
        if not project.meshes:
            raise ConfigError("the garment project has no meshes: run `efabric mesh DIR` first",
                              path=base / settings.project)
        folder = base / settings.project
        own = {p.name: resolve_material(p.material, folder) for p in project.config.pieces if p.material}
        return PreparedGarment(project.pattern, project.seams, project.meshes, own)
    files = [base / f for f in settings.pattern_files]
    if any(f.suffix.lower() == ".json" for f in files):
        from efabric.garment.garmentcode import garmentcode_garment

        if len(files) > 1 or settings.seams or settings.unfold_line:
            raise ConfigError("a GarmentCode pattern comes alone, with its own stitches and placement "
                              "(no seams file, no unfold, no other pattern file)", item="garment.pattern")

        garment, placements = garmentcode_garment(files[0], spacing=settings.spacing, lift=settings.lift,
                                                  wrap=settings.wrap)
        return replace(garment, placements=placements)
    if files:
        seam_file = base / settings.seams if settings.seams else None
        pattern, seams, meshes = prepare_pattern(files, seam_file, spacing=settings.spacing,
                                                 units=settings.units, size=settings.size,
                                                 unfold=settings.unfold_line)
        return PreparedGarment(pattern, seams, meshes)
    pattern, seams, meshes = prepare_garment(settings.bundled or "skirt", spacing=settings.spacing)
    return PreparedGarment(pattern, seams, meshes)


def scene_avatar(scene: Scene, base: Path):
    """The scene's avatar: a bundled parametric preset, a parametric body of the scene's measurements
    (the preset's for those not given), or a body mesh file."""
    from efabric.avatar.loading import load_avatar
    from efabric.avatar.parametric import PRESETS, default_avatar, generate_body

    source = scene.avatar.source
    preset = "female" if source == "default" else source
    if scene.avatar.measurements is not None:
        given = scene.avatar.measurements.model_dump(exclude_none=True)
        try:
            measured = replace(PRESETS[preset](), **given)
        except ValueError as err:
            raise ConfigError(str(err), item="avatar.measurements") from None
        return generate_body(measured)
    if source in ("default", "female", "male"):
        return default_avatar(preset)
    return load_avatar(base / source, units=scene.avatar.units, up=scene.avatar.up,
                       recentre=scene.avatar.recentre)
