"""Regenerate the bundled sample garments src/efabric/data/garments/{skirt,dress}.dxf from
efabric's own parametric drafting (default measurements).

Run: .venv/bin/python examples/make_sample_garments.py
"""

from __future__ import annotations

from pathlib import Path

from efabric.patterns.dxf_write import write_aama_dxf
from efabric.patterns.samples import dress, skirt

OUT = Path(__file__).resolve().parents[1] / "src" / "efabric" / "data" / "garments"

if __name__ == "__main__":
    for name, draft in (("skirt", skirt), ("dress", dress)):
        pattern, seams = draft()
        path = write_aama_dxf(pattern, OUT / f"{name}.dxf", style=f"efabric sample {name}")
        print(f"{path.name}: {len(pattern.pieces)} pieces, {len(seams)} seams")
