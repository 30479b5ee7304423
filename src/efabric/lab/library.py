"""The fabric library ("fabric fingerprints"): named fabrics, their measured data and its source.

Each entry is a TOML file in efabric/data/fabrics: [values] in SI (Material field names),
optional [curves.<Material curve field>] tables as in the Material TOML (e.g. written by
`efabric lab fit`), and [measured.<system>] tables in the units of the test system that
produced them (kes, fast, feng, arcsim). Missing SI values are converted from the measured
tables, then taken from DEFAULTS; `Fabric.assumed` lists the ones that were not measured.
"""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import dataclass, field, fields
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from efabric.errors import MaterialError
from efabric.lab import conversions as cv
from efabric.physics.material import CURVE_KEYS, Material, PiecewiseLinearCurve, curve_from_table

# Values used where a source does not measure a quantity (typical woven apparel fabric).
DEFAULTS: dict[str, float] = {
    "thickness": 0.5e-3,  # m
    "stretch_warp": 1000.0,  # N/m
    "stretch_weft": 1000.0,  # N/m
    "shear": 30.0,  # N/m, lower end of FAST's workable 30-80 N/m band
    "poisson_warp_weft": 0.2,
}
MATERIAL_KEYS = (
    "areal_density", "thickness", "stretch_warp", "stretch_weft", "shear", "poisson_warp_weft",
    "bending_warp", "bending_weft", "bending_bias",
)
OPTIONAL_KEYS = ("shear_friction", "shear_friction_growth")  # Material fields taken only where measured
DIRECTIONS = ("warp", "weft", "bias")
KES_FORCE_MAX = cv.gf_per_cm_to_n_per_m(500.0)  # KES-FB1 maximum load F_m, N/m
KES_SHEAR_TENSION = cv.gf_per_cm_to_n_per_m(10.0)  # KES-FB1 shear clamp tension, N/m
FAST_FORCE_E100 = cv.gf_per_cm_to_n_per_m(100.0)  # FAST-3 E100 load, N/m


@dataclass(frozen=True)
class Fabric:
    """One library entry: SI values (with bending_k2_* Feng coefficients, N*m^2, where measured)."""

    name: str
    category: str
    description: str
    source: str
    provenance: str
    values: dict[str, float]
    measured: dict[str, dict[str, float]] = field(default_factory=dict)
    assumed: tuple[str, ...] = ()
    curves: dict[str, PiecewiseLinearCurve] = field(default_factory=dict)

    def __repr__(self) -> str:
        return f"Fabric({self.name!r}, {self.category or 'uncategorised'}: {self.description})"

    def bending_length(self, direction: str = "warp") -> float:
        """c = (B / (rho g))^(1/3), m."""
        return cv.bending_length(self.values[f"bending_{direction}"], self.values["areal_density"])

    def material(self, nonlinear: bool = False, **overrides: float) -> Material:
        """The simulation Material with the fabric's curves; nonlinear attaches Feng's M = k1 k + k2 k^2
        as moment curves where no moment curve is given."""
        v = {**self.values, **overrides}
        curves = dict(self.curves)
        if nonlinear:
            for d in DIRECTIONS:
                k2 = v.get(f"bending_k2_{d}")
                if k2 is not None and f"moment_{d}" not in curves:
                    curves[f"moment_{d}"] = quadratic_moment_curve(v[f"bending_{d}"], k2)
        return Material(name=self.name, source=self.source,
                        **{k: float(v[k]) for k in SCALAR_FIELDS if k in v}, **curves)


def quadratic_moment_curve(k1: float, k2: float, kappa_max: float = 250.0, n: int = 11
                           ) -> PiecewiseLinearCurve:
    """M(k) = k1 k + k2 k^2 (Feng et al. 2022) sampled on 0..kappa_max 1/m, kept monotone.

    Softening laws (k2 < 0) are cut at 80 % of the peak curvature -k1 / (2 k2) so that the
    tangent stays positive; the last segment's slope is then continued.
    """
    top = kappa_max if k2 >= 0 else min(kappa_max, -0.4 * k1 / k2)
    kappa = np.linspace(0.0, top, n)
    return PiecewiseLinearCurve(tuple(kappa), tuple(k1 * kappa + k2 * kappa**2))


def _from_kes(kes: dict[str, float]) -> dict[str, float]:
    """SI values from KES-F results: W mg/cm^2, B gf*cm^2/cm, G gf/cm/deg, EMT %, T mm, 2HG(5) gf/cm."""
    out: dict[str, float] = {}
    if "W" in kes:
        out["areal_density"] = cv.mg_per_cm2_to_kg_per_m2(kes["W"])
    if "T" in kes:
        out["thickness"] = kes["T"] * 1e-3
    if "G" in kes:
        # The instrument's force includes the clamp tension's share, F = (G12 h + T) tan(phi)
        # (lab/shear.py), so the membrane modulus is the converted slope minus T.
        out["shear"] = cv.kes_shear_to_si(kes["G"]) - KES_SHEAR_TENSION
    # Both widths give the slip force and its growth (physics/forces/hysteresis.py); one alone, a constant.
    if "2HG" in kes and "2HG5" in kes:
        out["shear_friction"], out["shear_friction_growth"] = cv.kes_hysteresis_to_friction_law(
            kes["2HG"], kes["2HG5"])
    elif "2HG" in kes or "2HG5" in kes:
        out["shear_friction"] = cv.kes_hysteresis_to_shear_friction(kes.get("2HG", kes.get("2HG5")))
    for d in ("warp", "weft"):
        if f"B_{d}" in kes:
            out[f"bending_{d}"] = cv.kes_bending_to_si(kes[f"B_{d}"])
        if f"EMT_{d}" in kes:
            out[f"stretch_{d}"] = KES_FORCE_MAX / (kes[f"EMT_{d}"] / 100.0)  # secant at F_m
    return out


def _from_fast(fast: dict[str, float]) -> dict[str, float]:
    """SI values from FAST results: W g/m^2, c mm, EB5 and E100 %, T2 mm."""
    out: dict[str, float] = {}
    if "W" in fast:
        out["areal_density"] = cv.g_per_m2_to_kg_per_m2(fast["W"])
    if "T2" in fast:
        out["thickness"] = fast["T2"] * 1e-3
    if "EB5" in fast:
        out["shear"] = cv.fast_shear_rigidity(fast["EB5"])
    for d in DIRECTIONS:
        if f"c_{d}" in fast and "W" in fast:
            out[f"bending_{d}"] = cv.fast_bending_rigidity(fast["W"], fast[f"c_{d}"])
        if f"E100_{d}" in fast:
            out[f"stretch_{d}"] = FAST_FORCE_E100 / (fast[f"E100_{d}"] / 100.0)
    return out


def _from_feng(feng: dict[str, float]) -> dict[str, float]:
    """SI values from a Feng et al. 2022 dataset.csv row (k1 x 1e9 N*m, k2 x 1e12 N*m^2)."""
    out = {"areal_density": feng["density"]}
    for d, col in zip(DIRECTIONS, ("warp", "weft", "diag"), strict=True):
        out[f"bending_{d}"] = feng[f"linear_{col}"] * 1e-9
        out[f"bending_k2_{d}"] = feng[f"nonlinear_{col}"] * 1e-12
    return out


CONVERTERS = {"kes": _from_kes, "fast": _from_fast, "feng": _from_feng}


def measured_values(measured: dict[str, dict[str, float]]) -> dict[str, float]:
    """SI values converted from the measured tables (kes, fast, feng; later tables win)."""
    values: dict[str, float] = {}
    for system, table in measured.items():
        if system in CONVERTERS:
            values.update(CONVERTERS[system](table))
    return values


SCALAR_FIELDS = tuple(f.name for f in fields(Material) if f.name not in CURVE_KEYS and f.name not in ("name",
                                                                                                     "source"))
K2_KEYS = tuple(f"bending_k2_{d}" for d in DIRECTIONS)  # Feng's quadratic bending coefficients, N*m^2
TEXT_KEYS = ("name", "category", "description", "source", "provenance")


def _numbers(table, path: str, section: str) -> dict[str, float]:
    """A table of SI numbers keyed by Material field names (or the Feng k2 coefficients)."""
    if not isinstance(table, dict):
        raise MaterialError("must be a table of numbers", path=path, item=section)
    out = {}
    for key, value in table.items():
        where = f"{section}.{key}" if section else key
        if key not in SCALAR_FIELDS and key not in K2_KEYS:
            raise MaterialError(f"unknown field; known: {', '.join(SCALAR_FIELDS)}", path=path, item=where)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MaterialError(f"must be a number, got {value!r}", path=path, item=where)
        out[key] = float(value)
    return out


def fabric_from_dict(data: dict, path: Path | str = "<fabric>") -> Fabric:
    """A Fabric from a parsed fabric TOML (docs/formats.md "Fabric TOML"); SI values may also stand at
    the top level and curves beside them (the flat form). Raises MaterialError naming the item."""
    path = str(path)
    flat = {k: v for k, v in data.items() if k not in TEXT_KEYS and k not in ("values", "curves", "measured")}
    for key in TEXT_KEYS:
        if key in data and not isinstance(data[key], str):
            raise MaterialError("must be a string", path=path, item=key)
    name = data.get("name") or Path(path).stem
    tables = data.get("measured", {})
    if not isinstance(tables, dict) or not all(isinstance(t, dict) for t in tables.values()):
        raise MaterialError("[measured] must hold one table per test system", path=path, item="measured")
    measured = {k: _measured_table(t, path, f"measured.{k}") for k, t in tables.items()}
    values = measured_values(measured)
    values.update(_numbers(data.get("values", {}), path, "values"))
    curve_tables_in = dict(data.get("curves", {})) if isinstance(data.get("curves", {}), dict) else None
    if curve_tables_in is None:
        raise MaterialError("[curves] must be a table of curve tables", path=path, item="curves")
    curve_tables_in.update({k: flat.pop(k) for k in list(flat) if k in CURVE_KEYS})
    values.update(_numbers(flat, path, ""))
    assumed = tuple(k for k in DEFAULTS if k not in values)
    values = {**{k: DEFAULTS[k] for k in assumed}, **values}
    if "bending_bias" not in values and {"bending_warp", "bending_weft"} <= values.keys():
        values["bending_bias"] = float(np.sqrt(values["bending_warp"] * values["bending_weft"]))
        assumed += ("bending_bias",)
    for key in ("areal_density", "bending_warp", "bending_weft"):
        if key not in values:
            raise MaterialError(f"no measured or given value for {key}", path=path, item=name)
    for key in curve_tables_in:
        if key not in CURVE_KEYS:
            raise MaterialError(f"unknown curve; known: {', '.join(CURVE_KEYS)}", path=path,
                                item=f"curves.{key}")
    curves = {k: curve_from_table(t, k, path) for k, t in curve_tables_in.items()}
    fabric = Fabric(name=name, category=data.get("category", ""), description=data.get("description", ""),
                    source=data.get("source", ""), provenance=data.get("provenance", ""),
                    values=values, measured=measured, assumed=assumed, curves=curves)
    try:
        fabric.material()
    except MaterialError as err:
        word = err.problem.split(" ", 1)[0]
        raise MaterialError(err.problem, path=path, item=word if word in SCALAR_FIELDS else name) from None
    return fabric


def _measured_table(table: dict, path: str, section: str) -> dict[str, float]:
    """A measured table: numbers in the units of its test system (keys are the system's own)."""
    out = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MaterialError(f"must be a number, got {value!r}", path=path, item=f"{section}.{key}")
        out[key] = float(value)
    return out


def load_fabric(path: Path | str) -> Fabric:
    """Read one fabric TOML file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MaterialError(f"cannot read fabric file: {exc}", path=str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise MaterialError(f"not valid TOML: {exc}", path=str(p)) from None
    return fabric_from_dict(data, p)


def curve_tables(material: Material) -> dict[str, dict[str, list[float]]]:
    """The material's curves as [curves] TOML tables (the inverse of fabric_from_dict's parsing)."""
    out = {}
    for key, (xk, yk) in CURVE_KEYS.items():
        curve = getattr(material, key)
        if curve is not None:
            out[key] = {xk: list(curve.x), yk: list(curve.y)}
    return out


def library_files() -> list[Path]:
    """The packaged fabric TOML files, sorted by name."""
    root = resources.files("efabric") / "data" / "fabrics"
    return sorted(Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml"))


@lru_cache(maxsize=1)
def _library() -> tuple[Fabric, ...]:
    return tuple(load_fabric(p) for p in library_files())


def library() -> dict[str, Fabric]:
    """All packaged fabrics by name (read once per process)."""
    return {f.name: f for f in _library()}


def material_file(spec: str | Path, base: str | Path | None = None) -> Path | None:
    """The file a material spec names (from `base` when relative), or None for a library name: a
    spec is a file when it ends in .toml, holds a "/" or names an existing path."""
    text = str(spec)
    path = Path(text)
    if base is not None and not path.is_absolute():
        path = Path(base) / path
    return path if path.suffix == ".toml" or "/" in text or path.exists() else None


def resolve_fabric(spec: str | Path, base: str | Path | None = None) -> Fabric:
    """A fabric by library name (`efabric lab library`), or from a fabric or material TOML file; a
    relative path is taken from `base` (the folder of the scene or project naming it) when given."""
    path = material_file(spec, base)
    if path is not None:
        if not path.is_file():
            raise MaterialError("no such material file", path=str(path))
        return load_fabric(path)
    text = str(spec)
    lib = library()
    if text in lib:
        return lib[text]
    close = difflib.get_close_matches(text, list(lib), n=3, cutoff=0.5)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    raise MaterialError(f"unknown material: not a file nor one of the {len(lib)} library fabrics ({hint}"
                        "`efabric lab library` lists them)", item=text)


def resolve_material(spec: str | Path, base: str | Path | None = None, nonlinear: bool = False) -> Material:
    """The simulation Material of resolve_fabric(spec, base): the one material lookup of every scene,
    project and lab rig."""
    return resolve_fabric(spec, base).material(nonlinear=nonlinear)
