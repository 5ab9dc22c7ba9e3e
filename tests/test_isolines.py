"""Exact isoline splitting: conforming, orientation kept, faces on one side, crossing on the level."""

import numpy as np
import trimesh

from core.geometry.isolines import isoline_segments, split_by_level, turning_per_length
from core.mesh.models import icosphere


def _sphere():
    v, f = icosphere(3)
    return v, f


def test_split_is_conforming_and_keeps_area_and_orientation():
    v, f = _sphere()
    field = v[:, 2] + 0.3 * v[:, 0]
    s = split_by_level(v, f, field, level=5.0)
    m = trimesh.Trimesh(s.vertices, s.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent
    assert np.isclose(m.area, trimesh.Trimesh(v, f, process=False).area)
    assert np.isclose(m.volume, trimesh.Trimesh(v, f, process=False).volume)
    # every face on one side; new vertices lie exactly on the level
    fs = s.interpolate(field)
    assert np.allclose(fs[len(v):], 5.0, atol=1e-9)
    centre = fs[s.faces].mean(axis=1)
    assert np.all((centre > 5.0) == s.above)


def test_isoline_of_a_plane_is_a_smooth_circle():
    v, f = _sphere()
    seg = isoline_segments(v, f, v[:, 2], level=1.0)  # off the vertices of the equator
    assert len(seg) > 20
    assert np.allclose(seg[..., 2], 1.0, atol=1e-9)
    # a circle of radius ~50 mm turns 2 pi over its length
    length = np.linalg.norm(seg[:, 0] - seg[:, 1], axis=1).sum()
    assert abs(turning_per_length(seg) - 2 * np.pi / length) < 0.02


def test_split_components_above_and_below():
    v, f = _sphere()
    s = split_by_level(v, f, v[:, 2], level=10.0)
    above = trimesh.Trimesh(s.vertices, s.faces[s.above], process=False)
    below = trimesh.Trimesh(s.vertices, s.faces[~s.above], process=False)
    assert len(above.split(only_watertight=False)) == 1
    assert len(below.split(only_watertight=False)) == 1
    assert np.isclose(above.area + below.area, trimesh.Trimesh(v, f, process=False).area)


def test_exact_crossings_lie_on_a_curved_level_and_kept_roots_change_nothing():
    """The cut along a function that bends within an edge (the distance to a point off the
    sphere) puts every new vertex on its level to 1e-9 mm, where the linear crossing misses it;
    roots passed in as known are kept, so a second split with all of them known is identical,
    and with half of them known the others are found again the same."""
    v, f = _sphere()
    centre = np.array([30.0, 10.0, 60.0])
    level = 60.0

    def exact(points, edges):
        return np.linalg.norm(points - centre, axis=1)

    field = exact(v, None)
    linear = split_by_level(v, f, field, level)
    s = split_by_level(v, f, field, level, exact=exact)
    new = s.vertices[len(v):]
    assert len(new) > 50
    assert np.abs(exact(new, None) - level).max() < 1e-9
    assert np.abs(exact(linear.vertices[len(v):], None) - level).max() > 1e-3  # the linear crossing is off
    again = split_by_level(v, f, field, level, exact=lambda p, e: np.full(len(p), np.nan),
                           known=(s.parents, s.weights))       # nothing left to search
    assert np.array_equal(again.vertices, s.vertices) and np.array_equal(again.faces, s.faces)
    half = np.arange(len(s.parents)) % 2 == 0
    mixed = split_by_level(v, f, field, level, exact=exact, known=(s.parents[half], s.weights[half]))
    assert np.allclose(mixed.vertices, s.vertices, atol=1e-9, rtol=0)


def test_a_layouts_open_boundary_follows_its_cuts():
    """An open surface (a sphere less a cap) cut at two offsets: the open boundary each cut
    layout carries is the boundary its faces have, halves of crossed hole edges included."""
    from core.decomposition.inlay import _split_open
    from core.geometry.solids import boundary_edges

    v, f = _sphere()
    f = f[v[f].mean(axis=1)[:, 2] < 35.0]                     # a hole at the top
    keys = lambda e: {tuple(x) for x in np.sort(e, axis=1)}   # noqa: E731
    open_edges = np.sort(boundary_edges(f), axis=1)
    verts, faces = v, f
    counts = [len(open_edges)]
    for level in (20.0, 36.0):                                 # the second level crosses the hole's rim edges
        s = split_by_level(verts, faces, verts[:, 2], level)
        open_edges = _split_open(open_edges, s.parents, len(verts))
        verts, faces = s.vertices, s.faces
        assert keys(open_edges) == keys(boundary_edges(faces))
        counts.append(len(open_edges))
    assert counts[1] == counts[0] < counts[2]
