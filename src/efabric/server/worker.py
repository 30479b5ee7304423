"""One job in its own worker process: the CLI's pipeline (load_scene ... run_dressing), with its
progress, frame count and outcome written to the job table."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

from efabric.errors import ConfigError, EfabricError
from efabric.garment.job import check_scene, run_dressing, scene_avatar, scene_garment, scene_placements
from efabric.garment.scene import load_scene
from efabric.io import wvt
from efabric.io.gltf import write_glb
from efabric.io.trj import read_trj
from efabric.physics.simulation import Observer
from efabric.server.scenes import public_message
from efabric.server.settings import JobLimits
from efabric.server.store import DONE, FAILED, RUNNING, Store, now

REPORT_EVERY_S = 0.2  # progress and frame count reach the table at most this often
EXPORT_TOLERANCE_M = 1e-3  # the .wvt's guaranteed vertex error (`efabric compress`'s default)


def run_label(label: str) -> str:
    """The job's label as the stem of its result files (letters, digits, . _ -)."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("._")[:64]
    return stem or "garment"


def job_paths(folder: Path, scene: str) -> tuple[Path, Path]:
    """A job folder's scene file (in its unpacked bundle) and its results folder."""
    return folder / "bundle" / scene, folder / "out"


class _Reporter(Observer):
    """Writes the job's progress (simulated over total seconds) and frames so far to the table; stops
    the run if the server that started this worker has died (its rerun owns the job now)."""

    def __init__(self, store: Store, number: int, duration: float):
        self.store, self.number, self.duration = store, number, duration
        self.frames = 0
        self.last = 0.0
        self.parent = os.getppid()

    def on_step(self, sim) -> None:
        if os.getppid() != self.parent:
            raise KeyboardInterrupt("the server has gone")
        self._report(sim.state.t)

    def on_frame(self, sim) -> None:
        self.frames += 1
        self._report(sim.state.t)

    def _report(self, t: float, force: bool = False) -> None:
        clock = time.monotonic()
        if force or clock - self.last >= REPORT_EVERY_S:
            self.last = clock
            self.store.set(self.number, (RUNNING,), progress=min(t / self.duration, 1.0), frames=self.frames)


def _cancelled(_signum, _frame) -> None:
    raise KeyboardInterrupt("cancelled")


def _check_size(garment, avatar, limits: JobLimits) -> None:
    vertices = sum(len(m.vertices) for m in garment.meshes.values())
    if vertices > limits.vertices:
        raise ConfigError(f"the garment has {vertices:,} vertices, beyond this server's limit of "
                          f"{limits.vertices:,}; a coarser garment.spacing makes fewer",
                          item="garment.spacing")
    if len(avatar.faces) > limits.avatar_triangles:
        raise ConfigError(f"the avatar has {len(avatar.faces):,} triangles, beyond this server's limit of "
                          f"{limits.avatar_triangles:,}", item="avatar.source")


def _dress(store: Store, number: int, scene_path: Path, out: Path, label: str, limits: JobLimits) -> tuple:
    scene = load_scene(scene_path)
    base = scene_path.parent
    check_scene(scene, base, limits.run)
    garment = scene_garment(scene, base)
    avatar = scene_avatar(scene, base)
    _check_size(garment, avatar, limits)
    placements = scene_placements(scene, garment, avatar)
    reporter = _Reporter(store, number, scene.simulation.duration)
    summary = run_dressing(garment, avatar, scene, out, placements=placements, label=run_label(label),
                           base=base, observers=[reporter], limits=limits.run)
    write_exports(out, run_label(label))
    return summary, reporter.frames


def write_exports(out: Path, label: str) -> None:
    """The finished trajectory also as an animated .glb (for a browser) and a .wvt (1 mm)."""
    anim = read_trj(out / f"{label}.trj")
    write_glb(out / f"{label}.glb", anim)
    wvt.write_wvt(out / f"{label}.wvt", wvt.encode(anim, EXPORT_TOLERANCE_M))


def run_job(database: str, number: int, folder: str, limits: JobLimits) -> None:
    """The worker process's entry: run job `number` from `folder`, record done or failed (a failed
    check of the final state is not a failure: the summary lists it). SIGTERM (cancel, shutdown)
    stops the run keeping its frames; the server then decides the job's status."""
    signal.signal(signal.SIGTERM, _cancelled)
    store = Store(database)
    row = store.job_by_number(number)
    if row is None or row.status != RUNNING:
        return
    root = Path(folder)
    scene_path, out = job_paths(root, row.scene)
    try:
        summary, frames = _dress(store, number, scene_path, out, row.label, limits)
    except KeyboardInterrupt:
        return
    except EfabricError as err:
        if isinstance(err, ConfigError) and err.path is None:  # a scene setting: name the scene, as the CLI
            err = ConfigError(err.problem, path=scene_path, item=err.item)
        store.set(number, (RUNNING,), status=FAILED, error=public_message(err, root), finished=now())
    except Exception as err:  # noqa: BLE001 - any other failure is the job's one-line reason
        problem = f"internal error: {type(err).__name__}: {err}".splitlines()[0][:500]
        store.set(number, (RUNNING,), status=FAILED, error=problem, finished=now())
    else:
        store.set(number, (RUNNING,), status=DONE, progress=1.0, frames=frames, summary=summary,
                  finished=now())
    finally:
        store.close()
