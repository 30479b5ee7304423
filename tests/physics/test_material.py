"""The material resolver: shipped fabrics by name, TOML files in either form, round trips, and
one-line errors naming file and field."""

from __future__ import annotations

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as st

from efabric.errors import MaterialError
from efabric.lab.library import fabric_from_dict, library, resolve_fabric, resolve_material
from efabric.physics.material import BOUNDS, Material

BASE = dict(areal_density=0.2, thickness=5e-4, stretch_warp=900.0, stretch_weft=400.0, shear=30.0,
            poisson_warp_weft=0.25, bending_warp=2e-6, bending_weft=1e-6, bending_bias=1.5e-6)


def test_shipped_materials_load_and_include_the_bench_sheet():
    names = set(library())
    assert {"cotton-shirting", "denim", "wool-suiting", "silk", "jersey-knit", "sheet-bench"} <= names
    for name in names:
        m = resolve_material(name)
        assert m.name == name and m.source
    bench = resolve_material("sheet-bench")
    assert (bench.areal_density, bench.stretch_warp, bench.poisson_warp_weft, bench.bending_bias) == (
        0.2, 1000.0, 0.3, 1e-6)
    assert bench.shear == pytest.approx(1000.0 / 2.6)


def test_kes_derived_curves_reach_500_gf_per_cm_at_emt():
    wool = resolve_material("wool-suiting")
    assert float(wool.curve_warp.value(0.047)) == pytest.approx(490.3325)
    assert wool.curve_warp.slope(0.0) == pytest.approx(wool.stretch_warp, rel=1e-4)


def in_bounds(key: str):
    """Floats within the material's physical bounds (physics/material.py BOUNDS), 1e-6..1e4 at most."""
    low, high = BOUNDS[key]
    return st.floats(max(low, 1e-6), min(high, 1e4), allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(values=st.fixed_dictionaries({k: in_bounds(k) for k in BASE if k != "poisson_warp_weft"}),
       nu=st.floats(0.0, 0.45), points=st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=6))
def test_round_trip_through_toml(tmp_path_factory, values, nu, points):
    data = {**values, "poisson_warp_weft": nu, "name": "x", "source": "s",
            "curve_weft": {"strain": [0.01 * i for i in range(len(points) + 1)], "stress": [0.0, *points]}}
    values["stretch_weft"] = min(values["stretch_weft"], values["stretch_warp"])  # keep nu12 nu21 < 1
    data["stretch_weft"] = values["stretch_weft"]
    path = tmp_path_factory.mktemp("m") / "x.toml"
    path.write_text(tomli_w.dumps(data))
    m = resolve_material(path)
    for key, value in values.items():
        assert getattr(m, key) == value
    assert m.curve_weft.y == (0.0, *points) and m.curve_warp is None


@pytest.mark.parametrize(("change", "item"), [
    ({"stiffness": 3.0}, "stiffness"),
    ({"shear": "soft"}, "shear"),
    ({"shear": -1.0}, "shear"),
    ({"areal_density": 1e30}, "areal_density"),
    ({"damping_strain": float("inf")}, "damping_strain"),
    ({"curve_warp": {"strain": [0, 0.1], "force": [0, 1]}}, "curve_warp"),
    ({"curve_warp": {"strain": [0.1, 0.0], "stress": [0, 1]}}, "curve_warp"),
    ({"moment_bias": {"curvature": [0, 1], "moment": ["a", 1]}}, "moment_bias"),
    ({"curve_shear": {"strain": [-0.1, 0.1], "stress": [0.0, 1.0]}}, "curve_shear"),
])
def test_bad_fields_are_named(tmp_path, change, item):
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps({**BASE, **change}))
    with pytest.raises(MaterialError) as err:
        resolve_material(path)
    assert err.value.path == str(path) and err.value.item == item


def test_missing_field_unknown_name_and_broken_toml(tmp_path):
    with pytest.raises(MaterialError, match="no measured or given value for areal_density"):
        fabric_from_dict({k: v for k, v in BASE.items() if k != "areal_density"}, "m.toml")
    assumed = fabric_from_dict({k: v for k, v in BASE.items() if k != "thickness"}, "m.toml")
    assert assumed.assumed == ("thickness",) and assumed.material().thickness == 0.5e-3
    with pytest.raises(MaterialError, match="unknown material") as err:
        resolve_material("no-such-fabric")
    assert "efabric lab library" in err.value.problem and err.value.item == "no-such-fabric"
    with pytest.raises(MaterialError, match="did you mean denim"):
        resolve_material("denimm")
    broken = tmp_path / "broken.toml"
    broken.write_text("areal_density = = 1")
    with pytest.raises(MaterialError, match="not valid TOML"):
        resolve_material(broken)
    with pytest.raises(MaterialError, match="no such material file"):
        resolve_material(tmp_path / "absent.toml")


def test_relative_paths_resolve_against_the_base_folder(tmp_path, monkeypatch):
    (tmp_path / "fabrics").mkdir()
    (tmp_path / "fabrics" / "mine.toml").write_text(tomli_w.dumps({**BASE, "name": "mine"}))
    monkeypatch.chdir(tmp_path / "fabrics")  # a working directory where the relative path is wrong
    assert resolve_material("fabrics/mine.toml", base=tmp_path).name == "mine"
    with pytest.raises(MaterialError, match="no such material file"):
        resolve_material("fabrics/mine.toml")


def test_flat_and_library_forms_give_one_material(tmp_path):
    """A library fabric written out in the flat form reads back as the same Material."""
    fabric = resolve_fabric("wool-suiting")
    m = fabric.material()
    flat = {"name": m.name, "source": m.source, **{k: v for k, v in fabric.values.items()}}
    flat.update({k: {"strain": list(c.x), "stress": list(c.y)} for k, c in fabric.curves.items()})
    path = tmp_path / "flat.toml"
    path.write_text(tomli_w.dumps(flat))
    assert resolve_material(path) == m


def test_plane_stress_matrix_inverts_the_compliance():
    m = Material(name="x", **BASE)
    s = np.array([[1 / 900, -0.25 / 900, 0], [-0.25 / 900, 1 / 400, 0], [0, 0, 1 / 30]])
    assert np.allclose(m.plane_stress_matrix() @ s, np.eye(3))
