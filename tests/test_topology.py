"""Cell topology: adjacency, junctions, the dual mesh, areas, centroids, connected cells."""

from __future__ import annotations

from collections import Counter
from itertools import combinations

import json

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from conftest import opencl_available, tessellation

SPHERES = [("ico3", 12), ("ico4", 20), ("ico5", 30)]
FAST = "opencl" if opencl_available() else "numpy"

_JUNCTION_MERGE = (
    "BUG: core/tessellation/topology.py junctions() joins faces that share a vertex into one junction, so two "
    "triple points linked by a short border (one mesh edge) become one 4-cell 'junction' whose "
    "diagonal is a real dual edge; that edge then lies in only 1 junction and V - E + F is short "
    "by one per merged pair"
)


def triple_points(labels: np.ndarray, faces: np.ndarray) -> list[tuple[int, int, int]]:
    """The real meeting points of a vertex labelling: for each set of three labels, the connected
    groups of faces whose corners carry exactly those labels (one tuple per group)."""
    fl = np.sort(labels[faces], axis=1)
    multi = np.flatnonzero((fl[:, 0] != fl[:, 1]) & (fl[:, 1] != fl[:, 2]) & (fl[:, 0] >= 0))
    if len(multi) == 0:
        return []
    triples, which = np.unique(fl[multi], axis=0, return_inverse=True)
    which = which.ravel()
    n_v = int(faces.max()) + 1
    out = []
    for t in range(len(triples)):
        sel = faces[multi[which == t]]
        inc = sp.csr_matrix((np.ones(sel.size), (np.repeat(np.arange(len(sel)), 3), sel.ravel())),
                            shape=(len(sel), n_v))
        groups = connected_components(inc @ inc.T, directed=False)[0]
        out += [tuple(int(x) for x in triples[t])] * groups
    return out


def edge_counts(edges: np.ndarray, faces) -> np.ndarray:
    """(k,) number of faces (cell tuples) holding each edge (i, j) as a pair of their cells:
    counted over all pairs of each face, independently of ``DualMesh``'s own count."""
    held = Counter(tuple(sorted((int(a), int(b)))) for f in faces for a, b in combinations(f, 2))
    return np.array([held[(int(i), int(j))] for i, j in edges], dtype=np.int64)


# ---------------------------------------------------------------------------------------------
# adjacency and the dual on a sphere (closed, genus 0)


@pytest.mark.parametrize("model, cells", SPHERES)
def test_sphere_adjacency(model, cells):
    tess = tessellation(model, "numpy", cells)
    adj = tess.adjacency
    assert adj.ndim == 2 and adj.shape[1] == 2 and np.issubdtype(adj.dtype, np.integer)
    assert (adj[:, 0] < adj[:, 1]).all() and adj.min() >= 0 and adj.max() < cells
    assert len(np.unique(adj, axis=0)) == len(adj), "duplicate pairs"
    degree = np.bincount(adj.ravel(), minlength=cells)
    assert degree.min() >= 3, f"cells with fewer than 3 neighbours: {np.flatnonzero(degree < 3)}"
    # on a closed genus-0 surface a tessellation into disks has E <= 3V - 6
    assert len(adj) <= 3 * cells - 6


@pytest.mark.parametrize("model, cells", SPHERES)
def test_sphere_dual_is_manifold(model, cells):
    dual = tessellation(model, "numpy", cells).dual
    assert dual.is_manifold()
    assert len(dual.points) == cells and dual.points.shape == (cells, 3)
    assert all(len(f) >= 3 and list(f) == sorted(set(f)) for f in dual.faces)


@pytest.mark.parametrize("model, cells", SPHERES)
def test_sphere_dual_edges_in_two_junctions(model, cells):
    counts = tessellation(model, "numpy", cells).dual.edge_face_counts()
    assert (counts == 2).all(), f"dual edges per junction count: {np.bincount(counts).tolist()}"


@pytest.mark.parametrize("model, cells", SPHERES)
def test_sphere_dual_euler_characteristic(model, cells):
    dual = tessellation(model, "numpy", cells).dual
    chi = len(dual.points) - len(dual.edges) + len(dual.faces)
    assert chi == 2, f"V - E + F = {cells} - {len(dual.edges)} + {len(dual.faces)} = {chi}"


@pytest.mark.parametrize("model, cells", SPHERES)
def test_sphere_cells_form_a_sphere_with_true_triple_points(model, cells):
    """With every triple point counted on its own the cell complex is a sphere: the labels are
    right, only junctions() miscounts (see the xfail tests above)."""
    tess = tessellation(model, "numpy", cells)
    tp = triple_points(tess.labels, tess.context.faces)
    counts = edge_counts(tess.adjacency, tp)
    assert (counts == 2).all(), np.bincount(counts).tolist()
    assert cells - len(tess.adjacency) + len(tp) == 2


def test_junctions_hand_made_single_triple_point():
    from core.tessellation.topology import junctions

    # a fan of 6 triangles around vertex 0, three cells of two triangles' rim each
    ring = np.arange(1, 7)
    faces = np.stack([np.zeros(6, int), ring, np.roll(ring, -1)], axis=1)
    labels = np.array([0, 0, 0, 1, 1, 2, 2])
    assert junctions(labels, faces) == [(0, 1, 2)]
    assert junctions(np.array([0, 0, 0, 1, 1, 1, 1]), faces) == []


def test_junctions_two_triple_points_across_one_edge():
    from core.tessellation.topology import junctions

    # two triangles on the edge (0, 1); cells 0 and 2 meet across that edge
    faces = np.array([[0, 1, 2], [1, 0, 3]])
    labels = np.array([0, 2, 1, 3])
    assert junctions(labels, faces) == [(0, 1, 2), (0, 2, 3)]


# ---------------------------------------------------------------------------------------------
# genus 1


@pytest.fixture(scope="module")
def ring_arm():
    """The generated genus-1 arm (tests/shapes.py), 50 cells."""
    return tessellation("ring-arm", FAST, 50)


def test_ring_arm_is_genus_one(ring_arm):
    ctx = ring_arm.context
    chi = len(ctx.vertices) - len(ctx.edges) + len(ctx.faces)
    assert chi == 0, "the growth mesh of the ring arm is a torus"
    assert (ring_arm.cell_pieces() == 1).all()


def test_ring_arm_dual_euler_characteristic(ring_arm):
    dual = ring_arm.dual
    chi = len(dual.points) - len(dual.edges) + len(dual.faces)
    assert chi == 0, f"V - E + F = {len(dual.points)} - {len(dual.edges)} + {len(dual.faces)} = {chi}"


def test_ring_arm_true_triple_points(ring_arm):
    tp = triple_points(ring_arm.labels, ring_arm.context.faces)
    counts = edge_counts(ring_arm.adjacency, tp)
    assert (counts == 2).all(), np.bincount(counts).tolist()
    assert ring_arm.n_cells - len(ring_arm.adjacency) + len(tp) == 0
    assert ring_arm.dual.is_manifold()


# ---------------------------------------------------------------------------------------------
# threshold estimate vs borders


@pytest.mark.parametrize("model, cells", [("ico4", 20), ("cad-part", 20)])
def test_threshold_estimate_and_cleanup(model, cells):
    from core.tessellation.topology import border_pairs, cell_adjacency, threshold_adjacency

    tess = tessellation(model, "numpy", cells)
    ctx = tess.context
    est = threshold_adjacency(tess.phi, ctx.faces)
    border, n_edges = border_pairs(tess.labels, ctx.edges)
    assert (est[:, 0] < est[:, 1]).all() and (border[:, 0] < border[:, 1]).all()
    assert (n_edges >= 1).all() and len(n_edges) == len(border)
    E, B = set(map(tuple, est.tolist())), set(map(tuple, border.tolist()))
    assert len(E) == len(est) and len(B) == len(border)
    assert B <= E, f"borders the threshold estimate misses: {sorted(B - E)}"
    adj = cell_adjacency(tess.phi, tess.labels, ctx.faces, ctx.edges)
    assert set(map(tuple, adj.tolist())) == E & B
    assert np.array_equal(adj, tess.adjacency)
    # the border edges counted per pair add up to the mesh edges between different cells
    cross = tess.labels[ctx.edges[:, 0]] != tess.labels[ctx.edges[:, 1]]
    assert n_edges.sum() == cross.sum()


def test_threshold_adjacency_hand_made():
    from core.tessellation.topology import cell_adjacency, threshold_adjacency

    # two triangles (0, 1, 2) and (1, 3, 2); cell 0 at vertex 0, cell 1 at vertex 3, cell 2 at 1
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    phi = sp.csr_matrix(np.array([[1.0, 0.0, 0.2, 0.0],
                                  [0.0, 0.0, 0.0, 1.0],
                                  [0.0, 1.0, 0.0, 0.0]]))
    assert sorted(threshold_adjacency(phi, faces).tolist()) == [[0, 2], [1, 2]]
    # cell 0's tail at vertex 2 (0.2) is under the threshold unless the threshold is lowered
    assert sorted(threshold_adjacency(phi, faces, threshold=0.1).tolist()) == [[0, 1], [0, 2], [1, 2]]
    # labels: vertex 2 belongs to cell 0; cells 0 and 1 touch across edge (2, 3) but the
    # estimate misses them, so the cleanup (intersection) drops that pair
    labels = np.array([0, 2, 0, 1])
    edges = np.array([[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]])
    assert cell_adjacency(phi, labels, faces, edges).tolist() == [[0, 2], [1, 2]]


# ---------------------------------------------------------------------------------------------
# areas, centroids, connectivity


@pytest.mark.parametrize("model, cells", [("ico4", 20), ("cad-part", 20)])
def test_cell_areas_and_centroids(model, cells):
    import trimesh

    from core.mesh import operators as ops
    from core.tessellation.topology import cell_areas

    tess = tessellation(model, "numpy", cells)
    ctx = tess.context
    area = trimesh.Trimesh(ctx.input_vertices, ctx.input_faces, process=False).area
    assert tess.areas.shape == (cells,) and (tess.areas > 0).all()
    assert tess.areas.sum() == pytest.approx(area, rel=1e-9)
    # lumped mass: a third of each face's area to each corner
    tri = ctx.vertices[ctx.faces]
    face_area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    mass = np.bincount(ctx.faces.ravel(), weights=np.repeat(face_area / 3.0, 3), minlength=len(ctx.vertices))
    assert np.allclose(ops.lumped_mass(ctx.vertices, ctx.faces), mass)
    assert np.allclose(tess.areas, np.bincount(tess.labels, weights=mass, minlength=cells))
    assert np.allclose(cell_areas(tess.labels, ctx.mass, cells), tess.areas)

    c = tess.centroids
    assert c.shape == (cells, 3)
    size = np.sqrt(tess.areas)
    for k in range(cells):
        own = ctx.vertices[tess.labels == k]
        assert np.allclose(c[k], (own * ctx.mass[tess.labels == k, None]).sum(0) / tess.areas[k])
        near = np.linalg.norm(own - c[k], axis=1).min()
        assert near < 0.35 * size[k], f"cell {k}: centroid {near:.3g} mm from its cell, size {size[k]:.3g}"
    _, nearest = cKDTree(ctx.vertices).query(c)
    assert (tess.labels[nearest] == np.arange(cells)).mean() >= 0.9


@pytest.mark.parametrize("model, cells", [("ico4", 20), ("cad-part", 20)])
def test_cells_are_connected(model, cells):
    tess = tessellation(model, "numpy", cells)
    assert (tess.cell_pieces() == 1).all()
    assert (tess.cell_pieces(on_input=True) == 1).all()
    assert (tess.labels >= 0).all()


def test_cell_components_hand_made():
    from core.tessellation.topology import cell_components

    edges = np.array([[i, i + 1] for i in range(6)])  # a path 0-1-2-3-4-5-6
    labels = np.array([0, 0, 1, 0, 2, 2, -1])
    assert cell_components(labels, edges, 4).tolist() == [2, 1, 1, 0]


def test_connected_labels_fixes_stray_vertices():
    from core.tessellation.topology import connected_labels

    # a path 0-1-2-3-4-5-6 with a chord 3-5: vertex 4 says cell 0 but only touches cell 1
    edges = np.array([[i, i + 1] for i in range(6)] + [[3, 5]])
    labels = np.array([0, 0, 0, 1, 0, 1, 1])
    ids = np.zeros((7, 2), dtype=np.int32)
    vals = np.zeros((7, 2))
    ids[:, 0], vals[:, 0] = labels, 1.0
    ids[4], vals[4] = [0, 1], [0.6, 0.4]  # the fields favour cell 0, but it is not a neighbour
    out = connected_labels(labels, edges, np.array([0, 6]), np.array([0, 1]), ids, vals)
    assert out.dtype == np.int32
    assert out.tolist() == [0, 0, 0, 1, 1, 1, 1]
    assert labels.tolist() == [0, 0, 0, 1, 0, 1, 1], "the input is not changed"
    # nothing to fix: the labels come back as they are
    assert connected_labels(out, edges, np.array([0, 6]), np.array([0, 1]), ids, vals).tolist() == out.tolist()


def test_connected_labels_picks_the_larger_field():
    from core.tessellation.topology import connected_labels

    # a star: centre 0 joined to 1 (cell 0's seed) and 2 (cell 1's seed); 3 (cell 2's seed)
    # hangs off 2. The centre says cell 2 but is cut off from cell 2's seed.
    edges = np.array([[0, 1], [0, 2], [2, 3]])
    labels = np.array([2, 0, 1, 2])
    seeds = np.array([1, 2, 3])
    ids = np.array([[2, 1, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=np.int32)
    vals = np.array([[0.5, 0.3, 0.2], [1, 0, 0], [1, 0, 0], [1, 0, 0]], dtype=float)
    out = connected_labels(labels, edges, seeds, np.arange(3), ids, vals)
    assert out.tolist() == [1, 0, 1, 2], "cell 1 has the larger field (0.3 > 0.2) at the centre"
    vals[0] = [0.5, 0.1, 0.4]
    out = connected_labels(labels, edges, seeds, np.arange(3), ids, vals)
    assert out.tolist() == [0, 0, 1, 2], "now cell 0 has the larger field"


def test_connected_labels_on_a_tessellation_with_a_planted_stray():
    """A converged tessellation with one vertex relabelled far from its cell is repaired."""
    from core.tessellation.topology import connected_labels

    tess = tessellation("ico4", "numpy", 20)
    ctx, st = tess.context, tess.state
    labels = tess.labels.copy()
    # a vertex of cell 0 all of whose neighbours are in cell 0, and not cell 0's seed
    nb = sp.coo_matrix((np.ones(2 * len(ctx.edges)), (np.r_[ctx.edges[:, 0], ctx.edges[:, 1]],
                        np.r_[ctx.edges[:, 1], ctx.edges[:, 0]])), shape=(len(labels),) * 2).tocsr()
    inner = [v for v in np.flatnonzero(labels == 0)
             if v != tess.seeds[0] and (labels[nb.indices[nb.indptr[v]:nb.indptr[v + 1]]] == 0).all()]
    v = inner[len(inner) // 2]
    planted = labels.copy()
    planted[v] = 7
    out = connected_labels(planted, ctx.edges, tess.seeds, np.arange(20), st.ids, st.vals)
    assert out[v] == 0 and np.array_equal(out, labels)


# ---------------------------------------------------------------------------------------------
# DualMesh


def test_dual_to_dict_round_trips_through_json():
    tess = tessellation("ico4", "numpy", 20)
    d = tess.dual.to_dict()
    back = json.loads(json.dumps(d))
    assert back == d
    assert set(d) == {"cells", "edges", "junctions", "manifold"}
    assert d["cells"] == 20 and d["edges"] == tess.adjacency.tolist()
    assert isinstance(d["manifold"], bool) and d["manifold"] is True
    assert all(isinstance(x, int) for j in d["junctions"] for x in j)
    assert len(d["junctions"]) == len(tess.dual.faces) == tess.summary()["junctions"]


def test_dual_manifold_check_hand_made():
    from core.tessellation.topology import DualMesh

    pts = np.zeros((5, 3))
    edges = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [1, 2], [1, 3], [1, 4]])
    ok = DualMesh(pts, edges, [(0, 1, 2), (0, 1, 3)])
    assert ok.edge_face_counts().tolist() == [2, 1, 1, 0, 1, 1, 0] and ok.is_manifold()
    fin = DualMesh(pts, edges, [(0, 1, 2), (0, 1, 3), (0, 1, 4)])
    assert fin.edge_face_counts()[0] == 3 and not fin.is_manifold()
    assert fin.to_dict()["manifold"] is False
