"""Dressing loop: a tube made of two seamed rectangles closes around a cylinder body."""

from types import SimpleNamespace

import numpy as np
import trimesh

from efabric.garment.assemble import GarmentCloth, assemble_garment
from efabric.garment.dressing import DressingSimulation, dress
from efabric.garment.placement import Placement, place_piece
from efabric.garment.scene import Scene
from efabric.garment.settings import SimulationSettings
from efabric.lab.library import resolve_material
from efabric.patterns.mesh import PieceMesh
from efabric.physics.collision.checks import count_inside
from efabric.physics.grid import rectangle_mesh
from efabric.physics.simulation import Observer


def _cylinder_body():
    mesh = trimesh.creation.cylinder(radius=0.15, height=1.6, sections=48)
    mesh.apply_translation([0, 0, 0.8])
    return SimpleNamespace(vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces),
                           landmarks={"waist": np.array([0.0, 0.0, 1.0])})


def _tube(body) -> GarmentCloth:
    width, height = np.pi * 0.16, 0.3
    v, t = rectangle_mesh(width, height, 10, 6)
    on_edge = np.isclose(v[:, 0], 0) | np.isclose(v[:, 0], width) | np.isclose(v[:, 1], 0) | np.isclose(
        v[:, 1], height)
    b = np.flatnonzero(on_edge)
    c = v.mean(axis=0)
    b = b[np.argsort(np.arctan2(v[b, 1] - c[1], v[b, 0] - c[0]))]
    none = np.zeros(0, dtype=np.int64)
    meshes = {k: PieceMesh(k, v, t, b, (), (0.0, 1.0), none) for k in ("front", "back")}
    pos = {k: place_piece(v, (0.0, 1.0), Placement(k, "waist", clearance=0.03), body) for k in meshes}
    mat = resolve_material("cotton-shirting")
    cloth = assemble_garment(meshes, [], {"front": mat, "back": mat}, pos)
    left = np.flatnonzero(np.isclose(v[:, 0], 0))
    right = np.flatnonzero(np.isclose(v[:, 0], width))
    left, right = left[np.argsort(v[left, 1])], right[np.argsort(v[right, 1])]
    n = len(v)
    pairs = np.vstack([np.column_stack([right, n + left]), np.column_stack([left, n + right])])
    return GarmentCloth(cloth.model, cloth.positions, pairs, cloth.belt, cloth.offsets)


def test_two_seamed_rectangles_close_into_a_tube():
    body = _cylinder_body()
    cloth = _tube(body)
    sim = DressingSimulation(cloth, body.vertices, body.faces, Scene().dressing)
    assert sim.largest_seam_gap() > 0.03
    events = _Events()
    result = dress(cloth, body.vertices, body.faces, Scene().dressing.model_copy(
        update={"simulation": SimulationSettings(duration=0.6, time_step=1 / 60, frame_rate=10)}),
        observers=[events])
    assert result.checks["largest_seam_gap_m"] < 1e-3
    assert result.checks["cloth_vertices_inside_body"] == 0
    final = result.final_model
    assert final.n_vertices == cloth.model.n_vertices - len(cloth.seam_pairs)
    assert events.names.count("merge") >= 1 and events.names[-1] == "checks"
    assert events.data[-1] == result.checks
    # frames keep every original particle, one every 0.1 s from 0; the hinges now cross the seams
    assert len(result.frames) == 7 and np.allclose(result.frame_times, np.arange(7) * 0.1, atol=1e-9)
    assert all(f.shape == (cloth.model.n_vertices, 3) for f in result.frames)
    assert len(final.hinges) > len(cloth.model.hinges)
    assert np.all(np.isfinite(result.state.x))
    assert count_inside(result.state.x, body.vertices, body.faces) == 0
    # each eliminated particle follows an original one that is kept, at the same place
    rep = result.original_survivor
    kept = rep == np.arange(len(rep))
    assert kept.sum() == final.n_vertices and np.all(kept[rep])
    positions = result.state.x[result.survivor]
    assert np.array_equal(positions[rep], positions) and np.array_equal(result.frames[-1], positions)


class _Events(Observer):
    def __init__(self):
        self.names, self.data = [], []

    def on_event(self, sim, name, data):
        self.names.append(name)
        self.data.append(data)


def test_partners_placed_together_are_merged_before_the_first_step():
    # panels laid out edge to edge (GarmentCode's centre seams): those partners are one particle
    # from the start, the others still open
    body = _cylinder_body()
    cloth = _tube(body)
    x = cloth.positions.copy()
    a, b = cloth.seam_pairs[:7].T  # the first side seam, placed shut
    x[b] = x[a]
    placed = GarmentCloth(cloth.model, x, cloth.seam_pairs, cloth.belt, cloth.offsets)
    run = DressingSimulation(placed, body.vertices, body.faces, Scene().dressing)
    assert run.merges == 1 and run.state.t == 0.0
    assert run.model.n_vertices == cloth.model.n_vertices - 7
    assert len(run.pairs) == len(cloth.seam_pairs) - 7
