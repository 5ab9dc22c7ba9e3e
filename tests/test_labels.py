"""Spectral assembly labels (core.fabrication.labels): Fiedler vector, orders, wavefront, label text."""

from __future__ import annotations

import sys
from functools import lru_cache

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
import trimesh
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from core.fabrication import labels
from core.tessellation import topology
from core.mesh import operators as ops
from core.errors import ParameterError, TesseraError

pytest.importorskip("pyamg", reason="the Fiedler vector needs pyamg (pip install pyamg)")


@lru_cache(maxsize=None)
def long_box(max_edge: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """A 100 x 10 x 10 mm box, subdivided so the AMG path runs (> DENSE_LIMIT vertices)."""
    m = trimesh.creation.box(extents=(100.0, 10.0, 10.0))
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=max_edge)
    m = trimesh.Trimesh(v, f)  # merges the duplicated vertices
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


@lru_cache(maxsize=None)
def long_cylinder() -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of radius 10 mm along z, 200 mm long, edges of about 4 mm."""
    m = trimesh.creation.cylinder(radius=10.0, height=200.0, sections=16)
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=4.0)
    m = trimesh.Trimesh(v, f)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


# ----------------------------------------------------------------------------- Laplacian
@pytest.mark.parametrize("kind", ["graph", "cotan"])
def test_laplacian_is_symmetric_psd_with_constant_kernel(kind):
    v, f = long_box()
    L = labels.mesh_laplacian(v, f, kind)
    assert L.shape == (len(v), len(v))
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(L @ np.ones(len(v))).max() < 1e-9
    x = np.random.default_rng(1).standard_normal(len(v))
    assert x @ (L @ x) > 0


def test_graph_laplacian_counts_each_edge_once():
    v, f = long_box()
    L = labels.mesh_laplacian(v, f, "graph")
    edges = ops.edges_unique(f)
    assert L.nnz == len(v) + 2 * len(edges)
    assert np.allclose(L.diagonal(), np.bincount(edges.ravel(), minlength=len(v)))
    assert set(np.unique(L.data)) <= set(range(-1, 100))


def test_graph_laplacian_is_degree_minus_adjacency():
    v, f = long_cylinder()
    L = labels.mesh_laplacian(v, f, "graph")
    W = labels.mesh_adjacency(len(v), f)
    assert L.has_sorted_indices
    assert abs(L - ops.stiffness(W)).max() == 0
    # a degenerate face adds no self-loop and no new edge
    Ld = labels.mesh_laplacian(v, np.vstack([f, [[f[0, 0], f[0, 0], f[0, 1]]]]), "graph")
    assert abs(Ld - L).max() == 0


def test_unknown_laplacian_kind_is_refused():
    v, f = long_box()
    with pytest.raises(ParameterError, match="graph, cotan"):
        labels.mesh_laplacian(v, f, "umbrella")


# ----------------------------------------------------------------------------- Fiedler vector
@pytest.mark.parametrize("kind", ["graph", "cotan"])
def test_fiedler_follows_the_long_axis_of_a_box(kind):
    v, f = long_box()
    assert len(v) > labels.DENSE_LIMIT  # the AMG + LOBPCG path
    res = labels.fiedler(v, f, kind=kind)
    assert res.converged and res.residual <= labels.DEFAULT_TOL and res.iterations > 0
    rho = spearmanr(res.values, v[:, 0])[0]
    assert abs(rho) > 0.99, rho


@pytest.mark.parametrize("kind", ["graph", "cotan"])
def test_fiedler_follows_the_axis_of_a_cylinder(kind):
    v, f = long_cylinder()
    x = labels.fiedler_vector(v, f, kind=kind)
    assert abs(spearmanr(x, v[:, 2])[0]) > 0.99


def test_fiedler_is_orthogonal_to_constants_and_normalised():
    v, f = long_box()
    x = labels.fiedler_vector(v, f)
    assert abs(x.sum()) < 1e-8 * np.sqrt(len(x))
    assert np.linalg.norm(x) == pytest.approx(1.0)
    mass = ops.lumped_mass(v, f)
    mass = mass / mass.mean()
    y = labels.fiedler_vector(v, f, kind="cotan")
    assert abs(mass @ y) < 1e-8 * np.sqrt(len(y))  # B-orthogonal for the generalised problem
    assert y @ (mass * y) == pytest.approx(1.0)


def test_fiedler_matches_a_dense_solve():
    v, f = long_box(max_edge=6.0)
    assert len(v) > labels.DENSE_LIMIT
    L = labels.mesh_laplacian(v, f).toarray()
    lam, vec = scipy.linalg.eigh(L, subset_by_index=[0, 1])
    res = labels.fiedler(v, f, tol=1e-6)
    assert res.eigenvalue == pytest.approx(lam[1], rel=1e-6)
    assert abs(np.corrcoef(res.values, vec[:, 1])[0, 1]) > 0.99999


def test_fiedler_is_deterministic_and_sign_fixed():
    v, f = long_box()
    a = labels.fiedler_vector(v, f)
    b = labels.fiedler_vector(v, f)
    assert np.array_equal(a, b)
    # negative at the first vertex of large magnitude, whatever the solver returned
    big = np.flatnonzero(np.abs(a) >= 0.5 * np.abs(a).max())[0]
    assert a[big] < 0


def test_small_mesh_uses_the_dense_solver():
    m = trimesh.creation.icosphere(subdivisions=2)  # 162 vertices
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    res = labels.fiedler(v, f)
    assert res.iterations == 0 and res.residual < 1e-8
    L = labels.mesh_laplacian(v, f)
    assert np.linalg.norm(L @ res.values - res.eigenvalue * res.values) < 1e-8


def test_components_are_ordered_one_after_another_by_size():
    big_v, big_f = long_box()
    small = trimesh.creation.icosphere(subdivisions=1, radius=3.0)
    v = np.vstack([np.asarray(small.vertices) + (0, 50, 0), big_v])
    f = np.vstack([np.asarray(small.faces), big_f + len(small.vertices)])
    res = labels.fiedler(v, f)
    assert res.components == 2
    ns = len(small.vertices)
    assert np.all((res.values[ns:] >= 0) & (res.values[ns:] <= 0.5))  # the larger component first
    assert np.all((res.values[:ns] >= 1) & (res.values[:ns] <= 1.5))
    assert abs(spearmanr(res.values[ns:], big_v[:, 0])[0]) > 0.99


def test_missing_pyamg_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyamg", None)  # import pyamg now raises ImportError
    v, f = long_box()
    with pytest.raises(TesseraError, match="pip install pyamg"):
        labels.fiedler_vector(v, f)


def test_bad_parameters_are_refused():
    v, f = long_box()
    with pytest.raises(ParameterError, match="tol"):
        labels.fiedler(v, f, tol=0.0)
    with pytest.raises(ParameterError, match="only"):
        labels.fiedler(v[:10], f)


# ----------------------------------------------------------------------------- numbers and orders
def test_spectral_order_and_shell_numbers():
    values = np.array([0.3, -1.0, 0.3, 2.0, 0.0])
    order = labels.spectral_order(values)
    assert order.tolist() == [1, 4, 0, 2, 3]  # ties keep index order
    values_at = np.array([5.0, 1.0, 3.0, 2.0, 4.0, 0.0])
    numbers = labels.shell_numbers(values_at, np.array([0, 2, 5, 1]))
    assert numbers.tolist() == [4, 3, 1, 2]
    assert sorted(numbers.tolist()) == [1, 2, 3, 4]
    with pytest.raises(ParameterError, match="out of range"):
        labels.shell_numbers(values_at, np.array([0, 6]))


def test_numbers_follow_the_shape():
    v, f = long_cylinder()
    x = labels.fiedler_vector(v, f)
    seeds = np.random.default_rng(3).choice(len(v), 30, replace=False)
    numbers = labels.shell_numbers(x, seeds)
    z = v[seeds, 2]
    assert abs(spearmanr(numbers, z)[0]) > 0.99


# ----------------------------------------------------------------------------- wavefront
def path_pairs(n: int) -> np.ndarray:
    return np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)


def test_wavefront_of_a_path():
    n = 20
    inc = labels.border_incidence(path_pairs(n), n)
    assert labels.wavefront_of_order(inc, np.arange(n)) == 1
    assert labels.wavefront_of_order(inc, np.arange(n)[::-1]) == 1
    interleaved = np.r_[np.arange(0, n, 2), np.arange(1, n, 2)]
    assert labels.wavefront_of_order(inc, interleaved) == n - 1  # every border open at the middle
    rnd = np.random.default_rng(0).permutation(n)
    assert labels.wavefront_of_order(inc, rnd) > 1


def test_wavefront_definition_on_a_small_matrix():
    # columns active at row i: a nonzero at or before i and one after i
    A = np.array([[1, 1, 0, 0],
                  [0, 1, 1, 0],
                  [1, 0, 0, 1],
                  [0, 0, 1, 1]])
    # row 0: cols 0, 1 -> 2; row 1: cols 0, 2 -> 2 (col 1 ends); row 2: cols 2, 3 -> 2
    assert labels.wavefront(A) == 2
    assert labels.wavefront(sp.csr_matrix(A)) == 2
    assert labels.column_wavefront(A) == labels.wavefront(A.T)
    assert labels.wavefront(np.eye(5)) == 0
    assert labels.wavefront(np.ones((3, 4))) == 4


def test_bandwidth_bounds_the_vertex_wavefront():
    v, f = long_box()
    M = ops.vertex_face_incidence(len(v), f)
    w = labels.wavefront(M)
    bandwidth = int(np.max(f.max(axis=1) - f.min(axis=1)))
    assert 0 < w <= 2 * bandwidth


def test_wavefront_of_order_checks_the_permutation():
    inc = labels.border_incidence(path_pairs(5), 5)
    with pytest.raises(ParameterError, match="permutation"):
        labels.wavefront_of_order(inc, [0, 1, 2, 3, 3])


@lru_cache(maxsize=None)
def cylinder_cells(n_cells: int = 60):
    """Cells on the cylinder: nearest-seed (Euclidean) labels of random seed vertices."""
    v, f = long_cylinder()
    seeds = np.random.default_rng(7).choice(len(v), n_cells, replace=False)
    _, lab = cKDTree(v[seeds]).query(v)
    pairs, _ = topology.border_pairs(lab, ops.edges_unique(f))
    return v, f, seeds, pairs


def test_spectral_order_keeps_the_assembly_front_small():
    v, f, seeds, pairs = cylinder_cells()
    values = labels.seed_values(labels.fiedler_vector(v, f), seeds)
    cmp = labels.compare_orders(pairs, values, seed=0)
    assert cmp.spectral < cmp.random
    assert cmp.spectral <= 2 * cmp.rcm  # as good as reverse Cuthill-McKee, roughly
    assert set(cmp.to_dict()) == {"spectral", "random", "rcm"}


def test_pairs_of_an_adjacency_matrix():
    pairs = path_pairs(6)
    inc = labels.border_incidence(pairs, 6)
    adj = (inc @ inc.T).tocsr()
    assert labels.pairs_of(adj).tolist() == pairs.tolist()


# ----------------------------------------------------------------------------- label text
def test_junction_labels():
    assert labels.junction_label([17, 12, 13]) == "12-13-17"
    assert labels.junction_label(np.array([3, 1])) == "1-3"
    assert labels.junction_label([5, 5, 2]) == "2-5"
    with pytest.raises(ParameterError):
        labels.junction_label([])
    with pytest.raises(ParameterError):
        labels.junction_label([0, 1])
    numbers = np.array([3, 1, 2, 4])
    assert labels.junction_labels([(0, 1, 2), (1, 3, 2)], numbers) == ["1-2-3", "1-2-4"]


def test_bins():
    assert labels.bin_of(1) == "1-10"
    assert labels.bin_of(10) == "1-10"
    assert labels.bin_of(11) == "11-20"
    assert labels.bin_of(137) == "131-140"
    assert labels.bin_of(7, size=5) == "6-10"
    with pytest.raises(ParameterError):
        labels.bin_of(0)
