"""Hanging-sheet benchmark: efabric's implicit and ODE solvers against pyPBD and MuJoCo flex.

A 1 m x 1 m sheet starts horizontal at 1 m height, pinned at the two corners of one edge, and
falls for 2 s under gravity (areal density 0.2 kg/m^2, E*h = 1000 N/m, nu = 0.3, B = 1e-6 N*m).
Each run happens in its own process (separate peak memory); accuracy is the free-corner height
error at 2 s, and its RMS over the 60 Hz frames of the run, against efabric's implicit run with a
ten times smaller step (same scheme, up to 20 Newton iterations a step). Beside a BDF2 run the
backward Euler settings used before BDF2 (3 Newton iterations, residual merit) run for comparison.

    taskset -c 0 .venv/bin/python bench/bench_sheet.py [--sizes 25,100] [--scheme bdf2] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

DENSITY = 0.2  # kg/m^2
EH = 1000.0  # N/m
NU = 0.3
BENDING = 1e-6  # N*m
HEIGHT = 1.0  # m
INTEGRATOR = "discrete"  # MuJoCo 3.17 integrates flex elasticity implicitly only here
FRAME = 1 / 60  # s, corner-height samples
REFERENCE = "efabric implicit, reference"
REFERENCE_NEWTON = 20  # Newton iterations per step of the dt/10 reference: (nearly) every step converges


def sheet_mesh(n: int):
    """n x n vertices on the unit square; pins: the corners (0, 0) and (0, 1); free corner (1, 1)."""
    from efabric.physics.grid import rectangle_mesh

    verts, tris = rectangle_mesh(1.0, 1.0, n - 1, n - 1)
    return verts, tris, np.array([0, n - 1]), n * n - 1


def mean_edge_strain(x: np.ndarray, verts: np.ndarray, tris: np.ndarray) -> float:
    from efabric.physics.model import mesh_topology

    e = mesh_topology(tris)[0]
    rest = np.linalg.norm(verts[e[:, 0]] - verts[e[:, 1]], axis=1)
    return float(np.mean(np.abs(np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1) / rest - 1.0)))


def run_efabric(n: int, dt: float, seconds: float, solver: str, scheme: str, max_newton: int,
                merit: str, refresh: float) -> dict:
    from efabric.lab.library import resolve_material
    from efabric.physics.forces.bending import BendingForce
    from efabric.physics.forces.loads import Gravity
    from efabric.physics.forces.membrane import MembraneForce
    from efabric.physics.model import build_cloth_model
    from efabric.physics.simulation import OnFrame, Simulation, simulate
    from efabric.physics.solvers.implicit import SCHEMES
    from efabric.physics.solvers.ode import integrate_ode

    verts, tris, pins, corner = sheet_mesh(n)
    mat = resolve_material("sheet-bench")  # the values above
    fixed = np.zeros(len(verts), dtype=bool)
    fixed[pins] = True
    model = build_cloth_model(verts, tris, mat, fixed=fixed)
    x0 = np.column_stack([verts, np.full(len(verts), HEIGHT)])
    heights: list[float] = []

    def record(state) -> None:
        heights.append(float(state.x[corner, 2]))

    if solver == "implicit":
        forces = [MembraneForce(model, projected=True), Gravity(model)]
        options = {"strict": False, "max_newton": max_newton, "newton_tol": 1e-3,
                   "lagged": [BendingForce(model)], "merit": merit, "refresh": refresh}
        SCHEMES[scheme](model, forces, **options).advance(model.state(x0), dt)  # compile outside the timing
        sim = Simulation(SCHEMES[scheme](model, forces, **options), model.state(x0))
        start, cpu = time.perf_counter(), time.process_time()
        frame = FRAME * max(1, round(dt / FRAME))  # frames never shorten the steps
        end = simulate(sim, seconds, dt, frame_dt=frame, observers=[OnFrame(record)])
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        extra = {"scheme": scheme, "steps": end.info["step"], "newton_iterations": sim.newton,
                 "factorizations": end.info["factorizations"], "unconverged_steps": end.info["unconverged"]}
    else:
        forces = [MembraneForce(model), BendingForce(model), Gravity(model)]
        integrate_ode(model, forces, model.state(x0), 1e-4, precision=1e-3)
        start, cpu = time.perf_counter(), time.process_time()
        end = integrate_ode(model, forces, model.state(x0), seconds, method="BDF", precision=1e-4,
                            frame_dt=FRAME, on_frame=record)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        dt = float("nan")
        extra = {"rhs_evaluations": end.info["nfev"], "jacobians": end.info["njev"],
                 "factorizations": end.info["nlu"]}
    return {"x": end.x, "wall": wall, "cpu": cpu, "dt": dt, "corner_heights": heights, **extra}


def run_pypbd(n: int, dt: float, seconds: float, iterations: int, substeps: int) -> dict:
    import pypbd as pbd

    verts, tris, pins, corner = sheet_mesh(n)
    sim = pbd.Simulation.getCurrent()
    sim.initDefault()
    model = sim.getModel()
    # PBD is y-up: (x, y, height) -> (x, height, y)
    pos = np.column_stack([verts[:, 0], np.full(len(verts), HEIGHT), verts[:, 1]])
    tri_model = model.addTriangleModel(pos, tris.astype(np.uint32).ravel(), testMesh=False)
    pd = model.getParticles()
    area = np.zeros(len(verts))
    p = verts[tris]
    e, f = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a = 0.5 * np.abs(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0])
    np.add.at(area, tris.ravel(), np.repeat(a / 3.0, 3))
    for i, m in enumerate(area * DENSITY):
        pd.setMass(i, 0.0 if i in pins else float(m))
    # XPBD distance constraints with k = E*h per edge (a spring per unit width) and XPBD isometric
    # bending with stiffness B: the nearest these models come to the membrane and bending moduli.
    model.addClothConstraints(tri_model, 4, EH, EH, EH, EH, NU, NU, False, False)
    model.addBendingConstraints(tri_model, 3, BENDING)
    pbd.TimeManager.getCurrent().setTimeStepSize(dt)
    ts = sim.getTimeStep()
    ts.setValueUInt(pbd.TimeStepController.NUM_SUB_STEPS, substeps)
    ts.setValueUInt(pbd.TimeStepController.MAX_ITERATIONS, iterations)
    steps = int(round(seconds / dt))
    heights = [HEIGHT]
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        ts.step(model)
        heights.append(float(pd.getPosition(corner)[1]))  # frames of 1/60 s: dt = FRAME here
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    q = np.array([pd.getPosition(i) for i in range(len(verts))])
    return {"x": np.column_stack([q[:, 0], q[:, 2], q[:, 1]]), "wall": wall, "cpu": cpu, "dt": dt,
            "steps": steps, "iterations_per_substep": iterations, "substeps": substeps,
            "corner_heights": heights}


def _flex_xml(n: int, timestep: float, pins: str) -> str:
    spacing = 1.0 / (n - 1)
    thickness = float(np.sqrt(12.0 * BENDING * (1 - NU * NU) / EH))  # D = E h^3/(12 (1 - nu^2)) = B
    pin = f'<pin id="{pins}"/>' if pins else ""
    return f"""<mujoco>
  <option timestep="{timestep}" gravity="0 0 -9.81" integrator="{INTEGRATOR}"/>
  <worldbody>
    <flexcomp name="sheet" type="grid" count="{n} {n} 1" spacing="{spacing} {spacing} 1"
              pos="0.5 0.5 {HEIGHT}" dim="2" radius="0.001" mass="{DENSITY}">
      <contact contype="0" conaffinity="0" selfcollide="none"/>
      <edge equality="false"/>
      <elasticity young="{EH / thickness}" poisson="{NU}" thickness="{thickness}" elastic2d="both"/>
      {pin}
    </flexcomp>
  </worldbody>
</mujoco>"""


def run_mujoco(n: int, timestep: float, seconds: float) -> dict:
    import mujoco

    probe = mujoco.MjModel.from_xml_string(_flex_xml(n, timestep, ""))
    data = mujoco.MjData(probe)
    mujoco.mj_forward(probe, data)
    p = data.flexvert_xpos.copy()
    order = np.lexsort((p[:, 1], p[:, 0]))  # same vertex order as sheet_mesh: x major, y minor
    _, _, pins, corner = sheet_mesh(n)
    model = mujoco.MjModel.from_xml_string(_flex_xml(n, timestep, " ".join(str(order[i]) for i in pins)))
    data = mujoco.MjData(model)
    steps = int(round(seconds / timestep))
    frames = {int(round(k * FRAME / timestep)) for k in range(1, int(round(seconds / FRAME)) + 1)}
    heights = [HEIGHT]
    start, cpu = time.perf_counter(), time.process_time()
    for k in range(1, steps + 1):
        mujoco.mj_step(model, data)
        if k in frames:
            heights.append(float(data.flexvert_xpos[order[corner], 2]))
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    x = data.flexvert_xpos[order].copy()
    resets = int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)  # instability resets the state
    return {"x": x, "wall": wall, "cpu": cpu, "dt": timestep, "steps": steps, "unstable_resets": resets,
            "corner_heights": heights}


def worker(args) -> None:
    if args.worker in ("implicit", "ode"):
        out = run_efabric(args.size, args.dt, args.seconds, args.worker, args.scheme, args.max_newton,
                          args.merit, args.refresh)
    elif args.worker == "pypbd":
        out = run_pypbd(args.size, args.dt, args.seconds, args.iterations, args.substeps)
    else:
        out = run_mujoco(args.size, args.dt, args.seconds)
    verts, tris, _, corner = sheet_mesh(args.size)
    x = out.pop("x")
    out.update(vertices=len(verts), corner_height=float(x[corner, 2]),
               mean_edge_strain=mean_edge_strain(x, verts, tris),
               peak_memory_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    print(json.dumps(out))


def start(name: str, size: int, dt: float, seconds: float, cpu: int | None = None,
          **extra) -> subprocess.Popen:
    """A worker process (one thread; pinned to `cpu` if given, else on the parent's cores)."""
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", name, "--size", str(size), "--dt", repr(dt),
           "--seconds", repr(seconds)]
    for key, value in extra.items():
        cmd += [f"--{key}", str(value)]
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    pin = None if cpu is None else (lambda: os.sched_setaffinity(0, {cpu}))
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=pin)


def finish(proc: subprocess.Popen, seconds: float) -> dict:
    out, err = proc.communicate()
    if proc.returncode != 0:
        return {"error": err.strip().splitlines()[-1] if err.strip() else "failed"}
    row = json.loads(out.strip().splitlines()[-1])
    row["sim_seconds_per_wall_second"] = seconds / row["wall"]
    return row


def spawn(name: str, size: int, dt: float, seconds: float, **extra) -> dict:
    return finish(start(name, size, dt, seconds, **extra), seconds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="25,100", help="vertices per side, comma separated")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time, s")
    ap.add_argument("--dt", type=float, default=1 / 60, help="efabric implicit step, s")
    ap.add_argument("--scheme", default="bdf2", choices=["euler", "bdf2"], help="efabric implicit scheme")
    ap.add_argument("--max-newton", type=int, default=5, help="efabric Newton iterations per step")
    ap.add_argument("--merit", default="energy", choices=["energy", "residual"],
                    help="efabric line-search merit")
    ap.add_argument("--refresh", type=float, default=0.25,
                    help="efabric: refactorise when an iteration leaves > this x the squared residual")
    ap.add_argument("--quick", action="store_true", help="smoke run: 10 x 10 vertices, 0.2 s")
    ap.add_argument("--no-peers", action="store_true", help="skip pyPBD and MuJoCo")
    ap.add_argument("--no-ode", action="store_true", help="skip the efabric ODE (BDF) run")
    ap.add_argument("--no-euler", action="store_true",
                    help="skip the backward Euler run (3 Newton iterations, residual merit) beside BDF2")
    ap.add_argument("--extra-dt", type=lambda t: [float(v) for v in t.split(",")], default=[],
                    help="more efabric runs at these steps, s (comma separated), against the same reference")
    ap.add_argument("--reference-dt", type=float, help="step of the reference run, s (default dt/10)")
    ap.add_argument("--reference-cpu", type=int,
                    help="run the dt/10 reference at the same time, pinned to this core")
    ap.add_argument("--no-reference", action="store_true", help="skip the dt/10 reference (no errors)")
    ap.add_argument("--json", action="store_true", help="print the table as JSON")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--iterations", type=int, default=10, help="pyPBD solver iterations per substep")
    ap.add_argument("--substeps", type=int, default=5, help="pyPBD substeps per 1/60 s frame")
    ap.add_argument("--mujoco-dt", type=float, default=1e-3, help="MuJoCo time step, s")
    args = ap.parse_args()
    if args.worker:
        worker(args)
        return
    sizes = [10] if args.quick else [int(s) for s in args.sizes.split(",")]
    seconds = 0.2 if args.quick else args.seconds
    rows = []
    ours = {"scheme": args.scheme, "max-newton": args.max_newton, "merit": args.merit,
            "refresh": args.refresh}
    converged = dict(ours, **{"max-newton": REFERENCE_NEWTON, "refresh": 0.25})
    before = {"scheme": "euler", "max-newton": 3, "merit": "residual", "refresh": 0.25}
    for n in sizes:
        # the reference is not timed against the others: with --reference-cpu it runs beside them
        ref_dt = args.dt / 10 if args.reference_dt is None else args.reference_dt
        pending = None if args.no_reference else start("implicit", n, ref_dt, seconds, args.reference_cpu,
                                                       **converged)
        runs = {}
        if pending is not None and args.reference_cpu is None:
            runs[REFERENCE] = finish(pending, seconds)
            pending = None
        runs["efabric implicit"] = spawn("implicit", n, args.dt, seconds, **ours)
        for extra in args.extra_dt:
            runs[f"efabric implicit, dt = {extra:.4g} s"] = spawn("implicit", n, extra, seconds, **ours)
        if args.scheme != "euler" and not args.no_euler:
            runs["efabric implicit, backward Euler"] = spawn("implicit", n, args.dt, seconds, **before)
        if n <= 25 and not args.no_ode:
            runs["efabric ODE (BDF)"] = spawn("ode", n, args.dt, seconds)
        if not args.no_peers:
            runs["pyPBD (XPBD)"] = spawn("pypbd", n, 1 / 60, seconds, iterations=args.iterations,
                                         substeps=args.substeps)
            runs["MuJoCo flex"] = spawn("mujoco", n, args.mujoco_dt, seconds)
        if pending is not None:
            runs[REFERENCE] = finish(pending, seconds)
        reference = runs.get(REFERENCE, {})
        ref, ref_path = reference.get("corner_height"), reference.get("corner_heights")
        wall = runs["efabric implicit"].get("wall")
        for name, row in runs.items():
            path = row.pop("corner_heights", None)
            if "corner_height" in row and ref is not None:
                row["corner_height_error"] = abs(row["corner_height"] - ref)
                stride = max(1, round((len(ref_path) - 1) / (len(path) - 1)))  # both span 0 .. 2 s
                sampled = np.asarray(ref_path[::stride])
                k = min(len(path), len(sampled))
                row["corner_rms_error"] = float(np.sqrt(np.mean((np.subtract(path[:k], sampled[:k])) ** 2)))
            if wall and "wall" in row and not name.startswith("efabric"):
                row["efabric_wall_over_this"] = wall / row["wall"]
                row["efabric_cpu_over_this"] = runs["efabric implicit"]["cpu"] / row["cpu"]
            rows.append({"simulator": name, "size": f"{n}x{n}", **row})
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    cols = ["simulator", "size", "vertices", "dt", "steps", "newton_iterations", "wall", "cpu",
            "sim_seconds_per_wall_second", "peak_memory_mb", "mean_edge_strain", "corner_height",
            "corner_height_error", "corner_rms_error", "efabric_wall_over_this", "efabric_cpu_over_this"]
    print(" | ".join(cols))
    for r in rows:
        if "error" in r:
            print(f"{r['simulator']} | {r['size']} | failed: {r['error']}")
            continue
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        print(" | ".join(cells))


if __name__ == "__main__":
    main()
