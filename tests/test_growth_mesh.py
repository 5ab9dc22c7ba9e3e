"""The uniform growth mesh (core.mesh.growth_mesh): closest points, the barycentric transfer,
the remesh, and growth on it carried back to the mesh (steps, accuracy, one piece per cell)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

from conftest import model_path
from core.errors import GrowthStalled
from core.fields import FieldState, GrowthParams, Pins, get_backend, grow_fields
from core.geometry.distance import closest_points, triangle_distance
from core.mesh import growth_mesh as gm
from core.mesh.intake import load_mesh, rescale
from core.mesh.models import icosphere
from core.mesh.refine import refine_long_edges
from core.tessellation import topology
from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

gpytoolbox = pytest.importorskip("gpytoolbox")   # the optional remesher ('pip install gpytoolbox')


def test_closest_points_match_the_exact_distance():
    rng = np.random.default_rng(1)
    a, b, c = (rng.normal(size=(4000, 3)) for _ in range(3))
    p = rng.normal(size=(4000, 3)) * 2.0
    d2, w = closest_points(p, a, b, c)
    np.testing.assert_allclose(np.sqrt(d2), triangle_distance(p, a, b, c), rtol=1e-9, atol=1e-12)
    assert (w >= -1e-12).all() and np.allclose(w.sum(axis=1), 1.0)
    q = w[:, :1] * a + w[:, 1:2] * b + w[:, 2:] * c
    np.testing.assert_allclose(np.linalg.norm(p - q, axis=1) ** 2, d2, rtol=1e-9, atol=1e-12)


def test_barycentric_transfer_interpolates_on_the_surface():
    v, f = icosphere(4)
    fine_v, fine_f = refine_long_edges(v * 50.0, f, 0.5 * np.mean(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1)) * 50)
    B = gm.barycentric_transfer(v * 50.0, f, fine_v)
    assert B.shape == (len(fine_v), len(v)) and (B.data >= 0).all()
    np.testing.assert_allclose(np.asarray(B.sum(axis=1)).ravel(), 1.0)
    # the refined mesh's vertices lie on the coarse one's edges: linear data comes back exactly
    np.testing.assert_allclose(B @ (v * 50.0), fine_v, atol=1e-9)


def test_boundary_only_refinement_splits_the_rim_alone():
    grid = trimesh.creation.box().subdivide()   # a closed box, then opened: drop the top faces
    keep = grid.triangles_center[:, 2] < 0.49
    v, f = grid.vertices, grid.faces[keep]
    rim_before = gm.boundary_vertices(len(v), f).sum()
    v2, f2 = refine_long_edges(v, f, 0.2, boundary_only=True)
    assert gm.boundary_vertices(len(v2), f2).sum() > rim_before
    interior = ~gm.boundary_vertices(len(v2), f2)
    assert interior[len(v):].sum() == 0, "new vertices only on the rim"
    assert np.isclose(gm.surface_area(v2, f2), gm.surface_area(v, f))


def test_field_state_from_sparse_keeps_the_largest_and_a_partition_of_unity():
    phi = sp.csr_matrix(np.array([[0.5, 0.0, 0.2, 0.0], [0.3, 1.0, 0.2, 0.0], [0.2, 0.0, 0.1, 0.0]]))
    st = FieldState.from_sparse(phi, slots=2)
    assert st.ids.tolist() == [[0, 1], [1, -1], [0, 1], [-1, -1]]
    np.testing.assert_allclose(st.base + st.vals.sum(axis=1), 1.0)
    np.testing.assert_allclose(st.base, [0.2, 0.0, 0.6, 1.0])


def _uv_sphere(radius: float = 50.0):
    """A UV sphere: slivers at the poles, edges from a tenth to twice their mean."""
    m = trimesh.creation.uv_sphere(radius=radius, count=[64, 128])
    m.merge_vertices()
    return np.asarray(m.vertices), np.asarray(m.faces)


def _spherical_accuracy(vertices, labels, seeds) -> float:
    """Share of vertices given the cell whose seed is nearest by angle (the exact Voronoi)."""
    u = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    s = u[seeds]
    return float(np.mean(np.argmax(u @ s.T, axis=1) == labels))


def test_growth_on_a_uniform_mesh_takes_an_icospheres_steps_where_the_mesh_itself_stalls():
    v, f = _uv_sphere()
    ctx = MeshContext(v, f)
    assert ctx.edge_irregularity > gm.IRREGULAR_EDGES
    backend = get_backend("numpy")
    uni = tessellate(ctx, TessellationOptions(cells=20, seed=2, growth_mesh="uniform", backend="numpy"), backend)
    auto = tessellate(ctx, TessellationOptions(cells=20, seed=2, backend="numpy"), backend)
    assert uni.growth_mesh["kind"] == "uniform" and auto.growth_mesh["kind"] == "uniform"
    np.testing.assert_array_equal(auto.labels, uni.labels)
    # on the UV sphere itself the poles' slivers hold the fronts back: three times the steps the
    # uniform mesh took do not finish; the tessellation then starts again from a warm Voronoi
    # state, and says so
    stalled = tessellate(MeshContext(v, f, GrowthParams(max_steps=3 * uni.steps)),
                         TessellationOptions(cells=20, seed=2, growth_mesh="input", backend="numpy"), backend)
    assert stalled.growth_mesh["start"] == "voronoi" and "stalled" in stalled.growth_mesh["note_start"]
    assert stalled.steps < 3 * uni.steps and (stalled.labels >= 0).all()
    with pytest.raises(GrowthStalled, match="did not converge"):   # growth itself still says it stalled
        slow = MeshContext(v, f, GrowthParams(max_steps=3 * uni.steps))
        grow_fields(backend, slow.problem, FieldState.empty(len(slow.vertices), slow.params.slots),
                    Pins.from_seeds(stalled.seeds))
    # the yardstick: an icosphere with about as many vertices as the growth mesh, as many cells
    n = uni.growth_mesh["vertices"]
    level = int(round(np.log((n - 2) / 10) / np.log(4)))
    iv, jf = icosphere(level)
    ico = tessellate(MeshContext(iv * 50.0, jf), TessellationOptions(cells=20, seed=2, backend="numpy"), backend)
    assert uni.steps <= 2 * ico.steps, (uni.steps, ico.steps)
    # the cells come back to the mesh itself, each one piece, matching the exact Voronoi
    assert len(uni.labels) == len(ctx.vertices) and (uni.labels >= 0).all()
    assert (uni.cell_pieces() == 1).all() and (uni.cell_pieces(on_input=True) == 1).all()
    accuracy = _spherical_accuracy(ctx.vertices, uni.labels, uni.seeds)
    ico_accuracy = _spherical_accuracy(iv, ico.labels, ico.seeds)
    assert accuracy >= ico_accuracy - 0.02, (accuracy, ico_accuracy)
    # the carried state is a partition of unity with each seed in its own cell
    st = uni.state
    np.testing.assert_allclose(st.base + st.vals.sum(axis=1), 1.0, atol=1e-9)
    assert (st.ids[uni.seeds, 0] == np.arange(20)).all()
    s = uni.summary()
    assert s["growth_mesh"]["kind"] == "uniform" and s["growth_vertices"] == n


def test_a_scanned_mesh_grows_in_fewer_steps_on_a_uniform_mesh():
    mesh = rescale(load_mesh(model_path("spot")), 150.0)
    ctx = MeshContext(mesh.vertices, mesh.faces)
    backend = get_backend("numpy")
    auto = tessellate(ctx, TessellationOptions(cells=30, backend="numpy", growth_mesh="uniform"), backend)
    inp = tessellate(ctx, TessellationOptions(cells=30, backend="numpy", growth_mesh="input"), backend)
    assert auto.growth_mesh["kind"] == "uniform", auto.growth_mesh
    assert auto.steps * 2 < inp.steps, (auto.steps, inp.steps)
    assert (auto.cell_pieces(on_input=True) == 1).all()
    assert topology.cell_adjacency(auto.phi, auto.labels, ctx.faces, ctx.edges).shape[0] >= 30


def test_without_the_remesher_growth_runs_on_the_mesh_and_says_why(monkeypatch, caplog):
    def no_remesher(*args, **kwargs):
        raise ImportError("gpytoolbox")

    monkeypatch.setattr(gm, "remesh", no_remesher)
    v, f = icosphere(3)
    options = TessellationOptions(cells=10, backend="numpy", growth_mesh="uniform")
    with caplog.at_level(logging.WARNING, logger="tessera"):
        tess = tessellate(MeshContext(v * 50.0, f), options, get_backend("numpy"))
    assert tess.growth_mesh["kind"] == "input" and "gpytoolbox" in tess.growth_mesh["note"]
    assert any("gpytoolbox" in r.getMessage() for r in caplog.records)


def test_a_remesh_that_changes_the_surface_is_refused():
    v, f = _uv_sphere()
    ok, why = gm.uniform_mesh(v, f, 10, v)
    assert ok is not None and why == ""
    area = gm.surface_area(ok.vertices, ok.faces)
    assert abs(area / gm.surface_area(v, f) - 1) < gm.AREA_TOLERANCE
    # two spheres far apart: the pieces are counted, and kept
    two_v, two_f = np.r_[v, v + 500.0], np.r_[f, f + len(v)]
    both, why = gm.uniform_mesh(two_v, two_f, 20, two_v)
    assert both is not None and gm._pieces(len(both.vertices), both.faces) == 2, why


def test_seeds_closer_than_an_edge_of_the_remesh_get_distinct_vertices():
    from core.tessellation.tessellate import _nearest_distinct

    v, _ = icosphere(2)
    points = np.r_[v[:5], v[:5] + 1e-6, v[:1] - 1e-6]
    out = _nearest_distinct(v, points)
    assert len(np.unique(out)) == len(points)
    np.testing.assert_array_equal(out[:5], np.arange(5))
    # the stand-ins are the nearest free vertices: neighbours of the taken one
    d = np.linalg.norm(v[out[5:]] - points[5:], axis=1)
    assert d.max() < 2.5 * np.linalg.norm(v[0] - v[1]) + 1e-9


def test_a_voronoi_warm_start_relaxes_in_a_few_steps_to_cells_as_accurate_as_growth():
    v, f = icosphere(5)
    ctx = MeshContext(v * 50.0, f)
    backend = get_backend("numpy")
    cold = tessellate(ctx, TessellationOptions(cells=40, seed=1, backend="numpy"), backend)
    warm = tessellate(ctx, TessellationOptions(cells=40, seed=1, backend="numpy", start="voronoi"), backend)
    np.testing.assert_array_equal(cold.seeds, warm.seeds)
    assert warm.steps * 10 <= cold.steps, (warm.steps, cold.steps)
    assert (warm.cell_pieces() == 1).all() and (warm.labels >= 0).all()
    acc_cold = _spherical_accuracy(ctx.vertices, cold.labels, cold.seeds)
    acc_warm = _spherical_accuracy(ctx.vertices, warm.labels, warm.seeds)
    assert acc_warm >= acc_cold - 0.005, (acc_warm, acc_cold)
    # borders are neutral in the layered-field model: the two agree up to the growth's own error
    assert np.mean(warm.labels == cold.labels) >= 0.95
    st = warm.state
    np.testing.assert_allclose(st.base + st.vals.sum(axis=1), 1.0, atol=1e-9)


def test_a_warm_start_on_a_uniform_mesh_of_a_scan():
    mesh = rescale(load_mesh(model_path("spot")), 150.0)
    ctx = MeshContext(mesh.vertices, mesh.faces)
    warm = tessellate(ctx, TessellationOptions(cells=30, backend="numpy", growth_mesh="uniform", start="voronoi"),
                      get_backend("numpy"))
    assert warm.growth_mesh["kind"] == "uniform" and warm.steps <= 60
    assert (warm.cell_pieces(on_input=True) == 1).all() and (warm.labels >= 0).all()
