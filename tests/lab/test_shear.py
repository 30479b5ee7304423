"""KES-FB1 shear rig against simple shear of the membrane under the clamp tension."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from efabric.cli import app
from efabric.lab import conversions as cv
from efabric.lab.library import get_fabric
from efabric.lab.shear import TENSION, shear_test


@pytest.mark.parametrize("name", ["suiting-wool-plain", "wang-royal-target", "shirting-cotton-poplin"])
def test_shear_stiffness_of_wovens(name):
    m = get_fabric(name).material()
    r = shear_test(m, steps=10)
    assert r.shear_modulus_N_m == pytest.approx(m.shear, rel=0.03)
    # The instrument's G includes the tension: (G12 h + T) per radian, in gf/cm/deg.
    assert r.G_kes_gf_cm_deg == pytest.approx(cv.si_shear_to_kes(m.shear + TENSION), rel=0.03)
    assert r.shear_force_N_m[0] == pytest.approx(0.0, abs=1e-9)


def test_shear_cli_json(tmp_path):
    png = tmp_path / "s.png"
    args = ["lab", "shear", "-m", "suiting-wool-plain", "--json", "--plot", str(png)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["G_kes_gf_cm_deg"] == pytest.approx(0.575, rel=0.03)  # the fabric's measured KES G
    assert len(out["shear_angle_deg"]) == len(out["shear_force_N_m"])
    assert png.stat().st_size > 1000
