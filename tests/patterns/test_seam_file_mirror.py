"""A seam file's `mirror`, `drop` and `split` records: the other sleeve as the mirror image of one,
its seams the twins of the first's (to the other halves of unfolded pieces), pieces left out, and
a vertex put on a straight edge (a neck rib sewn to two necklines)."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import ConfigError, FormatError, PatternError
from efabric.patterns.editing import import_project
from efabric.patterns.operations import mirrored, split_edge
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.pipeline import import_pattern, read_pattern_files
from efabric.patterns.project import load_project
from efabric.patterns.seam_file import SeamFile, format_seam_file, parse_seam_file
from efabric.patterns.seams import BoundaryRange, Seam
from efabric.patterns.unfold import mirror_twins

TEE = "MEN CLASSIC TEE.DXF"
FRONT, BACK, SLEEVE, COPY = "REGULAR TEEFR", "REGULAR TEEBK", "REGULAR TEESL1", "REGULAR TEESL1 R"
RECORDS = f"""
seam side "{FRONT}" 1 4 +1 "{BACK}" 23 20 -1
seam armhole_front "{FRONT}" 4 17 +1 "{SLEEVE}" 22 12 -1
seam underarm "{SLEEVE}" 0 2 +1 "{SLEEVE}" 24 22 -1
mirror "{SLEEVE}" "{COPY}"
drop "REGULAR TEESFCO"
drop "REGULAR TEESL BK"
drop "REGULAR TEESL FR"
drop "REGULAR TEECO"
"""


def test_records_read_and_written_back():
    data = parse_seam_file('mirror "a sleeve" b\ndrop c\ndrop "d e"\n')
    assert data.mirrors == {"b": "a sleeve"} and data.drops == ["c", "d e"]
    again = parse_seam_file(format_seam_file(data))
    assert again.mirrors == data.mirrors and again.drops == data.drops
    for text, words in (("mirror a", "2 fields"), ("mirror a a", "named twice"), ("drop", "one piece"),
                        ("mirror a b\nmirror c b", "named twice")):
        with pytest.raises(FormatError, match=words):
            parse_seam_file(text)


def test_twins_on_a_mirrored_copy_walk_its_mirror_image():
    sleeve = Piece("s", np.array([[0.0, 0.0], [0.3, 0.0], [0.35, 0.3], [0.15, 0.45], [-0.05, 0.3]]))
    copy = mirrored(sleeve, "grain", "t")
    seam = Seam(BoundaryRange("s", 0, 1), BoundaryRange("s", 0, 4, -1), "underarm")
    (twin,) = mirror_twins([seam], [seam], {"t": "s"}, {"s": 5}, None)
    assert twin.a.piece == twin.b.piece == "t" and twin.name == "underarm-mirrored"
    # the copy's range is the reflection of the source's, point for point, about the grain line
    centre = sleeve.outline.mean(axis=0)[0]
    for r, t in ((seam.a, twin.a), (seam.b, twin.b)):
        src = sleeve.outline[r.indices(5)]
        dst = copy.outline[t.indices(5)]
        np.testing.assert_allclose(dst, np.column_stack([2 * centre - src[:, 0], src[:, 1]]), atol=1e-12)


def test_the_tee_sleeve_is_mirrored_onto_the_other_armhole(real_data, tmp_path):
    path = real_data / "ksons-astm-parser" / TEE
    seam_file = tmp_path / "tee.seam"
    seam_file.write_text(RECORDS)
    pattern, seams, _ = import_pattern(path, seam_file, unfold="mirror")
    assert pattern.names() == [FRONT, BACK, SLEEVE, COPY]
    by_name = {s.name: s for s in seams}
    assert sorted(by_name) == ["armhole_front", "armhole_front-mirrored", "side", "side-mirrored",
                               "underarm", "underarm-mirrored"]
    twin, first = by_name["armhole_front-mirrored"], by_name["armhole_front"]
    assert (twin.a.piece, twin.b.piece) == (FRONT, COPY)
    front = pattern.piece(FRONT).outline
    sleeve, copy = pattern.piece(SLEEVE).outline, pattern.piece(COPY).outline
    n_front, n_sleeve = len(front), len(sleeve)
    # the twin's armhole is the first's mirrored across the front's centre line (the fold, at
    # constant y in the drawn frame, the grain along x)
    # about constant y in the drawn frame, the grain along x): its ends, kept as corners
    a, b = front[first.a.indices(n_front)][[0, -1]], front[twin.a.indices(n_front)][[0, -1]]
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=1e-3)
    assert np.ptp(a[:, 1] + b[:, 1]) < 1e-3 and np.all(np.abs(a[:, 1] - b[:, 1]) > 0.1)
    # the copy's cap is the sleeve's, reflected: same lengths from the underarm to the crown
    length = [np.linalg.norm(np.diff(o[r.indices(n_sleeve)], axis=0), axis=1).sum()
              for o, r in ((sleeve, first.b), (copy, twin.b))]
    assert length[0] == pytest.approx(length[1], rel=1e-2)  # both resampled at 2 cm
    # as read, with the seam file's drops: the pieces are still in the file
    assert len(read_pattern_files(path)[0].names()) == 7


def test_bad_records_name_the_file_and_the_piece(real_data, tmp_path):
    path = real_data / "ksons-astm-parser" / TEE
    seam_file = tmp_path / "tee.seam"
    for text in ('drop "NO SUCH"\n', 'mirror "NO SUCH" "COPY"\n'):
        seam_file.write_text(text)
        with pytest.raises(PatternError) as err:
            import_pattern(path, seam_file)
        assert err.value.item == "NO SUCH" and str(err.value.path) == str(seam_file)
    seam_file.write_text(f'mirror "{SLEEVE}" "{COPY}"\n')
    project, _ = import_project(path, tmp_path / "proj", seams=seam_file)
    assert COPY in project.pattern.names()
    (tmp_path / "proj" / "garment.seam").write_text(f'mirror "{SLEEVE}" "{COPY}"\n')
    with pytest.raises(ConfigError, match="mirror"):
        load_project(tmp_path / "proj")
    assert SeamFile().mirrors == {}


def test_a_split_puts_a_vertex_on_an_edge_and_renumbers_the_rest():
    data = parse_seam_file("split rib 4 0.6\n")
    assert data.splits == [("rib", 4, 0.6)] and parse_seam_file(format_seam_file(data)).splits == data.splits
    for text, words in (("split rib 4", "3 fields"), ("split rib 4 1.0", "between 0 and 1"),
                        ("split rib 4 x", "not a number")):
        with pytest.raises(FormatError, match=words):
            parse_seam_file(text)
    rib = Piece("rib", np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.04], [0.0, 0.04]]), corners=(2, 3))
    split = split_edge(Pattern([rib]), "rib", 0, 0.25).piece("rib")
    np.testing.assert_allclose(split.outline, [[0, 0], [0.1, 0], [0.4, 0], [0.4, 0.04], [0, 0.04]])
    assert split.corners == (1, 3, 4)
    with pytest.raises(PatternError, match="vertices 0..3"):
        split_edge(Pattern([rib]), "rib", 4, 0.5)


def test_the_gmh_neck_rib_is_split_between_the_necklines(real_data, tmp_path):
    path = real_data / "ksons-astm-parser" / "GMH1006F18_AAMA.DXF"
    seam_file = tmp_path / "rib.seam"
    seam_file.write_text("split GMH1006FNR 4 0.6016\n"
                         "seam neck_front GMH1006FNR 4 5 +1 GMH1006FFR 7 37 -1\n"
                         "seam neck_back GMH1006FNR 5 6 +1 GMH1006FBK 5 35 -1\n")
    pattern, seams, _ = import_pattern(path, seam_file)
    rib = pattern.piece("GMH1006FNR").outline
    front, back = (s for s in seams if s.name.startswith("neck"))
    # the two rib ranges meet at the split vertex, 60 % along the 0.425 m raw edge
    end, start = rib[front.a.indices(len(rib))[-1]], rib[back.a.indices(len(rib))[0]]
    np.testing.assert_array_equal(end, start)
    lengths = [np.linalg.norm(np.diff(rib[s.a.indices(len(rib))], axis=0), axis=1).sum()
               for s in (front, back)]
    assert lengths[0] / sum(lengths) == pytest.approx(0.6016, abs=1e-9)
    assert sum(lengths) == pytest.approx(0.425, abs=1e-3)
