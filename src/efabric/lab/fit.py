"""Calibration: material parameters that make the virtual rigs reproduce measured KES/FAST values.

Each measured quantity is reproduced by one rig and steered mainly by one parameter (FAST c ->
bending rigidity in that direction, EB5 and KES G -> shear, E100 and EMT -> stretch, KES B ->
bending). The fit solves each quantity for its parameter with scipy.optimize.root_scalar
(secant on the logarithm), in the order stretch, shear, bending, repeating the sweep until every
residual is below `rtol` (the couplings, e.g. EB5 on E1/E2, are weak).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root_scalar

from efabric.errors import ConfigError
from efabric.lab import conversions as cv
from efabric.lab.bending_length import bending_length_test
from efabric.lab.fast import extension
from efabric.lab.library import KES_FORCE_MAX
from efabric.lab.pure_bending import pure_bending_test
from efabric.lab.shear import shear_test
from efabric.physics.material import Material

DIRECTION_DEG = {"warp": 0.0, "weft": 90.0, "bias": 45.0}


@dataclass(frozen=True)
class Target:
    """One measured quantity: its name, value, unit, the parameter it steers, and its rig."""

    name: str
    value: float
    unit: str
    parameter: str
    simulate: Callable[[Material], float]


def _bending_length_mm(direction: str) -> Callable[[Material], float]:
    return lambda m: 1e3 * bending_length_test(m, DIRECTION_DEG[direction], tol_deg=1e-4).bending_length_m


def _extension_percent(direction: str, load_gf_cm: float) -> Callable[[Material], float]:
    t = np.array([cv.gf_per_cm_to_n_per_m(load_gf_cm)])
    return lambda m: 100.0 * float(extension(m, DIRECTION_DEG[direction], t)[0])


def _kes_bending(direction: str) -> Callable[[Material], float]:
    curv = [50.0, 100.0, 150.0]
    return lambda m: cv.si_bending_to_kes(
        pure_bending_test(m, DIRECTION_DEG[direction], curvatures=curv).bending_rigidity_N_m)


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
        raise ConfigError("no fittable measurement (fast: c_*, EB5, E100_*; kes: B_*, G, EMT_*)")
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
