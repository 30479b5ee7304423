"""The public API: every name in efabric.__all__ resolves, the README's notebook example runs and
writes a glTF of the dressed garment, and the main objects show short, informative reprs."""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import efabric as ef

README = Path(__file__).resolve().parents[1] / "README.md"


def test_every_exported_name_resolves():
    assert "dress" in ef.__all__ and "resolve_material" in ef.__all__
    for name in ef.__all__:
        assert getattr(ef, name) is not None, name


def test_readme_example_dresses_the_skirt_and_writes_a_glb(tmp_path, monkeypatch, capsys):
    section = README.read_text(encoding="utf-8").split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    result = namespace["result"]
    assert result.checks["largest_seam_gap_m"] == 0.0 and result.checks["cloth_vertices_inside_body"] == 0
    assert result.checks["intersecting_cloth_triangle_pairs"] == 0
    assert len(result.frames) == 61 and abs(result.state.t - 2.0) < 1e-9
    assert "DressingResult(448 vertices, 61 frames" in capsys.readouterr().out
    data = (tmp_path / "skirt.glb").read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert (magic, version, length) == (b"glTF", 2, len(data))
    size, kind = struct.unpack("<I4s", data[12:20])
    doc = json.loads(data[20:20 + size])
    assert kind == b"JSON" and doc["meshes"] and doc["animations"]


def test_main_objects_have_short_reprs():
    garment = ef.PreparedGarment(*ef.prepare_garment("skirt", spacing=0.08))
    objects = [ef.default_avatar(), ef.resolve_fabric("denim"), ef.resolve_material("denim"), garment,
               garment.pattern, garment.pattern.pieces[0], next(iter(garment.meshes.values()))]
    for obj in objects:
        text = repr(obj)
        assert len(text) < 320 and "array(" not in text, text
    assert repr(ef.resolve_material("denim")).startswith("Material('denim', 324 g/m^2")
