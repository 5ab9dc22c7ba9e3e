"""Number labels as geometry (core.fabrication.emboss): stroke font, text solids, deboss and emboss."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from core.fabrication import emboss
from core.errors import ParameterError, TesseraError

m3d = pytest.importorskip("manifold3d", reason="embossed labels need manifold3d (pip install manifold3d)")

UP = (0.0, 1.0, 0.0)


def box(x: float = 40.0, y: float = 20.0, z: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.box(extents=(x, y, z))
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def solid(v: np.ndarray, f: np.ndarray):
    man = m3d.Manifold(m3d.Mesh64(vert_properties=np.array(v, dtype=np.float64),
                                  tri_verts=np.array(f, dtype=np.uint64)))
    assert man.status() == m3d.Error.NoError
    return man


# ----------------------------------------------------------------------------- font and text solids
def test_every_glyph_is_drawn():
    for ch in emboss.FONT:
        if ch == " ":
            continue
        area = emboss.text_outline(ch).area()
        assert area > 0.9, ch  # at least one 0.6 mm stroke 1.5 mm long


def test_text_solid_is_centred_and_as_deep_as_asked():
    s = emboss.text_solid("12-13", height=4.0, line_width=0.6, depth=0.4)
    assert s.status() == m3d.Error.NoError
    x0, y0, z0, x1, y1, z1 = s.bounding_box()
    assert (z0, z1) == pytest.approx((0.0, 0.4), abs=1e-5)
    assert x0 == pytest.approx(-x1, abs=1e-5) and y0 == pytest.approx(-y1, abs=1e-5)
    w, h = emboss.text_size("12-13")
    assert x1 - x0 == pytest.approx(w, rel=0.01) and y1 - y0 == pytest.approx(h, rel=0.01)
    assert s.volume() == pytest.approx(emboss.text_outline("12-13").area() * 0.4, rel=1e-6)


def test_strokes_are_at_least_the_line_width():
    # a single vertical stroke: its outline is at least line_width across everywhere
    segs = emboss.text_segments("1", 4.0, 0.5)
    assert len(segs) == 3
    outline = emboss.text_outline("-", 4.0, 0.5)
    x0, y0, x1, y1 = outline.bounds()
    assert y1 - y0 >= 0.5 - 1e-9


def test_printability_limits_are_enforced():
    with pytest.raises(ParameterError, match="line_width"):
        emboss.text_solid("1", line_width=0.4)
    with pytest.raises(ParameterError, match="height"):
        emboss.text_solid("1", height=2.5)
    with pytest.raises(ParameterError, match="5 x line_width"):
        emboss.text_solid("1", height=3.0, line_width=0.8)
    with pytest.raises(ParameterError, match="depth"):
        emboss.text_solid("1", depth=0.0)
    with pytest.raises(ParameterError, match="no glyph"):
        emboss.text_solid("1+2")


def test_fit_text_height():
    assert emboss.fit_text_height("12", 20.0, 10.0) == 4.0
    h = emboss.fit_text_height("12-13-17", 20.0, 10.0)
    assert emboss.MIN_HEIGHT <= h < 4.0
    assert emboss.text_size("12-13-17", h)[0] <= 20.0 + 1e-6
    assert emboss.text_size("12-13-17", h + 0.05)[0] > 20.0
    with pytest.raises(TesseraError, match="needs at least"):
        emboss.fit_text_height("12-13-17", 10.0, 10.0)


# ----------------------------------------------------------------------------- deboss / emboss
@pytest.mark.parametrize("text", ["12", "80", "12-13-17"])
def test_deboss_cuts_text_area_times_depth(text):
    v, f = box()
    before = solid(v, f)
    V, F = emboss.deboss(v, f, text, (0, 0, 5), (0, 0, 1), UP)
    after = solid(V, F)
    assert after.genus() == 0 and len(after.decompose()) == 1
    expected = emboss.text_outline(text).area() * emboss.DEFAULT_DEPTH
    assert before.volume() - after.volume() == pytest.approx(expected, rel=0.15)
    assert before.volume() - after.volume() == pytest.approx(expected, rel=1e-4)  # exact on a flat face
    # the cut is on the top face, 0.4 mm deep, and nowhere else
    assert V[:, 2].max() == pytest.approx(5.0) and V[:, 2].min() == pytest.approx(-5.0)
    assert set(np.round(np.unique(V[:, 2]), 6)) == {-5.0, 4.6, 5.0}


def test_emboss_raises_text_area_times_depth():
    v, f = box()
    V, F = emboss.emboss(v, f, "47", (0, 0, 5), (0, 0, 1), UP, depth=0.3)
    after = solid(V, F)
    assert after.genus() == 0 and len(after.decompose()) == 1
    expected = emboss.text_outline("47").area() * 0.3
    assert after.volume() - 8000.0 == pytest.approx(expected, rel=1e-4)
    assert V[:, 2].max() == pytest.approx(5.3)


def test_deboss_on_a_side_face_with_any_up():
    v, f = box()
    V, F = emboss.deboss(v, f, "5", (20, 0, 0), (1, 0, 0), (0, 0, 1))
    after = solid(V, F)
    assert 8000.0 - after.volume() == pytest.approx(emboss.text_outline("5").area() * 0.4, rel=1e-4)
    assert V[:, 0].min() == pytest.approx(-20.0) and np.isclose(V[:, 0], 19.6).any()


def test_text_running_off_the_face_is_refused():
    v, f = box(20.0, 10.0, 10.0)
    with pytest.raises(TesseraError, match="runs off the face"):
        emboss.deboss(v, f, "12-13-17", (0, 0, 5), (0, 0, 1), UP)
    with pytest.raises(TesseraError, match="runs off the face"):
        emboss.deboss(v, f, "12", (8.5, 0, 5), (0, 0, 1), UP)  # near the edge
    fit = emboss.surface_fit(v, f, "12", (8.5, 0, 5), (0, 0, 1), UP)
    assert not fit.ok and 0 < fit.covered < 1


def test_curved_surface_is_measured():
    s = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    top = v[np.argmax(v[:, 2])]
    fit = emboss.surface_fit(v, f, "88", top, (0, 0, 1), UP)
    w, h = emboss.text_size("88")
    sagitta = 10.0 - np.sqrt(10.0**2 - (w / 2) ** 2 - (h / 2) ** 2)  # sphere drop at the footprint corner
    assert fit.flatness == pytest.approx(sagitta, rel=0.1)
    with pytest.raises(TesseraError, match="not flat"):
        emboss.deboss(v, f, "88", top, (0, 0, 1), UP)


def test_gently_curved_surface_accepts_and_removes_the_measured_volume():
    s = trimesh.creation.icosphere(subdivisions=5, radius=60.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    top = v[np.argmax(v[:, 2])]
    before = solid(v, f)
    fit = emboss.surface_fit(v, f, "3", top, (0, 0, 1), UP)
    assert fit.ok and 0 < fit.flatness <= 0.2
    V, F = emboss.deboss(v, f, "3", top, (0, 0, 1), UP)
    after = solid(V, F)
    area = emboss.text_outline("3").area()
    removed = before.volume() - after.volume()
    # the floor is flat: between depth and depth + flatness deep
    assert area * 0.4 * 0.99 <= removed <= area * (0.4 + fit.flatness) * 1.01


def test_thin_wall_is_refused():
    v, f = box(40.0, 20.0, 0.8)
    with pytest.raises(TesseraError, match="far side"):
        emboss.deboss(v, f, "12", (0, 0, 0.4), (0, 0, 1), UP)  # needs 0.4 + 0.5 mm
    V, F = emboss.deboss(v, f, "12", (0, 0, 0.4), (0, 0, 1), UP, depth=0.3, min_wall=0.4)
    assert solid(V, F).genus() == 0


def test_open_mesh_is_refused():
    v, f = box()
    with pytest.raises(TesseraError, match="closed manifold"):
        emboss.deboss(v, f[:-2], "1", (0, 0, 5), (0, 0, 1), UP)


def test_bad_frame_is_refused():
    v, f = box()
    with pytest.raises(ParameterError, match="parallel"):
        emboss.deboss(v, f, "1", (0, 0, 5), (0, 0, 1), (0, 0, 2))


# ----------------------------------------------------------------------------- several lines, curved faces
def test_lines_stack_top_first_and_centred():
    w1, h1 = emboss.text_size("12-13-", 3.0)
    w2, h2 = emboss.text_size("12-13-\n17", 3.0)
    assert w2 == pytest.approx(w1) and h2 == pytest.approx(2 * h1 + emboss._gap(3.0, 0.6))
    segs = emboss.text_segments("12-13-\n17", 3.0)
    low = segs[segs.reshape(len(segs), -1)[:, 1::2].max(1) < 0]  # the second line's strokes
    assert len(low) and low[..., 0].mean() == pytest.approx(0.0, abs=0.35)  # centred under the first


def stl_round_trip(v, f) -> trimesh.Trimesh:
    import io
    data = trimesh.Trimesh(v, f, process=False).export(file_type="stl")
    return trimesh.load(io.BytesIO(data), file_type="stl")


def test_relief_follows_a_curved_face_at_constant_depth():
    s = trimesh.creation.icosphere(subdivisions=5, radius=10.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    top = v[np.argmax(v[:, 2])]
    with pytest.raises(TesseraError, match="not flat"):  # a flat floor would be 0.4 to 1 mm deep
        emboss.deboss(v, f, "88", top, (0, 0, 1), UP)
    before = solid(v, f).volume()
    for text in ("88", "12-\n17"):
        V, F = emboss.deboss(v, f, text, top, (0, 0, 1), UP, height=3.0, follow=True)
        removed = before - solid(V, F).volume()
        assert removed == pytest.approx(emboss.text_outline(text, 3.0).area() * 0.4, rel=0.03), text
        assert stl_round_trip(V, F).is_watertight, text
        # the floor lies depth under the sphere everywhere: no new vertex deeper than r - depth
        r = np.linalg.norm(V, axis=1)
        assert r.min() == pytest.approx(10.0 - 0.4, abs=0.02)
    V, F = emboss.emboss(v, f, "88", top, (0, 0, 1), UP, follow=True)
    added = solid(V, F).volume() - before
    assert added == pytest.approx(emboss.text_outline("88").area() * 0.4, rel=0.03)
    assert np.linalg.norm(V, axis=1).max() == pytest.approx(10.4, abs=0.02)


def test_relief_following_the_surface_refuses_steep_faces_and_thin_walls():
    s = trimesh.creation.icosphere(subdivisions=5, radius=10.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    top = v[np.argmax(v[:, 2])]
    with pytest.raises(TesseraError, match="too steep"):
        emboss.deboss(v, f, "12-13-\n17", top, (0, 0, 1), UP, height=3.0, follow=True)
    fit = emboss.surface_fit(v, f, "12-13-\n17", top, (0, 0, 1), UP, height=3.0, follow=True)
    assert fit.tilt > emboss.MAX_TILT and not fit.ok
    bv, bf = box(40.0, 20.0, 0.8)
    with pytest.raises(TesseraError, match="far side"):
        emboss.deboss(bv, bf, "12", (0, 0, 0.4), (0, 0, 1), UP, follow=True)
