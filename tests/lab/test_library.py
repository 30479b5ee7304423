"""The fabric library: provenance round trips against the real data, conversions, errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from efabric.cli.main import app
from efabric.errors import MaterialError
from efabric.lab import conversions as cv
from efabric.lab.library import (
    curve_tables,
    fabric_from_dict,
    library,
    quadratic_moment_curve,
    resolve_fabric,
)

# Bending lengths c warp/weft (cm) of physics-validation.md section 4.1.
WANG_C = {"ivory-rib-knit": (1.62, 1.44), "royal-target": (2.44, 2.44), "gray-interlock": (1.47, 1.25),
          "11oz-black-denim": (1.72, 1.97), "tango-red-jet-set": (1.48, 1.66)}


def test_library_contents_and_materials():
    lib = library()
    assert sum(n.startswith("wang-") for n in lib) == 10
    assert sum(f.category == "feng2022" for f in lib.values()) >= 20
    for kind in ("shirting", "denim", "suiting", "silk", "knit"):
        assert any(n.startswith(kind) for n in lib)
    for fabric in lib.values():
        m = fabric.material(nonlinear=True)
        assert m.name == fabric.name and fabric.source


@pytest.mark.parametrize("name", sorted(WANG_C))
def test_wang_entries_reproduce_reference_bending_lengths(name):
    fabric = resolve_fabric(f"wang-{name}")
    c = (100 * fabric.bending_length("warp"), 100 * fabric.bending_length("weft"))
    assert c == pytest.approx(WANG_C[name], abs=0.006)


def test_wang_entries_round_trip_the_arcsim_files(real_data):
    for fabric in (f for f in library().values() if f.name.startswith("wang-")):
        raw = json.loads((real_data / "wang2011-arcsim-materials" / f"{fabric.name[5:]}.json").read_text())
        c = cv.arcsim_stretching_to_engineering(raw["stretching"][0])
        assert fabric.values["stretch_warp"] == pytest.approx(c.stretch_warp, rel=1e-3)
        assert fabric.values["stretch_weft"] == pytest.approx(c.stretch_weft, rel=1e-3)
        assert fabric.values["shear"] == pytest.approx(c.shear, rel=1e-3)
        assert fabric.values["areal_density"] == raw["density"]
        assert fabric.values["bending_bias"] == pytest.approx(raw["bending"][1][0] / 4, rel=1e-3)


def test_feng_entries_are_the_cited_csv_lines(real_data):
    lines = (real_data / "feng2022-clothdrapetester" / "dataset.csv").read_text().splitlines()
    feng = [f for f in library().values() if f.category == "feng2022"]
    cs = []
    for fabric in feng:
        line = int(fabric.provenance.split("line ")[1].split()[0])
        row = [float(v) for v in lines[line - 1].split(",")]
        assert fabric.values["areal_density"] == row[0]
        assert fabric.values["bending_warp"] == pytest.approx(row[1] * 1e-9)
        assert fabric.values["bending_k2_bias"] == pytest.approx(row[6] * 1e-12)
        cs.append(fabric.bending_length())
    assert min(cs) < 0.011 and max(cs) > 0.033  # spans the set's bending-length range


def test_kes_and_fast_measurements_convert():
    f = fabric_from_dict({"name": "x", "measured": {
        "kes": {"W": 20.0, "B_warp": 0.1, "B_weft": 0.05, "G": 1.0, "EMT_warp": 5.0},
        "fast": {"EB5": 2.0}}})
    assert f.values["areal_density"] == pytest.approx(0.2)
    assert f.values["bending_warp"] == pytest.approx(9.80665e-6)
    assert f.values["stretch_warp"] == pytest.approx(490.33 / 0.05, rel=1e-4)
    assert f.values["shear"] == pytest.approx(61.5)  # FAST table converted after KES: later wins
    kes = {"B_warp": 0.1, "B_weft": 0.1, "W": 20.0, "G": 1.0}
    k = fabric_from_dict({"name": "k", "measured": {"kes": kes}})
    assert k.values["shear"] == pytest.approx(56.19 - 9.81, abs=0.01)  # tension share removed
    assert "stretch_weft" in f.assumed and "bending_bias" in f.assumed
    g = fabric_from_dict({"name": "w", "measured": {"fast": {"W": 168.0, "c_warp": 15.0, "c_weft": 14.5}}})
    assert g.values["bending_warp"] == pytest.approx(5.56e-6, rel=1e-3)
    assert g.bending_length() == pytest.approx(0.015)


def test_missing_bending_is_a_named_error():
    with pytest.raises(MaterialError, match="bending_warp") as info:
        fabric_from_dict({"name": "bad", "values": {"areal_density": 0.2}}, "bad.toml")
    assert "bad.toml" in info.value.message()
    with pytest.raises(MaterialError):
        resolve_fabric("no-such-fabric")


def test_quadratic_moment_curve_follows_feng_law_and_stays_monotone():
    k1, k2 = 3.78e-6, -9.0e-9
    curve = quadratic_moment_curve(k1, k2)
    assert float(curve.value(100.0)) == pytest.approx(k1 * 100 + k2 * 1e4, rel=2e-3)
    xs, ys = curve.arrays()
    assert all(b > a for a, b in zip(ys, ys[1:], strict=False))


def test_library_cli_json():
    result = CliRunner().invoke(app, ["lab", "library", "--json", "--category", "woven"])
    assert result.exit_code == 0
    rows = json.loads(result.output)["fabrics"]
    assert rows and all(r["category"] == "woven" for r in rows)


def test_kes_hysteresis_gives_the_shear_friction():
    # suiting-wool-plain: 2HG5 1.15 gf/cm (middle of the HESC band) -> slip force 2HG5 / 2
    m = resolve_fabric("suiting-wool-plain").material()
    assert m.shear_friction == pytest.approx(0.5 * 1.15 * 0.980665, rel=1e-9)
    both = fabric_from_dict({"name": "f", "measured": {"kes": {"W": 20.0, "B_warp": 0.1, "B_weft": 0.1,
                                                                "2HG": 0.6, "2HG5": 1.4}}})
    f0, f1 = both.values["shear_friction"], both.values["shear_friction_growth"]
    for angle, width in ((0.5, 0.6), (5.0, 1.4)):
        force = f0 + f1 * np.tan(np.radians(angle))
        assert force == pytest.approx(cv.kes_hysteresis_to_shear_friction(width))
    assert resolve_fabric("denim-cotton-heavy").material().shear_friction == 0.0


def test_curve_tables_round_trip_through_the_fabric_file():
    m = resolve_fabric("suiting-wool-plain").material(nonlinear=False)
    curve = quadratic_moment_curve(m.bending_warp, 1e-8, 200.0, 5)
    doc = {"name": "c", "values": {"areal_density": 0.2, "bending_warp": 1e-5, "bending_weft": 1e-5},
           "curves": curve_tables(dataclasses.replace(m, moment_warp=curve))}
    assert fabric_from_dict(doc).material().moment_warp == curve
    with pytest.raises(MaterialError, match="unknown curve"):
        fabric_from_dict({**doc, "curves": {"curve_bias": doc["curves"]["moment_warp"]}})
    with pytest.raises(MaterialError, match="curvature"):
        fabric_from_dict({**doc, "curves": {"moment_warp": {"strain": [0, 1], "stress": [0, 1]}}})
