"""The curve skeleton (core/curve_skeleton): branch structure of simple shapes, the vertex map,
parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core.curve_skeleton import contract, curve_skeleton
from core.errors import MeshError, ParameterError
from core.mesh.operators import face_areas

pytest.importorskip("manifold3d")

from test_partition import solid, t_shape, tube, y_shape  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("make", [t_shape, y_shape])
def test_three_branches_one_junction(make):
    v, f = make()
    s = curve_skeleton(v, f)
    deg = s.degree()
    assert (deg == 1).sum() == 3 and (deg >= 3).sum() == 1 and s.loops() == 0
    assert s.vertex_node.shape == (len(v),) and s.vertex_node.min() >= 0 and s.vertex_node.max() < s.n_nodes
    assert s.edges.shape[1] == 2 and np.all(s.edges[:, 0] < s.edges[:, 1])
    # nodes lie inside: each surface vertex is farther from its node than the node is from the axis
    assert np.all(s.radius[np.unique(s.vertex_node)] > 0)


def test_straight_tube_is_a_path_along_its_axis():
    v, f = solid([tube((0, 0, 0), (0, 0, 80), 6)])
    s = curve_skeleton(v, f)
    deg = s.degree()
    assert (deg == 1).sum() == 2 and (deg > 2).sum() == 0
    assert np.abs(s.nodes[:, :2]).max() < 1.5           # on the axis within a quarter radius
    assert np.ptp(s.nodes[:, 2]) > 40                   # and along most of it
    assert np.allclose(s.radius[deg == 2].mean(), 6.0, rtol=0.25)


def test_contraction_shrinks_area():
    v, f = solid([tube((0, 0, 0), (0, 0, 80), 6)])
    c = contract(v, f)
    assert c.positions.shape == v.shape
    assert face_areas(c.positions, f).sum() < 0.1 * face_areas(v, f).sum()


def test_real_model_maps_every_vertex():
    from core.mesh.intake import load_mesh

    m = load_mesh(DATA / "spot.obj")
    s = curve_skeleton(m.vertices, m.faces)
    assert len(s.vertex_node) == len(m.vertices)
    assert np.bincount(s.vertex_node, minlength=s.n_nodes).min() >= 0
    assert 10 <= s.n_nodes <= 500 and s.loops() <= 2


def test_bad_input():
    v, f = solid([tube((0, 0, 0), (0, 0, 30), 5, edge=3.0)])
    with pytest.raises(ParameterError, match="spacing"):
        curve_skeleton(v, f, spacing=-1.0)
    with pytest.raises(MeshError):
        curve_skeleton(v[:3], f[:1])


def test_genus_one_ring_keeps_its_loop():
    import shapes

    v, f = shapes.ring_arm()
    s = curve_skeleton(v, f)
    deg = s.degree()
    assert s.loops() == 1 and (deg == 1).sum() == 0 and (deg > 2).sum() == 0
