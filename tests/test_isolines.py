"""Exact isoline splitting: conforming, orientation kept, faces on one side, crossing on the level."""

import numpy as np
import trimesh

from core.isolines import isoline_segments, split_by_level, turning_per_length
from core.models import icosphere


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
