"""Calibration: material parameters that make the virtual rigs reproduce measured KES/FAST values
and measured curves (lab/measured_curves.py).

Each measured quantity is reproduced by one rig and steered mainly by one parameter (FAST c ->
bending rigidity in that direction, EB5 and KES G -> shear, E100 and EMT -> stretch, KES B ->
bending). The fit solves each quantity for its parameter with scipy.optimize.root_scalar
(secant on the logarithm), in the order stretch, shear, bending, repeating the sweep until every
residual is below `rtol` (the couplings, e.g. EB5 on E1/E2, are weak). KES 2HG steers the
shear friction element's slip force and 2HG5 its growth with shear (one of them alone: the force).

A measured curve steers either its axis's piecewise-linear curve (tensile warp/weft ->
curve_warp/curve_weft, KES-FB1 shear -> curve_shear, KES-FB2 -> moment_*), with nodes at the
measured abscissae (at most `nodes` of them) and the node values corrected by the rig's misfit
until it is below `rtol` (a Newton iteration whose Jacobian is taken as the identity: the rig
reproduces a curve nearly point for point), or its linear constant (stretch_*, shear,
bending_*; a bias tensile curve always steers shear) by scipy.optimize.least_squares on its
logarithm. The residual reported is the RMS of the simulated minus the measured curve over the
measured points, in the file's unit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, root_scalar

from efabric.errors import ConfigError, SolverDivergence
from efabric.lab import conversions as cv
from efabric.lab.bending_length import bending_length_test
from efabric.lab.fast import extension
from efabric.lab.library import KES_FORCE_MAX
from efabric.lab.measured_curves import MeasuredCurve
from efabric.lab.pure_bending import pure_bending_test
from efabric.lab.shear import TENSION, shear_forces, shear_test
from efabric.lab.tensile import TensileRig
from efabric.physics.material import Material, PiecewiseLinearCurve

DIRECTION_DEG = {"warp": 0.0, "weft": 90.0, "bias": 45.0}


@dataclass(frozen=True)
class Target:
    """One measured quantity: its name, value, unit, the parameter it steers, and its rig."""

    name: str
    value: float
    unit: str
    parameter: str
    simulate: Callable[[Material], float]
    initial: float = 0.0  # starting value where the start material's parameter is zero


def _bending_length_mm(direction: str) -> Callable[[Material], float]:
    return lambda m: 1e3 * bending_length_test(m, DIRECTION_DEG[direction], tol_deg=1e-4).bending_length_m


def _extension_percent(direction: str, load_gf_cm: float) -> Callable[[Material], float]:
    t = np.array([cv.gf_per_cm_to_n_per_m(load_gf_cm)])
    return lambda m: 100.0 * float(extension(m, DIRECTION_DEG[direction], t)[0])


def _kes_bending(direction: str) -> Callable[[Material], float]:
    curv = [50.0, 100.0, 150.0]
    return lambda m: cv.si_bending_to_kes(
        pure_bending_test(m, DIRECTION_DEG[direction], curvatures=curv).bending_rigidity_N_m)


def _hysteresis_targets(kes: dict[str, float]) -> list[Target]:
    """2HG steers the slip force F0 and 2HG5 its growth F1; one width alone steers a constant F0."""
    widths = {k: kes[k] for k in ("2HG", "2HG5") if k in kes}
    if len(widths) == 2:
        start = dict(zip(("shear_friction", "shear_friction_growth"),
                         cv.kes_hysteresis_to_friction_law(widths["2HG"], widths["2HG5"]), strict=True))
        # the growth's secant needs a positive start even where the law is flat
        start["shear_friction_growth"] = max(start["shear_friction_growth"], 0.1 * start["shear_friction"])
        params = {"2HG": "shear_friction", "2HG5": "shear_friction_growth"}
    else:
        key = next(iter(widths), None)
        if key is None:
            return []
        start = {"shear_friction": cv.kes_hysteresis_to_shear_friction(widths[key])}
        params = {key: "shear_friction"}
    fields = {"2HG": "two_hg_gf_cm", "2HG5": "two_hg5_gf_cm"}
    return [Target(f"kes.{k}", widths[k], "gf/cm", p,
                   lambda m, f=fields[k]: getattr(shear_test(m, steps=10), f), start[p])
            for k, p in params.items()]


def targets_from_measured(measured: dict[str, dict[str, float]]) -> list[Target]:
    """Fit targets from [measured.fast] (c_* mm, EB5 and E100_* %) and [measured.kes] (B_*, G, EMT_*)."""
    out: list[Target] = []
    fast = measured.get("fast", {})
    kes = measured.get("kes", {})
    for d in ("warp", "weft"):
        if f"E100_{d}" in fast:
            out.append(Target(f"fast.E100_{d}", fast[f"E100_{d}"], "%", f"stretch_{d}",
                              _extension_percent(d, 100.0)))
        if f"EMT_{d}" in kes:
            out.append(Target(f"kes.EMT_{d}", kes[f"EMT_{d}"], "%", f"stretch_{d}",
                              _extension_percent(d, cv.n_per_m_to_gf_per_cm(KES_FORCE_MAX))))
    if "EB5" in fast:
        out.append(Target("fast.EB5", fast["EB5"], "%", "shear", _extension_percent("bias", 5.0)))
    if "G" in kes:
        out.append(Target("kes.G", kes["G"], "gf/cm/deg", "shear",
                          lambda m: shear_test(m, steps=10).G_kes_gf_cm_deg))
    out += _hysteresis_targets(kes)
    for d in ("warp", "weft", "bias"):
        if f"c_{d}" in fast:
            out.append(Target(f"fast.c_{d}", fast[f"c_{d}"], "mm", f"bending_{d}", _bending_length_mm(d)))
        if f"B_{d}" in kes:
            out.append(Target(f"kes.B_{d}", kes[f"B_{d}"], "gf*cm^2/cm", f"bending_{d}", _kes_bending(d)))
    params = [t.parameter for t in out]
    dup = {p for p in params if params.count(p) > 1}
    if dup:
        raise ConfigError(f"two measurements steer the same parameter: {', '.join(sorted(dup))}; keep one")
    if not out:
        raise ConfigError("no fittable measurement (fast: c_*, EB5, E100_*; kes: B_*, G, EMT_*, 2HG)")
    return out


@dataclass
class FitResult:
    """Fitted material, per-quantity residuals (relative) and the number of rig runs."""

    material: Material
    rows: list[dict]
    rig_runs: int

    def figures(self) -> dict:
        params = {r["parameter"]: getattr(self.material, r["parameter"]) for r in self.rows}
        return {"parameters": params, "quantities": self.rows, "rig_runs": self.rig_runs}


def fit_material(start: Material, targets: list[Target], *, rtol: float = 1e-3, sweeps: int = 3) -> FitResult:
    """Adjust start's parameters until each target is reproduced within rtol (relative)."""
    material = start
    runs = 0

    def with_param(m: Material, name: str, value: float) -> Material:
        return dataclasses.replace(m, **{name: value})

    def misfit(m: Material, t: Target) -> float:
        nonlocal runs
        runs += 1
        return float(np.log(t.simulate(m) / t.value))

    for t in targets:
        if getattr(material, t.parameter) <= 0:
            material = with_param(material, t.parameter, t.initial)
    for _ in range(sweeps):
        for t in targets:
            p0 = getattr(material, t.parameter)
            f0 = misfit(material, t)
            if abs(f0) < 0.25 * rtol:
                continue
            base = material
            def f(q, t=t, base=base):
                return misfit(with_param(base, t.parameter, float(np.exp(q))), t)

            sol = root_scalar(f, x0=np.log(p0), x1=np.log(p0) - np.sign(f0) * 0.2, method="secant",
                              xtol=0.1 * rtol, maxiter=20)
            material = with_param(material, t.parameter, float(np.exp(sol.root)))
        residuals = [misfit(material, t) for t in targets]
        if max(abs(r) for r in residuals) < rtol:
            break
    rows = [{"quantity": t.name, "measured": t.value, "simulated": float(t.value * np.exp(r)), "unit": t.unit,
             "relative_residual": float(np.expm1(r)), "parameter": t.parameter}
            for t, r in zip(targets, residuals, strict=True)]
    return FitResult(material, rows, runs)


CURVE_FIELD = {"tensile-warp": "curve_warp", "tensile-weft": "curve_weft", "shear": "curve_shear",
               "bending-warp": "moment_warp", "bending-weft": "moment_weft", "bending-bias": "moment_bias"}
LINEAR_FIELD = {"tensile-warp": "stretch_warp", "tensile-weft": "stretch_weft", "tensile-bias": "shear",
                "shear": "shear", "bending-warp": "bending_warp", "bending-weft": "bending_weft",
                "bending-bias": "bending_bias"}
FIT_ORDER = ("tensile-warp", "tensile-weft", "shear", "tensile-bias", "bending-warp", "bending-weft",
             "bending-bias")
MAX_RESIDUAL_POINTS = 40


def simulate_curve(material: Material, kind: str, x: np.ndarray) -> np.ndarray:
    """The rig's response (N/m or N) at increasing x: strain (tensile, KES strip), shear angle in deg
    (KES-FB1) or curvature in 1/m (KES-FB2)."""
    test, _, direction = kind.partition("-")
    if test == "tensile":
        rig = TensileRig(material, DIRECTION_DEG[direction])
        return np.array([rig.stress_at(float(e)) if e > 0 else 0.0 for e in x])
    if test == "shear":
        return shear_forces(material, x)
    return pure_bending_test(material, DIRECTION_DEG[direction], curvatures=x).moment


def _material_x(kind: str, x: np.ndarray) -> np.ndarray:
    """Abscissae of the material's curve at the rig's x: gamma = tan(phi) for shear, else x."""
    return np.tan(np.radians(x)) if kind == "shear" else x


def _with_curve(material: Material, kind: str, xm: np.ndarray, ym: np.ndarray) -> Material:
    """Material with the axis curve through (0, 0) and the nodes, linear constant = first slope."""
    curve = PiecewiseLinearCurve((0.0, *xm), (0.0, *ym))
    slope = float(ym[0] / xm[0])
    return dataclasses.replace(material, **{CURVE_FIELD[kind]: curve, LINEAR_FIELD[kind]: slope})


def _nodes(curve: MeasuredCurve, count: int) -> np.ndarray:
    x = curve.x[curve.x > 0]
    return x if len(x) <= count else np.linspace(0.0, float(x[-1]), count + 1)[1:]


@dataclass
class CurveFitResult:
    """Material after fitting measured curves, a row per curve, and the number of rig runs."""

    material: Material
    rows: list[dict]
    rig_runs: int


def fit_curves(start: Material, curves: list[MeasuredCurve], *, mode: str = "curve", nodes: int = 10,
               rtol: float = 1e-4, max_iter: int = 12) -> CurveFitResult:
    """Fit each curve's parameters (mode "curve": its axis curve; "linear": its constant), in FIT_ORDER,
    sweeping twice when several curves are given (they couple weakly)."""
    if mode not in ("curve", "linear"):
        raise ConfigError(f"mode must be 'curve' or 'linear', got {mode!r}", item="--mode")
    kinds = [c.kind for c in curves]
    dup = {k for k in kinds if kinds.count(k) > 1}
    if dup:
        raise ConfigError(f"two curves for the same test: {', '.join(sorted(dup))}; keep one")
    ordered = sorted(curves, key=lambda c: FIT_ORDER.index(c.kind))
    material, runs = start, 0
    for _ in range(2 if len(curves) > 1 else 1):
        for c in ordered:
            xs = _nodes(c, nodes)
            target = np.interp(xs, c.x, c.y)
            if mode == "curve" and c.kind in CURVE_FIELD:
                material, n = _fit_axis_curve(material, c.kind, xs, target, rtol, max_iter)
            else:
                material, n = _fit_constant(material, c.kind, xs, target, rtol)
            runs += n
    rows = []
    for c in curves:
        pick = np.unique(np.linspace(0, len(c.x) - 1, min(len(c.x), MAX_RESIDUAL_POINTS)).round().astype(int))
        sim = simulate_curve(material, c.kind, c.x[pick])
        runs += 1
        rms = float(np.sqrt(np.mean((sim - c.y[pick]) ** 2)))
        param = CURVE_FIELD[c.kind] if mode == "curve" and c.kind in CURVE_FIELD else LINEAR_FIELD[c.kind]
        rows.append({"curve": c.path, "test": c.kind, "parameter": param, "points": int(len(pick)),
                     "rms_residual": rms / c.y_factor, "unit": c.y_unit, "rms_residual_si": rms,
                     "relative_rms": rms / float(np.max(np.abs(c.y)))})
    return CurveFitResult(material, rows, runs)


def _fit_axis_curve(material: Material, kind: str, xs: np.ndarray, target: np.ndarray, rtol: float,
                    max_iter: int) -> tuple[Material, int]:
    """Node values corrected by misfit / slope until the misfit is below rtol of the curve's peak.

    Each node's slope d(simulated)/d(node value) is taken as 1, then updated by secants (the
    rigidly clamped KES strip, for one, answers 1 / (1 - nu12 nu21) times the curve).
    """
    xm = _material_x(kind, xs)
    y = target - TENSION * xm if kind == "shear" else target.copy()  # F = (tau + T) tan(phi)
    scale = float(np.max(np.abs(target)))
    slope = np.ones_like(y)
    prev = None
    for it in range(1, max_iter + 1):
        material = _with_curve(material, kind, xm, y)
        sim = simulate_curve(material, kind, xs)
        err = target - sim
        if np.max(np.abs(err)) <= rtol * scale:
            return material, it
        if prev is not None:
            dy = y - prev[0]
            moved = np.abs(dy) > 1e-12 * scale
            slope[moved] = np.clip((sim - prev[1])[moved] / dy[moved], 0.2, 5.0)
        prev = (y, sim)
        y = y + err / slope
    raise SolverDivergence(f"fit of the {kind} curve: misfit {np.max(np.abs(err)) / scale:.2g} of the peak "
                           f"after {max_iter} iterations")


def _fit_constant(material: Material, kind: str, xs: np.ndarray, target: np.ndarray, rtol: float
                  ) -> tuple[Material, int]:
    """Least squares on log(parameter) of the rig's curve against the measured one."""
    field = LINEAR_FIELD[kind]
    scale = float(np.max(np.abs(target)))
    runs = 0

    def residual(q: np.ndarray) -> np.ndarray:
        nonlocal runs
        runs += 1
        trial = dataclasses.replace(material, **{field: float(np.exp(q[0]))})
        return (simulate_curve(trial, kind, xs) - target) / scale

    sol = least_squares(residual, [np.log(getattr(material, field))], diff_step=1e-4, xtol=rtol, ftol=1e-12)
    return dataclasses.replace(material, **{field: float(np.exp(sol.x[0]))}), runs
