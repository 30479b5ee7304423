"""`efabric lab fit` from files: measured KES/FAST tables (fabric TOML) and curve CSVs in, the fitted
fabric's figures and TOML document out."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

from efabric.errors import ConfigError
from efabric.physics.material import Material


@dataclass
class FittedFabric:
    """A fit's material, its figures (parameters, residuals, curves) and its fabric TOML document."""

    material: Material
    figures: dict
    document: dict


def read_measurements(path: str | Path) -> dict:
    """A fabric TOML with measured tables, parsed."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read measurements: {exc}", path=path) from exc


def fit_measurements(measured: str | Path | None, curves: list[str | Path], *, start: str | None = None,
                     mode: str = "curve", nodes: int = 10) -> FittedFabric:
    """Fit a material so that the rigs reproduce a fabric file's measured tables and/or measured
    curves, from `start` (any name or file resolve_fabric takes; default: the measured file's own
    values, needed when only curves are given)."""
    from efabric.lab.fit import fit_curves, fit_material, targets_from_measured
    from efabric.lab.library import (
        MATERIAL_KEYS,
        OPTIONAL_KEYS,
        curve_tables,
        fabric_from_dict,
        measured_values,
        resolve_fabric,
    )
    from efabric.lab.measured_curves import read_curve

    if measured is None and not curves:
        raise ConfigError("give measured values and/or curves", item="lab fit")
    if mode not in ("curve", "linear"):
        raise ConfigError(f"must be 'curve' or 'linear', got {mode!r}", item="--mode")
    data = read_measurements(measured) if measured is not None else {}
    base = resolve_fabric(start).material() if start else None
    read = [read_curve(c) for c in curves]
    name = data.get("name", Path(measured if measured is not None else curves[0]).stem)
    if base is not None:
        rho = measured_values(data.get("measured", {})).get("areal_density", base.areal_density)
        base = dataclasses.replace(base, name=name, areal_density=rho)
    elif measured is not None:
        base = fabric_from_dict(data, str(measured)).material()
    else:
        raise ConfigError("curves alone need a starting fabric", item="--start")
    figures: dict = {}
    material = base
    if measured is not None:
        result = fit_material(base, targets_from_measured(data.get("measured", {})))
        material = result.material
        figures = result.figures()
    if read:
        cfit = fit_curves(material, read, mode=mode, nodes=nodes)
        material = cfit.material
        figures["curves"] = cfit.rows
        figures["curve_rig_runs"] = cfit.rig_runs
        figures["fitted_curves"] = curve_tables(material)
    figures["values"] = {k: float(getattr(material, k)) for k in MATERIAL_KEYS + OPTIONAL_KEYS}
    sources = [Path(p).name for p in ([measured] if measured is not None else []) + list(curves)]
    document = {"name": name, "description": data.get("description", ""), "source": data.get("source", ""),
                "provenance": f"fitted by `efabric lab fit` to {', '.join(sources)}",
                "values": {k: v for k, v in figures["values"].items() if k in MATERIAL_KEYS or v > 0},
                "curves": curve_tables(material), "measured": data.get("measured", {})}
    return FittedFabric(material, figures, document)


def write_fitted_fabric(path: str | Path, fitted: FittedFabric) -> None:
    """Write the fitted fabric TOML (readable by every rig and scene), atomically."""
    import tomli_w

    from efabric.files import atomic_file

    with atomic_file(path, "w") as fh:
        fh.write(tomli_w.dumps(fitted.document))
