"""`lab report`: all rigs in one Markdown file with plots; nothing half-written on failure."""

from __future__ import annotations

import pytest

from efabric.errors import SolverDivergence
from efabric.lab import report
from efabric.lab.library import resolve_fabric


def test_report_compares_simulated_and_measured(tmp_path):
    fabric = resolve_fabric("suiting-wool-plain")
    summary = report.write_report(fabric, tmp_path / "rep", cusick_h=0.03)
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "| FAST-2 / ASTM D1388 c warp |" in text and "Cusick drape coefficient" in text
    rows = {r["quantity"]: r for r in summary["rows"]}
    c = rows["FAST-2 / ASTM D1388 c warp"]
    assert c["basis"] == "measured" and c["reference"] == 15.0 and abs(c["relative_difference"]) < 0.01
    assert abs(rows["KES-FB1 G (incl. tension)"]["relative_difference"]) < 0.03
    for line in text.splitlines():
        if line.startswith("!["):
            assert (tmp_path / "rep" / line.split("(")[1].rstrip(")")).stat().st_size > 1000
    assert set(summary["runtimes_s"]) >= {"cusick", "fast", "shear", "buckling"}


def test_failed_rig_leaves_no_output(tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise SolverDivergence("test")

    monkeypatch.setattr(report, "run_rigs", boom)
    with pytest.raises(SolverDivergence):
        report.write_report(resolve_fabric("suiting-wool-plain"), tmp_path / "rep")
    assert list(tmp_path.iterdir()) == []
