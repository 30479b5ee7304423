"""Regenerate the bundled sample garments src/efabric/data/garments/{skirt,dress}.{dxf,seam} from
efabric's own parametric drafting (default measurements, which fit the default female avatar).

Run: .venv/bin/python examples/make_sample_garments.py
"""

from __future__ import annotations

from pathlib import Path

from efabric.patterns.dxf_write import write_aama_dxf
from efabric.patterns.samples import dress, skirt
from efabric.patterns.seam_file import SeamFile, write_seam_file

OUT = Path(__file__).resolve().parents[1] / "src" / "efabric" / "data" / "garments"

if __name__ == "__main__":
    drafts = (("skirt", skirt), ("dress", dress))
    for name, draft in drafts:
        pattern, seams = draft()
        path = write_aama_dxf(pattern, OUT / f"{name}.dxf", style=f"efabric sample {name}")
        belt = {p.name: tuple(p.belt_points) for p in pattern.pieces if p.belt_points}
        write_seam_file(OUT / f"{name}.seam", SeamFile(seams, belt))
        print(f"{path.name}: {len(pattern.pieces)} pieces, {len(seams)} seams")
