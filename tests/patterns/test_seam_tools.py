"""Sewing a person can do: seam list/delete, seam add --from, seam suggest (measured against the
hand-made seams of the bundled garments and the real Gerber tank and tee), plot --indices, and the
refusal of a third layer on one boundary stretch."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from efabric.cli.main import run as cli_run
from efabric.patterns.editing import import_project
from efabric.patterns.pieces import Pattern
from efabric.patterns.pipeline import bundled_garment_files, read_pattern_file
from efabric.patterns.plot import label_vertices
from efabric.patterns.project import load_project, save_project
from efabric.patterns.seam_file import read_seam_file
from efabric.patterns.seam_suggest import piece_role, project_notches, suggest_seams
from efabric.patterns.seams import (
    BoundaryRange,
    Seam,
    check_seams,
    insert_points,
    parse_range,
    range_length,
)

KSONS = "ksons-astm-parser"


def run(capsys, *args) -> tuple[int, str, str]:
    """`efabric ARGS` in this process: (exit status, stdout, stderr)."""
    code = cli_run([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _cyclic(i: int, j: int, n: int) -> int:
    d = abs(i - j) % n
    return min(d, n - d)


def _ends(seam: Seam) -> list[tuple[tuple[str, int], tuple[str, int]]]:
    """The seam's two end correspondences: (a start, b start) and (a end, b end)."""
    return [((seam.a.piece, seam.a.start), (seam.b.piece, seam.b.start)),
            ((seam.a.piece, seam.a.end), (seam.b.piece, seam.b.end))]


def same_seam(pattern, got: Seam, want: Seam) -> bool:
    """Same piece pair, each end sewn to the same other end within one vertex (or at the corner
    nearest the reference's), and the same stretches walked (90 % of their vertices shared)."""
    n = {p.name: len(p.outline) for p in pattern.pieces}
    corners = {p.name: np.array(p.corners) for p in pattern.pieces}

    def near(piece, i, j):
        if _cyclic(i, j, n[piece]) <= 1:
            return True
        c = corners[piece]
        nearest = c[np.argmin([_cyclic(int(k), j, n[piece]) for k in c])] if len(c) else None
        return i == nearest

    def vertices(r: BoundaryRange) -> set[int]:
        return set(r.indices(n[r.piece]))

    def back(r: BoundaryRange) -> BoundaryRange:
        return BoundaryRange(r.piece, r.end, r.start, -r.direction)

    turned = Seam(back(got.a), back(got.b))  # both walked the other way: the same seam
    for g in (got, Seam(got.b, got.a), turned, Seam(turned.b, turned.a)):  # a and b may be swapped
        if (g.a.piece, g.b.piece) != (want.a.piece, want.b.piece):
            continue
        ends_ok = all(near(pa, ia, ja) and near(pb, ib, jb)
                      for ((pa, ia), (pb, ib)), ((_, ja), (_, jb)) in zip(_ends(g), _ends(want), strict=True))
        if not ends_ok:
            continue
        shared = [len(vertices(x) & vertices(y)) / len(vertices(x) | vertices(y))
                  for x, y in ((g.a, want.a), (g.b, want.b))]
        if min(shared) >= 0.9:
            return True
    return False


def reference_seams(name: str, project) -> list[Seam]:
    """The hand-made seams of a bundled garment, renumbered onto the project's outlines by position
    (their ends are vertices of both)."""
    dxf, seam_file = bundled_garment_files(name)
    raw, _ = read_pattern_file(dxf)
    out = []
    for seam in read_seam_file(seam_file).seams:
        ranges = []
        for r in (seam.a, seam.b):
            src, dst = raw.piece(r.piece).outline, project.pattern.piece(r.piece).outline
            start, end = (int(np.argmin(np.linalg.norm(dst - src[k], axis=1))) for k in (r.start, r.end))
            assert np.linalg.norm(dst[start] - src[r.start]) < 1e-9  # seam ends are kept vertices
            ranges.append(BoundaryRange(r.piece, start, end, r.direction))
        out.append(Seam(*ranges, seam.name))
    return out


def precision_recall(pattern, got: list[Seam], want: list[Seam]) -> tuple[float, float]:
    hit_got = sum(any(same_seam(pattern, g, w) for w in want) for g in got)
    hit_want = sum(any(same_seam(pattern, g, w) for g in got) for w in want)
    return hit_got / max(len(got), 1), hit_want / max(len(want), 1)


@pytest.fixture(scope="module")
def bundled(tmp_path_factory):
    out = {}
    for name in ("skirt", "dress"):
        folder = tmp_path_factory.mktemp(name) / name
        project, _ = import_project(bundled_garment_files(name)[0], folder)
        out[name] = (folder, project)
    return out


@pytest.mark.parametrize("name", ["skirt", "dress"])
def test_suggest_recovers_the_hand_made_seams(bundled, name):
    folder, project = bundled[name]
    want = reference_seams(name, project)
    found = suggest_seams(project.pattern)
    got = [s.seam for s in found]
    precision, recall = precision_recall(project.pattern, got, want)
    print(f"{name}: {len(got)} suggested, {len(want)} hand-made, precision {precision:.2f}, "
          f"recall {recall:.2f}")
    assert precision == 1.0 and recall == 1.0
    assert not [p for p in check_seams(project.pattern, got) if p.kind in ("overlap", "range", "missing")]
    for s in found:
        assert s.reasons and s.score > 0
        assert s.seam.a.direction == 1 and s.seam.b.direction == -1


def test_reference_matcher_tells_wrong_seams_apart(bundled):
    _, project = bundled["skirt"]
    want = reference_seams("skirt", project)
    side = want[0]
    # the same side stretch on the back but the other side of it, or shifted by three vertices
    other_side = Seam(side.a, BoundaryRange("skirt_back", 63, 32, -1))
    shifted = Seam(BoundaryRange(side.a.piece, side.a.start + 3, side.a.end), side.b)
    assert same_seam(project.pattern, side, side)
    assert same_seam(project.pattern, Seam(side.b, side.a), side)
    assert not same_seam(project.pattern, other_side, side)
    assert not same_seam(project.pattern, shifted, side)


def _real_project(real_data: Path, tmp_path: Path, file: str):
    path = real_data / KSONS / file
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    folder = tmp_path / "p"
    project, _ = import_project(path, folder, unfold="mirror")
    return folder, project


@pytest.mark.parametrize("file", ["WM SLIM TANK.DXF", "MEN CLASSIC TEE.DXF", "GMH1006F18_ASTM.DXF"])
def test_suggest_side_and_shoulder_seams_of_real_gerber_files(real_data, tmp_path, file):
    folder, project = _real_project(real_data, tmp_path, file)
    notches = {k: v for k, (_, v) in project_notches(project, folder).items()}
    found = suggest_seams(project.pattern, project.seams, notches)
    pattern = project.pattern
    front = next(p.name for p in pattern.pieces if piece_role(p.name) == "front")
    back = next(p.name for p in pattern.pieces if piece_role(p.name) == "back")
    between = [s for s in found if {s.seam.a.piece, s.seam.b.piece} == {front, back}]
    grain = {p.name: np.asarray(p.grain) / np.linalg.norm(p.grain) for p in pattern.pieces}

    def rise(r: BoundaryRange) -> np.ndarray:
        piece = pattern.piece(r.piece)
        h = piece.outline @ grain[r.piece]
        return h[[r.start, r.end]] - h.min()

    sides = [s for s in between if any(r.startswith("side") for r in s.reasons)]
    shoulders = [s for s in between if any(r.startswith("shoulder") for r in s.reasons)]
    assert len(sides) == 2 and len(shoulders) == 2, [s.reasons for s in found]
    for s in sides:  # from the hem up the side, at the same heights on both pieces
        ra, rb = rise(s.seam.a), rise(s.seam.b)
        assert np.allclose(ra, rb, atol=0.01)
        assert min(ra) < 0.01 and s.length_a > 0.3
    for s in shoulders:  # at the tops of both pieces
        for r in (s.seam.a, s.seam.b):
            piece = pattern.piece(r.piece)
            h = piece.outline @ grain[r.piece]
            assert rise(r).min() > 0.8 * np.ptp(h)
    for s in sides + shoulders:
        assert abs(s.length_a - s.length_b) < 0.002
    # mirror images of each other across the fold: one seam on each side
    assert len({s.seam.a.start for s in sides}) == 2
    # nothing sewn to itself, no stretch in two seams
    seams = [s.seam for s in found]
    assert all(not (s.a.piece == s.b.piece and set(s.a.indices(99999)) & set(s.b.indices(99999)))
               for s in seams)
    assert not [p for p in check_seams(pattern, seams) if p.kind == "overlap"]
    for s in seams:  # a band's long edges are folded, not sewn to each other
        piece = pattern.piece(s.a.piece)
        if s.a.piece == s.b.piece and piece_role(piece.name) not in ("sleeve", "leg"):
            assert range_length(piece, s.a) <= 1.5 * np.ptp(piece.outline, axis=0).min()


def test_seam_list_delete_round_trip(bundled, tmp_path, capsys):
    folder = tmp_path / "skirt"
    code, _, err = run(capsys, "pattern", "import", bundled_garment_files("skirt")[0], "-o", folder,
                       "--seams", bundled_garment_files("skirt")[1])
    assert code == 0, err
    code, out, _ = run(capsys, "seam", "list", folder, "--json")
    assert code == 0
    data = json.loads(out)
    names = [r["name"] for r in data["seams"]]
    assert names == ["side_right", "side_left", "waist_front", "waist_back", "waistband_close"]
    project = load_project(folder)
    for row, seam in zip(data["seams"], project.seams, strict=True):
        n = len(project.pattern.piece(seam.a.piece).outline)
        assert row["vertices_a"] == row["vertices_b"] == len(seam.a.indices(n))
        assert row["length_a_m"] == pytest.approx(row["length_b_m"], rel=0.02)
        assert parse_range(row["a"]) == seam.a and parse_range(row["b"]) == seam.b  # seam add's notation
    assert data["belt"]["waistband"] == list(project.pattern.piece("waistband").belt_points)
    code, out, _ = run(capsys, "seam", "list", folder)
    assert code == 0 and "side_right" in out and "belt waistband:" in out

    code, out, _ = run(capsys, "seam", "delete", folder, "waist_front", "waistband_close", "--json")
    assert code == 0
    assert json.loads(out)["seams"] == 3
    kept = load_project(folder)
    assert [s.name for s in kept.seams] == ["side_right", "side_left", "waist_back"]
    assert kept.seams == [s for s in project.seams if s.name in ("side_right", "side_left", "waist_back")]
    assert kept.pattern.piece("waistband").belt_points == project.pattern.piece("waistband").belt_points

    before = (folder / "garment.seam").read_text()
    code, _, err = run(capsys, "seam", "delete", folder, "side_left", "nope")
    assert code == 2
    assert err.count("\n") == 1 and "nope" in err and "side_right, side_left, waist_back" in err
    assert (folder / "garment.seam").read_text() == before  # all or nothing


def test_suggest_writes_an_editable_seam_file_and_add_from_reads_it(tmp_path, capsys):
    folder = tmp_path / "dress"
    code, _, err = run(capsys, "pattern", "import", bundled_garment_files("dress")[0], "-o", folder)
    assert code == 0, err
    code, out, err = run(capsys, "seam", "suggest", folder, "-o", tmp_path / "s.seam", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert len(data["suggestions"]) == 4 and data["files"] == [str(tmp_path / "s.seam")]
    assert all(s["score"] > 0 and s["reasons"] for s in data["suggestions"])
    text = (tmp_path / "s.seam").read_text()
    assert text.count("\n# score") == 4
    # the user deletes one suggestion and adds the rest
    lines = [line for line in text.splitlines() if "shoulder2" not in line]
    (tmp_path / "s.seam").write_text("\n".join(lines) + "\n")
    code, out, err = run(capsys, "seam", "add", folder, "--from", tmp_path / "s.seam", "--resample", "--json")
    assert code == 0, err
    assert json.loads(out)["added"] == ["side1", "side2", "shoulder1"]
    assert [s.name for s in load_project(folder).seams] == ["side1", "side2", "shoulder1"]
    # once sewn, suggest proposes only what is left: the other shoulder
    code, out, _ = run(capsys, "seam", "suggest", folder, "--json")
    left = json.loads(out)["suggestions"]
    assert [(s["name"], s["a"], s["b"]) for s in left] == [
        ("shoulder2", "dress_front:98-104", "dress_back:82-76:rev")]
    code, out, _ = run(capsys, "seam", "suggest", folder, "--add")
    assert code == 0 and "added to the project" in out
    assert len(load_project(folder).seams) == 4
    code, out, _ = run(capsys, "seam", "check", folder)
    assert code == 0, out
    code, _, err = run(capsys, "seam", "add", folder, "--from", tmp_path / "s.seam", "--a", "x:0-1")
    assert code == 2 and err.count("\n") == 1


def test_a_third_layer_on_a_stretch_is_refused_naming_both_seams(tmp_path, capsys):
    folder = tmp_path / "skirt"
    code, _, err = run(capsys, "pattern", "import", bundled_garment_files("skirt")[0], "-o", folder,
                       "--seams", bundled_garment_files("skirt")[1])
    assert code == 0, err
    project = load_project(folder)
    waist = next(s for s in project.seams if s.name == "waist_front")
    before = (folder / "garment.seam").read_text()
    # a second band (a facing, a collar) on the front waist, already sewn to the waistband
    r = waist.b
    code, _, err = run(capsys, "seam", "add", folder, "--a", f"{r.piece}:{r.start}-{r.end}:rev",
                       "--b", "skirt_back:0-5:rev", "--name", "facing", "--resample")
    assert code == 2
    assert err.count("\n") == 1
    assert "seam facing" in err and "seam waist_front" in err and "one other layer only" in err
    assert (folder / "garment.seam").read_text() == before


def test_plot_indices_numbers_corners_and_draws_notches(tmp_path, capsys, bundled):
    _, project = bundled["dress"]
    for piece in project.pattern.pieces:
        gap = 0.03
        chosen = label_vertices(piece, gap)
        assert set(piece.corners) <= set(chosen)
        p = piece.outline
        others = [i for i in chosen if i not in piece.corners]
        assert len(others) >= 10
        for i in others:  # no number crowds another
            d = np.linalg.norm(p[[j for j in chosen if j != i]] - p[i], axis=1)
            assert d.min() >= 0.6 * gap - 1e-12
    folder, _ = bundled["skirt"]
    code, out, err = run(capsys, "pattern", "plot", folder, "-o", tmp_path / "p.png", "--indices", "--json")
    assert code == 0, err
    assert json.loads(out)["png"] == str(tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_indices_notches_of_a_real_file(real_data, tmp_path, capsys):
    folder, project = _real_project(real_data, tmp_path, "WM SLIM TANK.DXF")
    raw, _ = read_pattern_file(real_data / KSONS / "WM SLIM TANK.DXF")
    notches = project_notches(project, folder)
    for name, (points, vertices) in notches.items():
        half = len(raw.piece(name).notches)
        assert half <= len(points) <= 2 * half  # mirrored across the fold, those on it once
        assert np.allclose(project.pattern.piece(name).outline[list(vertices)], points)
    code, out, err = run(capsys, "pattern", "plot", folder, "-o", tmp_path / "t.png", "--indices", "--json")
    assert code == 0, err
    assert json.loads(out)["notches"] == sum(len(v) for _, v in notches.values())


def _ends_xy(pattern, seam: Seam) -> np.ndarray:
    return np.array([pattern.piece(r.piece).outline[i] for r in (seam.a, seam.b) for i in (r.start, r.end)])


def _add_all_and_check(folder: Path, capsys) -> None:
    before = load_project(folder)
    notches = {k: v for k, (_, v) in project_notches(before, folder).items()}
    found = suggest_seams(before.pattern, before.seams, notches)
    code, out, err = run(capsys, "seam", "suggest", folder, "--add", "--json")
    assert code == 0, err
    assert json.loads(out)["added"]
    after = load_project(folder)
    assert [s.name for s in after.seams] == [s.seam.name for s in found]
    for s, t in zip(found, after.seams, strict=True):  # resampling kept every seam on its points
        assert np.allclose(_ends_xy(before.pattern, s.seam), _ends_xy(after.pattern, t), atol=1e-12)
        assert range_length(after.pattern.piece(t.a.piece), t.a) == pytest.approx(s.length_a, rel=1e-9)
    kinds = {p.kind for p in check_seams(after.pattern, after.seams, 0.05)}
    assert not kinds & {"count", "overlap", "range", "missing", "length"}


def test_suggest_add_resamples_every_seam_onto_its_points(tmp_path, capsys):
    folder = tmp_path / "skirt"
    code, _, err = run(capsys, "pattern", "import", bundled_garment_files("skirt")[0], "-o", folder)
    assert code == 0, err
    project = load_project(folder)
    band = project.pattern.piece("waistband")
    per_edge = np.zeros(len(band.outline), dtype=int)
    per_edge[: band.corners[2]] = 1  # the band's lower edge twice as dense as the skirt's waist
    denser, _ = insert_points(band, per_edge)
    project.pattern = Pattern([denser if p.name == "waistband" else p for p in project.pattern.pieces],
                              project.pattern.source, project.pattern.units)
    save_project(folder, project)
    counts = [(len(s.seam.a.indices(len(project.pattern.piece(s.seam.a.piece).outline))),
               len(s.seam.b.indices(len(project.pattern.piece(s.seam.b.piece).outline))))
              for s in suggest_seams(project.pattern)]
    assert sum(a != b for a, b in counts) == 2  # both waist seams, on the one band
    _add_all_and_check(folder, capsys)


def test_suggest_add_on_a_real_tee(real_data, tmp_path, capsys):
    folder, _ = _real_project(real_data, tmp_path, "MEN CLASSIC TEE.DXF")
    _add_all_and_check(folder, capsys)
