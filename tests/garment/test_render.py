"""The dressed-avatar picture: a z-buffer keeps the nearest surface at each pixel; pixels are
counted by colour in the PNG as read back (cloth blue: b > r; body grey: r > b; ground white)."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from efabric.errors import ConfigError
from efabric.garment.render import HEIGHT_PX, MARGIN_PX, SUPTITLE_PX, TITLE_PX, render_dressed

CONTENT_PX = HEIGHT_PX - 2 * MARGIN_PX  # the scene's largest extent spans this many pixels


def _grid(origin, du, dv, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """A flat n x m quad grid from origin along du and dv, two triangles a quad."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(m + 1), indexing="ij")
    v = np.asarray(origin) + i.reshape(-1, 1) / n * np.asarray(du) + j.reshape(-1, 1) / m * np.asarray(dv)
    k = np.arange((n + 1) * (m + 1)).reshape(n + 1, m + 1)
    a, b, c, d = k[:-1, :-1], k[1:, :-1], k[:-1, 1:], k[1:, 1:]
    f = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return v.astype(float), f


def _box(lo, hi, spacing: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The six faces of an axis-aligned box, each a grid of about spacing (a body's fine triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    size = hi - lo
    verts, faces, count = [], [], 0
    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        for side in (lo, hi):
            origin = lo.copy()
            origin[axis] = side[axis]
            du, dv = np.zeros(3), np.zeros(3)
            du[u], dv[w] = size[u], size[w]
            v, f = _grid(origin, du, dv, max(round(size[u] / spacing), 1), max(round(size[w] / spacing), 1))
            verts.append(v)
            faces.append(f + count)
            count += len(v)
    return np.concatenate(verts), np.concatenate(faces)


BODY = _box((-0.2, -0.1, 0.0), (0.2, 0.1, 1.6))  # 0.4 m wide (x), 0.2 m deep (y), 1.6 m tall


def _sheet(y: float) -> tuple[np.ndarray, np.ndarray]:
    """A 0.3 m x 0.7 m cloth in the plane y, over the box's front or back, 10 cm triangles."""
    return _grid((-0.15, y, 0.5), (0.3, 0.0, 0.0), (0.0, 0.0, 0.7), 3, 7)


def _picture(tmp_path, cloth, views, title=""):
    path = tmp_path / "p.png"
    render_dressed(path, BODY, cloth, views=views, title=title)
    rgb = mpimg.imread(path)[..., :3].astype(float)
    blue = rgb[..., 2] - rgb[..., 0] > 0.05
    grey = rgb[..., 0] - rgb[..., 2] > 0.01
    return rgb, blue, grey


def _runs(columns: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] of each run of True columns."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], columns.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def test_cloth_4mm_in_front_of_the_body_hides_it(tmp_path):
    # matplotlib's Poly3DCollection (the renderer this replaced: centroid depth sort, elevation
    # 5 degrees) showed 78 body-grey pixels inside this sheet's silhouette, in the upper corner of
    # each cloth triangle, where finer body triangles sort nearer; the z-buffer shows none
    _, blue, grey = _picture(tmp_path, _sheet(-0.104), ("front",))
    rows, cols = np.nonzero(blue)
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    assert r1 - r0 + 1 == pytest.approx(0.7 / 1.6 * CONTENT_PX, abs=2)
    assert c1 - c0 + 1 == pytest.approx(0.3 / 1.6 * CONTENT_PX, abs=2)
    inside = np.s_[r0 + 2:r1 - 1, c0 + 2:c1 - 1]  # anti-aliased border left out
    assert grey[inside].sum() == 0
    assert blue[inside].all()
    assert grey.sum() > 0.9 * (0.4 * 1.6 - 0.3 * 0.7) / 1.6**2 * CONTENT_PX**2  # the rest of the body


def test_the_body_in_front_hides_the_cloth_behind_it(tmp_path):
    _, blue, grey = _picture(tmp_path, _sheet(0.104), ("front", "back"))
    panels = _runs(grey.any(axis=0))
    assert len(panels) == 2
    (f0, f1), (b0, b1) = panels
    assert blue[:, : f1 + 1].sum() == 0  # from the front the box covers the sheet
    seen = blue[:, b0:].sum()  # from the back the sheet is in front
    assert seen == pytest.approx(0.3 * 0.7 / 1.6**2 * CONTENT_PX**2, rel=0.05)


@pytest.mark.parametrize("views", [("front", "side"), ("side", "front")])
def test_picture_size_scale_and_panel_order(tmp_path, views):
    rgb, blue, grey = _picture(tmp_path, _sheet(-0.104), views, title="a title")
    assert rgb.shape[0] == HEIGHT_PX + TITLE_PX + SUPTITLE_PX
    panels = _runs((grey | blue).any(axis=0))
    assert len(panels) == 2
    widths = {"front": 0.4, "side": 0.2}  # the box's extent across each view, one scale for all
    for (a, b), view in zip(panels, views, strict=True):
        assert b - a + 1 == pytest.approx(widths[view] / 1.6 * CONTENT_PX, abs=2)
    rows = np.flatnonzero(grey.any(axis=1))
    assert rows[-1] - rows[0] + 1 == pytest.approx(CONTENT_PX, abs=2)  # cropped to the body's height
    expected_width = sum(widths[v] / 1.6 * CONTENT_PX + 2 * MARGIN_PX for v in views)
    assert rgb.shape[1] == pytest.approx(expected_width, abs=2)


def test_outline_darkens_the_cloth_border_where_it_stands_off_the_body(tmp_path):
    rgb, blue, _ = _picture(tmp_path, _sheet(-0.15), ("front",))
    rows, cols = np.nonzero(blue)
    brightness = rgb.sum(axis=2)
    border = brightness[rows.min(), cols.min() + 5: cols.max() - 4]
    middle = brightness[(rows.min() + rows.max()) // 2, cols.min() + 5: cols.max() - 4]
    assert border.max() < 0.8 * middle.min()


def test_a_non_finite_cloth_vertex_leaves_a_hole_not_a_failure(tmp_path):
    v, f = _sheet(-0.104)
    v[0] = np.nan
    _, blue, grey = _picture(tmp_path, (v, f), ("front",))
    assert blue.sum() > 0 and grey.sum() > 0


def test_an_unknown_view_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="top"):
        render_dressed(tmp_path / "p.png", BODY, _sheet(-0.104), views=("front", "top"))


def test_the_person_s_left_is_on_the_right_from_the_front_and_on_the_left_from_behind(tmp_path):
    v, f = _grid((0.25, -0.05, 0.5), (0.1, 0.0, 0.0), (0.0, 0.0, 0.2), 1, 1)  # 5 cm beside the box, +x
    _, blue, grey = _picture(tmp_path, (v, f), ("front", "back"))
    runs = _runs((grey | blue).any(axis=0))
    what = ["cloth" if blue[:, a:b + 1].sum() > grey[:, a:b + 1].sum() else "body" for a, b in runs]
    assert what == ["body", "cloth", "cloth", "body"]
