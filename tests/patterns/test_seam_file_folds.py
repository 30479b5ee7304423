"""A seam file's `fold` and `grain` records on a generic DXF that marks neither: the JBlockCreator
skirt blocks in ../shared (half pieces drawn sideways, centre line on the fold) unfolded about the
named outline stretch, warp along it; bad records name the file and the piece."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import ConfigError, PatternError
from efabric.patterns.editing import import_project
from efabric.patterns.pipeline import import_pattern, read_pattern_files
from efabric.patterns.project import load_project
from efabric.patterns.seams import range_points

BLOCKS = ("Skirt_Front_Block.dxf", "Skirt_Back_Block.dxf")
RECORDS = ("fold Skirt_Front_Block 22 23\nfold Skirt_Back_Block 20 21\n"
           "grain Skirt_Front_Block 23 22\ngrain Skirt_Back_Block 21 20\n"
           "seam side Skirt_Front_Block 24 0 +1 Skirt_Back_Block 22 0 +1\n")


@pytest.fixture
def blocks(real_data):
    return [real_data / "jblockcreator" / name for name in BLOCKS]


def test_fold_and_grain_records_unfold_the_blocks(blocks, tmp_path):
    seam_file = tmp_path / "skirt.seam"
    seam_file.write_text(RECORDS)
    halves, _ = read_pattern_files(blocks, units="cm")
    pattern, seams, report = import_pattern(blocks, seam_file, units="cm", spacing=0.01)
    assert sorted(report.unfolded) == ["Skirt_Back_Block", "Skirt_Front_Block"]
    for half in halves.pieces:
        full = pattern.piece(half.name)
        assert full.area == pytest.approx(2 * half.area, rel=5e-3)  # regularised: chords of the curve
        # the centre line y = 0 (the straight stretch through the named vertices) is the mirror
        # axis: every vertex's image (x, -y) is a vertex too
        images = full.outline * [1.0, -1.0]
        gaps = np.hypot(*(images[:, None, :] - full.outline[None, :, :]).transpose(2, 0, 1)).min(axis=1)
        assert gaps.max() < 1e-9
        assert full.outline[:, 1].min() == pytest.approx(-half.outline[:, 1].max(), abs=1e-9)
        # the warp from the hem (x = 71.75 cm) to the waist (x = 0)
        assert full.grain == pytest.approx((-1.0, 0.0), abs=1e-9)
    # the side seam and its twin: front and back edges of the same side (y of one sign)
    assert [s.name for s in seams] == ["side", "side-mirrored"]
    for seam in seams:
        ya = range_points(pattern.piece(seam.a.piece), seam.a)[:, 1]
        yb = range_points(pattern.piece(seam.b.piece), seam.b)[:, 1]
        assert np.sign(ya).min() == np.sign(ya).max() == -np.sign(yb).max() == -np.sign(yb).min()


def test_import_records_the_unfold_and_the_project_refuses_fold_records(blocks, tmp_path):
    seam_file = tmp_path / "skirt.seam"
    seam_file.write_text(RECORDS)
    project, _ = import_project(blocks[0], tmp_path / "front", units="cm", seams=None)
    assert not project.config.operations  # no records: nothing unfolded
    (tmp_path / "front.seam").write_text(RECORDS.splitlines()[0] + "\n")
    project, _ = import_project(blocks[0], tmp_path / "front", units="cm", seams=tmp_path / "front.seam")
    assert [(o.op, o.piece) for o in project.config.operations] == [("unfold", "Skirt_Front_Block")]
    (tmp_path / "front" / "garment.seam").write_text("fold Skirt_Front_Block 0 1\n")
    with pytest.raises(ConfigError, match="give this seam file at import"):
        load_project(tmp_path / "front")


@pytest.mark.parametrize(("record", "match"), [
    ("fold Skirt_Front_Block 22 99\n", "Skirt_Front_Block: fold 22-99: the outline has vertices 0..49"),
    ("grain Skirt_Waist 0 1\n", "grain of a piece the pattern does not have"),
    ("fold Skirt_Front_Block 3 5\n", "Skirt_Front_Block: the fold is not on the outline's boundary"),
])
def test_bad_records_name_the_file_and_piece(blocks, tmp_path, record, match):
    seam_file = tmp_path / "bad.seam"
    seam_file.write_text(record)
    with pytest.raises(PatternError, match=match) as err:
        import_pattern(blocks, seam_file, units="cm")
    assert err.value.path is not None


def test_folds_and_an_unfold_line_together_are_refused(blocks, tmp_path):
    seam_file = tmp_path / "skirt.seam"
    seam_file.write_text(RECORDS)
    with pytest.raises(PatternError, match="unfold about them or about 'mirror', not both"):
        import_pattern(blocks, seam_file, units="cm", unfold="mirror")
