"""Fabric materials in SI units: membrane stiffness per unit width (N/m), bending rigidity (N*m)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from efabric.errors import MaterialError


@dataclass(frozen=True)
class PiecewiseLinearCurve:
    """A measured response y(x) through points (x_i, y_i), linear between and beyond them.

    For stress-strain curves x is strain and y stress in N/m; for moment-curvature x is
    curvature in 1/m and y moment per unit width in N. The curve passes through (0, 0).
    """

    x: tuple[float, ...]
    y: tuple[float, ...]

    def __post_init__(self) -> None:
        x = np.array(self.x, dtype=float)
        y = np.array(self.y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or len(x) < 2:
            raise MaterialError("a curve needs at least two (x, y) points of equal count")
        if np.any(np.diff(x) <= 0):
            raise MaterialError("curve x values must increase strictly")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise MaterialError("curve values must be finite")
        object.__setattr__(self, "x", tuple(float(v) for v in x))
        object.__setattr__(self, "y", tuple(float(v) for v in y))
        x.flags.writeable = y.flags.writeable = False
        object.__setattr__(self, "_arrays", (x, y))  # read-only, for the many small evaluations of rigs

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return self._arrays

    def value(self, x: np.ndarray) -> np.ndarray:
        """y at x, extrapolated linearly with the end segments' slopes."""
        xs, ys = self.arrays()
        x = np.asarray(x, dtype=float)
        y = np.interp(x, xs, ys)
        lo = x < xs[0]
        hi = x > xs[-1]
        y = np.where(lo, ys[0] + (x - xs[0]) * (ys[1] - ys[0]) / (xs[1] - xs[0]), y)
        return np.where(hi, ys[-1] + (x - xs[-1]) * (ys[-1] - ys[-2]) / (xs[-1] - xs[-2]), y)

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """x at which an increasing curve reaches y (y >= 0), continued with its last segment."""
        xs, ys = self.arrays()
        if np.any(np.diff(ys) <= 0):
            raise MaterialError("moment-curvature curves must increase")
        y = np.asarray(y, dtype=float)
        end = (xs[-1] - xs[-2]) / (ys[-1] - ys[-2])
        return np.where(y > ys[-1], xs[-1] + (y - ys[-1]) * end, np.interp(y, ys, xs))

    def slope(self, x: np.ndarray) -> np.ndarray:
        """dy/dx of the segment containing x (the right segment at a break point)."""
        xs, ys = self.arrays()
        slopes = np.diff(ys) / np.diff(xs)
        i = np.clip(np.searchsorted(xs, np.asarray(x, dtype=float), side="right") - 1,
                    0, len(slopes) - 1)
        return slopes[i]


# The twist rigidity a bias strip may need, at most, in units of B45: above it (a bias close to or
# above B1 + B2) a bending Poisson ratio carries the rest of the bias stiffness (docs/bending.md).
TWIST_CAP = 20.0


def _poisson_scale(b_sum: float, b_prod: float, target: float) -> float:
    """lambda >= 1 with lambda (B1 + B2) + 2 sqrt(B1 B2 lambda (lambda - 1)) = target (bisection)."""
    lo, hi = 1.0, target / b_sum
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid * b_sum + 2.0 * np.sqrt(b_prod * mid * (mid - 1.0)) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def bending_stiffness(b_warp: float, b_weft: float, b_bias: float) -> np.ndarray:
    """Plate stiffness D (3x3, N*m) on (k_11, k_22, k_12) whose held strips have B1, B2, B45.

    A held strip is bent about its transverse axis, its sections kept from twisting (the chucks of
    KES-FB2, the platform of ASTM D1388) but free to curve anticlastically; at 45 deg its rigidity
    is 1/B45 = 1/(D11 + D22 + 2 D12) + 1/D66. D12 = 0 while D66 = 1/(1/B45 - 1/(B1 + B2)) stays
    below TWIST_CAP B45; beyond, D66 = TWIST_CAP B45 and D11 = l B1, D22 = l B2,
    D12 = sqrt(B1 B2 l (l - 1)) (held warp and weft strips still B1, B2). Every positive triple fits.
    """
    b_sum = b_warp + b_weft
    if 1.0 / b_bias - 1.0 / b_sum > 1.0 / (TWIST_CAP * b_bias):
        scale, coupling, twist = 1.0, 0.0, 1.0 / (1.0 / b_bias - 1.0 / b_sum)
    else:
        twist = TWIST_CAP * b_bias
        scale = _poisson_scale(b_sum, b_warp * b_weft, 1.0 / (1.0 / b_bias - 1.0 / twist))
        coupling = float(np.sqrt(b_warp * b_weft * scale * (scale - 1.0)))
    return np.array([[scale * b_warp, coupling, 0.0], [coupling, scale * b_weft, 0.0], [0.0, 0.0, twist]])


def held_strip_rigidity(stiffness: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """B(theta), N*m, of a held strip (no twist, free anticlastic curvature) of plate stiffness D:
    D_nn - D_nt^2 / D_tt on the strip's bending (n) and transverse (t) curvatures."""
    c, s = np.cos(theta), np.sin(theta)
    along = np.stack([c * c, s * s, c * s], axis=-1)  # (k_11, k_22, k_12) of a unit k_nn
    across = np.stack([s * s, c * c, -c * s], axis=-1)  # ... of a unit k_tt
    d = np.asarray(stiffness, dtype=float)
    d_nn = np.einsum("...i,ij,...j->...", along, d, along)
    d_nt = np.einsum("...i,ij,...j->...", along, d, across)
    d_tt = np.einsum("...i,ij,...j->...", across, d, across)
    return d_nn - d_nt * d_nt / d_tt


def bending_rigidity_at(theta: np.ndarray, b_warp: float, b_weft: float, b_bias: float) -> np.ndarray:
    """Held-strip rigidity B(theta), N*m, theta from the warp: B1, B45, B2 at 0, 45, 90 deg and the
    plate's (`bending_stiffness`) between them (docs/bending.md, "The direction law")."""
    return held_strip_rigidity(bending_stiffness(b_warp, b_weft, b_bias), theta)


# Physical bounds of every scalar (docs/reliability.md, "Materials"): wide enough for every fabric
# from tulle to heavy canvas and for the dimensionless benchmarks (Eischen's strip: EA = 3.5e-3 N/m,
# EI = 3.5e-9 N*m), narrow enough that masses, stiffnesses and damping stay far from overflow.
BOUNDS = {
    "areal_density": (1e-3, 10.0),  # kg/m^2: 1 g/m^2 (below the lightest nonwovens, ~5 g/m^2) .. 10 kg/m^2
    "thickness": (1e-6, 0.1),  # m: 1 um .. 10 cm
    "stretch_warp": (1e-6, 1e9),  # N/m (E*h): knits ~10, wovens ~1e4, films ~1e6
    "stretch_weft": (1e-6, 1e9),
    "shear": (1e-9, 1e9),  # N/m (G*h)
    "poisson_warp_weft": (0.0, 10.0),  # nu12 (nu12*nu21 < 1 checked apart)
    "bending_warp": (1e-15, 1.0),  # N*m: KES-F B 0.005..1 gf cm^2/cm is 5e-7..1e-4 N*m
    "bending_weft": (1e-15, 1.0),
    "bending_bias": (1e-15, 1.0),
    "damping_mass": (0.0, 1e3),  # 1/s: 1e3 damps velocities out in 1 ms
    "damping_strain": (0.0, 1.0),  # s: stiffness-proportional; library fabrics use 1e-4
    "friction": (0.0, 2.0),  # Coulomb coefficient: fabrics 0.1..0.8, rubber up to ~2
    "shear_friction": (0.0, 1e6),  # N/m
    "shear_friction_growth": (0.0, 1e6),  # N/m per unit shear
}
BOUND_UNITS = {"areal_density": "kg/m^2", "thickness": "m", "stretch_warp": "N/m", "stretch_weft": "N/m",
               "shear": "N/m", "bending_warp": "N*m", "bending_weft": "N*m", "bending_bias": "N*m",
               "damping_mass": "1/s", "damping_strain": "s", "shear_friction": "N/m",
               "shear_friction_growth": "N/m"}
POSITIVE = ("areal_density", "thickness", "stretch_warp", "stretch_weft", "shear", "bending_warp",
            "bending_weft", "bending_bias")
NON_NEGATIVE = ("damping_mass", "damping_strain", "friction", "shear_friction", "shear_friction_growth")


@dataclass(frozen=True)
class Material:
    """An orthotropic fabric; axis 1 = warp (material-frame +u), axis 2 = weft.

    Membrane values are per unit width (E*h, N/m); nu_warp_weft is nu_12 with
    nu_21 = nu_12 * E2 / E1. Curves, where given, replace the linear law on their axis.
    """

    name: str
    areal_density: float  # kg/m^2
    thickness: float  # m
    stretch_warp: float  # E1*h, N/m
    stretch_weft: float  # E2*h, N/m
    shear: float  # G12*h, N/m
    poisson_warp_weft: float  # nu_12
    bending_warp: float  # B1, N*m
    bending_weft: float  # B2, N*m
    bending_bias: float  # B45, N*m
    damping_mass: float = 0.0  # w_d / m, 1/s (mass-proportional damping)
    damping_strain: float = 0.0  # s (stiffness-proportional strain-rate damping)
    friction: float = 0.3  # Coulomb coefficient against bodies
    shear_friction: float = 0.0  # slip force of the yarn-friction shear element at zero shear, N/m (0: none)
    shear_friction_growth: float = 0.0  # its growth with |engineering shear|, N/m per unit shear
    curve_warp: PiecewiseLinearCurve | None = None  # stress (N/m) vs strain
    curve_weft: PiecewiseLinearCurve | None = None
    curve_shear: PiecewiseLinearCurve | None = None  # shear force (N/m) vs engineering gamma
    moment_warp: PiecewiseLinearCurve | None = None  # moment (N) vs curvature (1/m)
    moment_weft: PiecewiseLinearCurve | None = None
    moment_bias: PiecewiseLinearCurve | None = None
    source: str = ""

    def __repr__(self) -> str:
        b = "/".join(f"{1e6 * v:.3g}" for v in (self.bending_warp, self.bending_weft, self.bending_bias))
        return (f"Material({self.name!r}, {1e3 * self.areal_density:.0f} g/m^2, stretch "
                f"{self.stretch_warp:.4g}/{self.stretch_weft:.4g} N/m, shear {self.shear:.4g} N/m, "
                f"bending {b} uN m)")

    def __post_init__(self) -> None:
        for key, (low, high) in BOUNDS.items():
            value = getattr(self, key)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise MaterialError(f"{key} must be a number, got {value!r}", item=self.name) from None
            if not np.isfinite(value):
                raise MaterialError(f"{key} must be a finite number, got {value!r}", item=self.name)
            if key in POSITIVE and not value > 0:
                raise MaterialError(f"{key} must be a positive number, got {value!r}", item=self.name)
            if key in NON_NEGATIVE and value < 0:
                raise MaterialError(f"{key} must not be negative (damping and friction), got {value!r}",
                                    item=self.name)
            if not low <= value <= high:
                unit = BOUND_UNITS.get(key, "")
                raise MaterialError(f"{key} = {value:g} {unit} is outside the physical bounds "
                                    f"{low:g}..{high:g} {unit} (docs/reliability.md)".replace("  ", " "),
                                    item=self.name)
        nu21 = self.poisson_warp_weft * self.stretch_weft / self.stretch_warp
        if not (0 <= self.poisson_warp_weft and self.poisson_warp_weft * nu21 < 1):
            raise MaterialError("Poisson ratios need 0 <= nu12 and nu12*nu21 < 1", item=self.name)

    @property
    def has_shear_friction(self) -> bool:
        """Whether the yarn-friction shear element (physics/forces/hysteresis.py) is present."""
        return self.shear_friction > 0 or self.shear_friction_growth > 0

    @property
    def poisson_weft_warp(self) -> float:
        """nu_21 = nu_12 * E2 / E1."""
        return self.poisson_warp_weft * self.stretch_weft / self.stretch_warp

    def plane_stress_matrix(self) -> np.ndarray:
        """Q (3x3, N/m) mapping (eps_11, eps_22, gamma_12) to (N_11, N_22, N_12)."""
        e1, e2, nu12 = self.stretch_warp, self.stretch_weft, self.poisson_warp_weft
        nu21 = self.poisson_weft_warp
        d = 1.0 - nu12 * nu21
        return np.array(
            [[e1 / d, nu12 * e2 / d, 0.0], [nu12 * e2 / d, e2 / d, 0.0], [0.0, 0.0, self.shear]]
        )

    def bending_rigidity(self, theta: np.ndarray) -> np.ndarray:
        """B(theta) in N*m for bending directions theta (rad) measured from the warp."""
        return bending_rigidity_at(theta, self.bending_warp, self.bending_weft, self.bending_bias)


CURVE_KEYS = {  # TOML table -> (x key, y key)
    "curve_warp": ("strain", "stress"),
    "curve_weft": ("strain", "stress"),
    "curve_shear": ("strain", "stress"),
    "moment_warp": ("curvature", "moment"),
    "moment_weft": ("curvature", "moment"),
    "moment_bias": ("curvature", "moment"),
}


def curve_from_table(table, key: str, path: str) -> PiecewiseLinearCurve:
    """A curve from its TOML table ({strain, stress} or {curvature, moment} arrays, SI), through (0, 0)."""
    xk, yk = CURVE_KEYS[key]
    if not isinstance(table, dict) or set(table) != {xk, yk}:
        raise MaterialError(f"must be a table with exactly the arrays {xk!r} and {yk!r}", path=path, item=key)
    arrays = []
    for k in (xk, yk):
        values = table[k]
        if not isinstance(values, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            raise MaterialError(f"{k} must be an array of numbers", path=path, item=key)
        arrays.append(tuple(float(v) for v in values))
    try:
        curve = PiecewiseLinearCurve(*arrays)
    except MaterialError as err:
        raise MaterialError(err.problem, path=path, item=key) from None
    if abs(float(curve.value(0.0))) > 1e-9 * max(abs(v) for v in curve.y):
        raise MaterialError("the curve must pass through (0, 0): an unloaded fabric carries no stress",
                            path=path, item=key)
    return curve
