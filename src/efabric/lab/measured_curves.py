"""Measured test curves from CSV (docs/formats.md "Measured curve CSV"), converted to SI.

A file names its test in a `# test: KIND` comment (tensile-warp/-weft/-bias, shear,
bending-warp/-weft/-bias); its first other line is the header of two columns whose names give
the quantity and unit (X_UNITS, Y_UNITS); then one `x,y` row per point, x increasing from 0 up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from efabric.errors import FormatError
from efabric.lab import conversions as cv

KINDS = ("tensile-warp", "tensile-weft", "tensile-bias", "shear",
         "bending-warp", "bending-weft", "bending-bias")
# column name -> (quantity, factor to SI)
X_UNITS = {"strain": ("strain", 1.0), "strain_percent": ("strain", 0.01), "angle_deg": ("angle", 1.0),
           "curvature_per_m": ("curvature", 1.0), "curvature_per_cm": ("curvature", 100.0)}
Y_UNITS = {"force_N_per_m": ("force", 1.0), "force_gf_per_cm": ("force", cv.gf_per_cm_to_n_per_m(1.0)),
           "moment_N": ("moment", 1.0), "moment_gf_cm_per_cm": ("moment", cv.kes_moment_to_si(1.0))}
QUANTITIES = {"tensile": ("strain", "force"), "shear": ("angle", "force"), "bending": ("curvature", "moment")}
MIN_POINTS = 3


@dataclass(frozen=True)
class MeasuredCurve:
    """One measured curve in SI: x (strain, shear angle in deg, or curvature 1/m), y (N/m or N)."""

    kind: str
    x: np.ndarray
    y: np.ndarray
    y_unit: str  # the file's y column, for reporting residuals in its units
    y_factor: float  # SI per file unit
    path: str

    @property
    def test(self) -> str:
        return self.kind.split("-")[0]

    @property
    def direction(self) -> str:
        return self.kind.split("-")[1] if "-" in self.kind else "warp"


def read_curve(path: str | Path) -> MeasuredCurve:
    """Read a measured-curve CSV; FormatError naming the file and line on any problem."""
    spec = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"cannot read the curve file: {exc}", path=spec) from None
    kind, header, rows = None, None, []
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        where = f"line {number}"
        if not line:
            continue
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            if key.strip() == "test":
                kind = value.strip()
                if kind not in KINDS:
                    raise FormatError(f"unknown test {kind!r}; known: {', '.join(KINDS)}",
                                      path=spec, item=where)
            continue
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != 2:
            raise FormatError(f"expected two comma-separated columns, got {len(cells)}",
                              path=spec, item=where)
        if header is None:
            header = _header(cells, kind, spec, where)
            continue
        try:
            x, y = (float(c) for c in cells)
        except ValueError:
            raise FormatError(f"not a number: {line!r}", path=spec, item=where) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise FormatError("values must be finite", path=spec, item=where)
        if x < 0 or (rows and x <= rows[-1][1]):
            raise FormatError("x must be non-negative and increase strictly (one loading branch)",
                              path=spec, item=where)
        rows.append((number, x, y))
    if kind is None:
        raise FormatError("no '# test: KIND' line", path=spec)
    if header is None or len(rows) < MIN_POINTS:
        raise FormatError(f"needs a header and at least {MIN_POINTS} data rows", path=spec)
    (xname, yname) = header
    x = np.array([r[1] for r in rows]) * X_UNITS[xname][1]
    y = np.array([r[2] for r in rows]) * Y_UNITS[yname][1]
    return MeasuredCurve(kind, x, y, yname, Y_UNITS[yname][1], spec)


def _header(cells: list[str], kind: str | None, spec: str, where: str) -> tuple[str, str]:
    if kind is None:
        raise FormatError("the '# test: KIND' line must come before the header", path=spec, item=where)
    xname, yname = cells
    want_x, want_y = QUANTITIES[kind.split("-")[0]]
    if X_UNITS.get(xname, ("",))[0] != want_x:
        names = [k for k, v in X_UNITS.items() if v[0] == want_x]
        raise FormatError(f"x column {xname!r} must be one of {', '.join(names)} for {kind}",
                          path=spec, item=where)
    if Y_UNITS.get(yname, ("",))[0] != want_y:
        names = [k for k, v in Y_UNITS.items() if v[0] == want_y]
        raise FormatError(f"y column {yname!r} must be one of {', '.join(names)} for {kind}",
                          path=spec, item=where)
    return xname, yname


def write_curve(path: str | Path, kind: str, x_name: str, y_name: str, x: np.ndarray, y: np.ndarray) -> None:
    """Write a curve in the CSV format (x, y already in the named columns' units)."""
    body = "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(x, y, strict=True))
    Path(path).write_text(f"# test: {kind}\n{x_name},{y_name}\n{body}\n", encoding="utf-8")
