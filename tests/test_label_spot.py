"""Where labels go (core.fabrication.label_spot): layouts on one to three lines, the reading direction along
a part's inner side, and a clear reason when no spot carries the label."""

import numpy as np
import pytest
import trimesh

from core.fabrication import emboss
from core.errors import TesseraError
from core.fabrication.label_spot import find_label_spot, line_layouts

pytest.importorskip("manifold3d", reason="labels need manifold3d (pip install manifold3d)")


def bar(x: float, y: float, z: float = 5.0, pitch: float = 1.0):
    """A box subdivided into about ``pitch`` mm triangles; its bottom (-z) is the inner side."""
    m = trimesh.creation.box(extents=(x, y, z))
    m = m.subdivide_to_size(pitch)
    v, f = np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return v, f, n[:, 2] < -0.5 * np.linalg.norm(n, axis=1)


def test_long_labels_break_after_dashes_into_even_lines():
    assert line_layouts("7") == ["7"]
    assert line_layouts("12-13-17") == ["12-13-17", "12-\n13-17", "12-\n13-\n17"]
    three = line_layouts("1-4-6-7-12-15-25-27")[-1].split("\n")
    assert len(three) == 3 and "".join(three) == "1-4-6-7-12-15-25-27"
    assert max(map(len, three)) <= 8


def test_the_label_reads_along_a_long_inner_face():
    v, f, inner = bar(40.0, 8.0)
    spot = find_label_spot(v, f, "12-13-17", inner)
    assert spot.text == "12-13-17" and spot.height == 4.0  # one line, the largest height: 24 x 4 mm
    assert spot.normal == pytest.approx((0, 0, -1), abs=1e-6)
    assert abs(spot.up[0]) < 1e-3  # reading along x, the bar's length
    V, F = emboss.deboss(v, f, spot.text, spot.point, spot.normal, spot.up, height=spot.height, depth=0.3,
                         follow=True)
    assert trimesh.Trimesh(V, F).is_watertight


def test_a_short_face_takes_the_label_on_three_lines():
    v, f, inner = bar(11.0, 11.0)  # two lines need 11.2 x 6.6 mm at 3 mm, three lines 6.2 x 10.2
    spot = find_label_spot(v, f, "12-13-17", inner)
    assert spot.text == "12-\n13-\n17" and spot.height == 3.0


def test_no_room_and_no_inner_side_are_reported():
    v, f, inner = bar(5.0, 5.0)
    with pytest.raises(TesseraError, match="carries the label '12-13-17'"):
        find_label_spot(v, f, "12-13-17", inner)
    with pytest.raises(TesseraError, match="no inner face"):
        find_label_spot(v, f, "7", np.zeros(len(f), dtype=bool))
