"""Named converters between textile test units (KES-F, FAST, ASTM D1388, ARCSim) and SI.

Formulas and constants: physics-validation.md sections 2.1, 3 and 4.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.errors import MaterialError

STANDARD_GRAVITY = 9.80665  # m/s^2
GRAM_FORCE = STANDARD_GRAVITY * 1e-3  # N
FAST_SHEAR_CONSTANT = 123.0  # N/m * %, FAST's published G = 123/EB5
FAST_FORMABILITY_DIVISOR = 14.7  # FAST formability F = B (E20 - E5) / 14.7, mm^2


def gf_per_cm_to_n_per_m(t: float) -> float:
    """Line force: 1 gf/cm = 0.980665 N/m."""
    return t * GRAM_FORCE / 1e-2


def n_per_m_to_gf_per_cm(t: float) -> float:
    """Line force N/m to gf/cm."""
    return t * 1e-2 / GRAM_FORCE


def kes_bending_to_si(b_kes: float) -> float:
    """KES bending rigidity B, gf*cm^2/cm, to N*m (1 gf*cm^2/cm = 9.80665e-5 N*m)."""
    return b_kes * GRAM_FORCE * 1e-2


def si_bending_to_kes(b: float) -> float:
    """Bending rigidity N*m to KES gf*cm^2/cm."""
    return b / (GRAM_FORCE * 1e-2)


def kes_shear_to_si(g_kes: float) -> float:
    """KES shear stiffness G, gf/cm/deg, to G12*h in N/m per radian (about 56.19 x)."""
    return gf_per_cm_to_n_per_m(g_kes) * 180.0 / np.pi


def si_shear_to_kes(g: float) -> float:
    """Shear stiffness G12*h, N/m (per radian), to KES gf/cm/deg."""
    return n_per_m_to_gf_per_cm(g) * np.pi / 180.0


def kes_hysteresis_to_shear_friction(two_hg: float) -> float:
    """KES shear hysteresis 2HG (or 2HG5), gf/cm, to the friction element's slip force F = 2HG / 2, N/m."""
    return 0.5 * gf_per_cm_to_n_per_m(two_hg)


def kes_hysteresis_to_friction_law(two_hg: float, two_hg5: float) -> tuple[float, float]:
    """KES 2HG and 2HG5, gf/cm, to the slip force law F = F0 + F1 |gamma|: (F0 N/m, F1 N/m per unit shear).

    F passes through 2HG / 2 at tan 0.5 deg and 2HG5 / 2 at tan 5 deg; where 2HG5 < 2HG the force
    is taken constant (the mean), and where 2HG5 > 10 2HG (F0 would be negative) F0 = 0.
    """
    g1, g2 = np.tan(np.radians([0.5, 5.0]))
    f1, f2 = kes_hysteresis_to_shear_friction(two_hg), kes_hysteresis_to_shear_friction(two_hg5)
    if f2 <= f1:
        return 0.5 * (f1 + f2), 0.0
    growth = (f2 - f1) / (g2 - g1)
    if f1 - growth * g1 < 0:
        return 0.0, f2 / g2
    return f1 - growth * g1, growth


def shear_friction_to_kes_hysteresis(force: float) -> float:
    """Slip force F of the shear friction element, N/m, to the loop width 2HG = 2 F in gf/cm."""
    return n_per_m_to_gf_per_cm(2.0 * force)


def kes_moment_to_si(m_kes: float) -> float:
    """Moment per unit width (e.g. 2HB), gf*cm/cm, to N (1 gf*cm/cm = 9.80665e-3 N)."""
    return m_kes * GRAM_FORCE


def si_moment_to_kes(m: float) -> float:
    """Moment per unit width, N, to gf*cm/cm."""
    return m / GRAM_FORCE


def kes_energy_to_si(wt_kes: float) -> float:
    """Work per area (WT, WC), gf*cm/cm^2, to J/m^2 (1 gf*cm/cm^2 = 0.980665 J/m^2)."""
    return wt_kes * GRAM_FORCE * 1e-2 / 1e-4


def si_energy_to_kes(wt: float) -> float:
    """Work per area, J/m^2, to gf*cm/cm^2."""
    return wt * 1e-4 / (GRAM_FORCE * 1e-2)


def mg_per_cm2_to_kg_per_m2(w: float) -> float:
    """KES fabric weight W, mg/cm^2, to kg/m^2 (x 0.01)."""
    return w * 1e-6 / 1e-4


def kg_per_m2_to_mg_per_cm2(rho: float) -> float:
    """Areal density kg/m^2 to mg/cm^2."""
    return rho * 1e-4 / 1e-6


def g_per_m2_to_kg_per_m2(w: float) -> float:
    """Fabric weight g/m^2 (FAST, ASTM) to kg/m^2."""
    return w * 1e-3


def kg_per_m2_to_g_per_m2(rho: float) -> float:
    """Areal density kg/m^2 to g/m^2."""
    return rho * 1e3


def bending_length(bending: float, areal_density: float) -> float:
    """Bending length c = (B / (rho g))^(1/3), m, from B in N*m and rho in kg/m^2."""
    return float(np.cbrt(bending / (areal_density * STANDARD_GRAVITY)))


def flexural_rigidity(c: float, areal_density: float) -> float:
    """ASTM D1388 flexural rigidity B = w c^3, N*m, with w = rho g (N/m^2) and c in m."""
    return areal_density * STANDARD_GRAVITY * c**3


def fast_bending_rigidity(weight_g_m2: float, c_mm: float) -> float:
    """FAST-2 B = 9.81e-6 W c^3 uN*m (W g/m^2, c mm), returned in N*m."""
    return flexural_rigidity(c_mm * 1e-3, g_per_m2_to_kg_per_m2(weight_g_m2))


def fast_shear_rigidity(eb5_percent: float) -> float:
    """FAST-3 shear rigidity G = 123 / EB5 N/m (EB5: bias extension at 5 gf/cm, %)."""
    if eb5_percent <= 0:
        raise MaterialError(f"EB5 must be positive, got {eb5_percent!r}")
    return FAST_SHEAR_CONSTANT / eb5_percent


def fast_eb5_from_shear(shear: float) -> float:
    """Inverse of fast_shear_rigidity: the bias extension EB5 (%) of a fabric with G12*h in N/m."""
    return FAST_SHEAR_CONSTANT / shear


def fast_formability(bending: float, e20_percent: float, e5_percent: float) -> float:
    """FAST formability F = B (E20 - E5) / 14.7 in mm^2, B in N*m (used as uN*m), E in %."""
    return bending * 1e6 * (e20_percent - e5_percent) / FAST_FORMABILITY_DIVISOR


@dataclass(frozen=True)
class OrthotropicConstants:
    """Small-strain engineering constants per unit width (N/m) of an orthotropic membrane."""

    stretch_warp: float
    stretch_weft: float
    poisson_warp_weft: float
    shear: float


def orthotropic_from_stiffness(q11: float, q12: float, q22: float, q66: float) -> OrthotropicConstants:
    """E1h, E2h, nu12, G12h from the plane-stress stiffness Q (section 2.1: Q = S^-1)."""
    e1 = q11 - q12 * q12 / q22
    e2 = q22 - q12 * q12 / q11
    return OrthotropicConstants(e1, e2, q12 / q22, q66)


ARCSIM_BENDING_FACTOR = 0.25  # B ~ ke/4 for ARCSim's edge energy (section 4.1 measured 0.246)


def arcsim_stretching_to_engineering(c: tuple[float, float, float, float]) -> OrthotropicConstants:
    """ARCSim row (c11, c12, c22, c33) -> constants: Q11 = 2c11, Q12 = 2c12, Q22 = 2c22, G12h = c33.

    Negative entries are clamped to zero as ARCSim does (Wang et al. 2011 materials).
    """
    c11, c12, c22, c33 = (max(float(v), 0.0) for v in c)
    if c11 <= 0 or c22 <= 0 or c33 <= 0:
        raise MaterialError(f"ARCSim stretching row {tuple(c)} has no positive stiffness")
    return orthotropic_from_stiffness(2 * c11, 2 * c12, 2 * c22, c33)


def arcsim_bending_to_si(ke: float) -> float:
    """ARCSim edge bending coefficient ke to a physical rigidity B = 0.246 ke, N*m."""
    return ARCSIM_BENDING_FACTOR * ke


def off_axis_stretch(theta: float, c: OrthotropicConstants) -> float:
    """Young's modulus E(theta)*h, N/m, of a strip cut at theta from the warp (section 2.1)."""
    cs, sn = np.cos(theta) ** 2, np.sin(theta) ** 2
    inv = (cs * cs / c.stretch_warp
           + (1.0 / c.shear - 2.0 * c.poisson_warp_weft / c.stretch_warp) * sn * cs
           + sn * sn / c.stretch_weft)
    return float(1.0 / inv)
