"""The curve skeleton: nodes and edges of a 1D graph inside a closed surface, each surface
vertex mapped to one node.

``curve_skeleton`` contracts the surface (``contraction.contract``), clusters the contracted
vertices into nodes (a voxel of ``spacing`` mm, split into the mesh-connected groups inside it,
so two branches that contract close together stay apart), joins nodes whose vertices share a mesh
edge, thins that graph to a curve (a minimum spanning tree, plus every other edge that closes a
loop longer than ``loop_factor * spacing`` and than the circumference at its ends: a handle of a
genus-g surface keeps its loop, a patch not yet contracted to a curve does not), prunes
spurs shorter than 1.5 times their junction's radius, and smooths the node positions along the chains.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree

from ..errors import MeshError, ParameterError
from ..mesh.operators import edges_unique, lumped_mass, unique_pairs
from ..mesh.refine import refine_long_edges
from .contraction import contract


@dataclass(frozen=True)
class CurveSkeleton:
    """A curve skeleton of a closed surface (mm).

    nodes : (k, 3) float mm, node positions (inside the surface)
    edges : (m, 2) int64, node pairs (i < j), unique
    vertex_node : (n,) int64, the node of each surface vertex (the input's vertex order)
    radius : (k,) float mm, mean distance from a node to its surface vertices (0 for a node
        with none)
    info : how it was made (spacing, contraction iterations, area left, seconds)
    """

    nodes: np.ndarray
    edges: np.ndarray
    vertex_node: np.ndarray
    radius: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def degree(self) -> np.ndarray:
        """(k,) int, the number of edges at each node."""
        return np.bincount(self.edges.ravel(), minlength=self.n_nodes)

    def adjacency(self) -> sp.csr_matrix:
        """(k, k) csr, symmetric, the edges' lengths in mm."""
        return _graph(self.nodes, self.edges)

    def loops(self) -> int:
        """Independent cycles of the graph (edges - nodes + components): the surface's genus
        when the skeleton caught every handle."""
        ncomp = connected_components(self.adjacency(), directed=False)[0] if self.n_nodes else 0
        return int(len(self.edges) - self.n_nodes + ncomp)

    def to_dict(self) -> dict:
        """JSON-ready: nodes, edges, radius, info."""
        return {"nodes": np.round(self.nodes, 4).tolist(), "edges": self.edges.tolist(),
                "radius": np.round(self.radius, 4).tolist(), "info": dict(self.info)}


def _graph(nodes: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    k = len(nodes)
    if len(edges) == 0:
        return sp.csr_matrix((k, k))
    w = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1) + 1e-9
    g = sp.coo_matrix((w, (edges[:, 0], edges[:, 1])), shape=(k, k))
    return (g + g.T).tocsr()


def _cluster(points: np.ndarray, edges: np.ndarray, spacing: float) -> np.ndarray:
    """Voxel clusters of the contracted points, split into mesh-connected groups. Returns (n,)."""
    key = np.floor((points - points.min(axis=0)) / spacing).astype(np.int64)
    _, voxel = np.unique(key, axis=0, return_inverse=True)
    voxel = voxel.ravel()
    same = voxel[edges[:, 0]] == voxel[edges[:, 1]]
    e = edges[same]
    n = len(points)
    g = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1].astype(np.int64)


def _thin(nodes: np.ndarray, edges: np.ndarray, loop_length: float, radius: np.ndarray) -> np.ndarray:
    """A spanning tree of the node graph plus the edges that close a loop longer than loop_length
    and than the circumference 2 pi r at its ends (shorter cycles are a surface not yet contracted
    to a curve, not a handle)."""
    g = _graph(nodes, edges)
    tree = minimum_spanning_tree(g).tocoo()
    kept = np.stack([tree.row, tree.col], axis=1)
    kept.sort(axis=1)
    kept = unique_pairs(kept) if len(kept) else kept.reshape(0, 2).astype(np.int64)
    in_tree = set(map(tuple, kept.tolist()))
    rest = [e for e in map(tuple, edges.tolist()) if e not in in_tree]
    rest.sort(key=lambda e: float(np.linalg.norm(nodes[e[0]] - nodes[e[1]])))
    current = _graph(nodes, kept)
    for a, b in rest:
        limit = max(loop_length, 2.0 * np.pi * max(radius[a], radius[b]))
        d = dijkstra(current, indices=a, limit=limit)[b]
        if not np.isfinite(d):
            kept = np.vstack([kept, [a, b]])
            current = _graph(nodes, kept)
    return kept.astype(np.int64)


def _prune(nodes: np.ndarray, edges: np.ndarray, radius: np.ndarray, node_of: np.ndarray,
           min_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Remove spurs: leaf chains shorter than max(min_length, their junction's radius). Their
    vertices go to the junction. Returns (edges, node_of) on the same node indices."""
    edges = edges.copy()
    node_of = node_of.copy()
    for _ in range(50):
        k = len(nodes)
        deg = np.bincount(edges.ravel(), minlength=k)
        nbrs: list[list[int]] = [[] for _ in range(k)]
        for a, b in edges.tolist():
            nbrs[a].append(b)
            nbrs[b].append(a)
        removed_any = False
        drop_edges: set[tuple[int, int]] = set()
        for leaf in np.flatnonzero(deg == 1):
            chain, prev, cur, length = [int(leaf)], -1, int(leaf), 0.0
            while True:
                nxt = [x for x in nbrs[cur] if x != prev]
                if len(nxt) != 1:
                    break
                length += float(np.linalg.norm(nodes[cur] - nodes[nxt[0]]))
                prev, cur = cur, nxt[0]
                if deg[cur] != 2:
                    break
                chain.append(cur)
            if deg[cur] < 3 or length >= max(min_length, 1.5 * radius[cur]):
                continue
            if any((min(a, b), max(a, b)) in drop_edges for a, b in zip([cur] + chain[::-1], chain[::-1])):
                continue
            path = chain + [cur]
            for a, b in zip(path[:-1], path[1:]):
                drop_edges.add((min(a, b), max(a, b)))
            node_of[np.isin(node_of, chain)] = cur
            removed_any = True
            deg[cur] -= 1
        if not removed_any:
            break
        keep = np.array([(min(a, b), max(a, b)) not in drop_edges for a, b in edges.tolist()], dtype=bool)
        edges = edges[keep]
    return edges, node_of


def _smooth(nodes: np.ndarray, edges: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Laplacian smoothing of degree-2 nodes along their chains (junctions and leaves fixed)."""
    k = len(nodes)
    if len(edges) == 0:
        return nodes
    deg = np.bincount(edges.ravel(), minlength=k)
    movable = deg == 2
    A = sp.coo_matrix((np.ones(2 * len(edges)), (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                      shape=(k, k)).tocsr()
    p = nodes.copy()
    for _ in range(iterations):
        avg = (A @ p) / np.maximum(deg, 1)[:, None]
        p[movable] = 0.5 * p[movable] + 0.5 * avg[movable]
    return p


def _compact(nodes: np.ndarray, edges: np.ndarray, node_of: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop nodes that hold no vertex and no edge; renumber."""
    used = np.unique(np.r_[node_of, edges.ravel()])
    remap = -np.ones(len(nodes), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return nodes[used], remap[edges], remap[node_of]


def curve_skeleton(vertices: np.ndarray, faces: np.ndarray, spacing: float | None = None,
                   iterations: int = 16, loop_factor: float = 6.0) -> CurveSkeleton:
    """The curve skeleton of a closed, manifold surface.

    vertices : (n, 3) float mm; faces : (m, 3) int.
    spacing : node spacing in mm (default 1/40 of the bounding box diagonal).
    iterations : most contraction iterations.
    loop_factor : a cycle of the node graph longer than this many spacings is a real loop.
    Returns a CurveSkeleton whose ``vertex_node`` covers the n input vertices. Raises MeshError
    for an empty mesh, ParameterError for a spacing that is not positive."""
    t0 = time.perf_counter()
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if len(V) < 4 or len(F) < 4:
        raise MeshError("the mesh has too few vertices or faces for a skeleton (at least a tetrahedron)")
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    if spacing is None:
        spacing = diag / 40.0
    if not np.isfinite(spacing) or spacing <= 0:
        raise ParameterError(f"skeleton spacing must be a positive length in mm, got {spacing!r}")
    n = len(V)
    # contraction wants triangles not much coarser than the nodes: split the longest edges first
    longest = max(float(np.max(np.linalg.norm(V[F[:, a]] - V[F[:, b]], axis=1))) for a, b in ((0, 1), (1, 2), (2, 0)))
    if longest > 3.0 * spacing:
        V2, F2 = refine_long_edges(V, F, 2.0 * spacing)
    else:
        V2, F2 = V, F
    c = contract(V2, F2, iterations=iterations)
    P = c.positions
    e = edges_unique(F2)
    node_of = _cluster(P, e, spacing)
    k = int(node_of.max()) + 1
    w = np.maximum(lumped_mass(V2, F2), 1e-12)
    wsum = np.bincount(node_of, weights=w, minlength=k)
    nodes = np.stack([np.bincount(node_of, weights=w * P[:, d], minlength=k) for d in range(3)], axis=1) / wsum[:, None]
    ne = np.stack([node_of[e[:, 0]], node_of[e[:, 1]]], axis=1)
    ne = ne[ne[:, 0] != ne[:, 1]]
    ne.sort(axis=1)
    ne = unique_pairs(ne) if len(ne) else ne.reshape(0, 2)
    radius = _radius(nodes, V2, node_of, k)
    edges = _thin(nodes, ne, loop_factor * spacing, radius) if len(ne) else ne.astype(np.int64)
    edges, node_of = _prune(nodes, edges, radius, node_of, 2.0 * spacing)
    nodes, edges, node_of = _compact(nodes, edges, node_of)
    nodes = _smooth(nodes, edges)
    radius = _radius(nodes, V2, node_of, len(nodes))
    edges = np.sort(edges, axis=1)
    info = {"spacing_mm": float(spacing), "contraction_iterations": c.iterations,
            "area_left": float(c.area_ratio), "refined_vertices": int(len(V2) - n),
            "seconds": round(time.perf_counter() - t0, 3)}
    return CurveSkeleton(nodes, edges.astype(np.int64), node_of[:n].astype(np.int64), radius, info)


def _radius(nodes: np.ndarray, V: np.ndarray, node_of: np.ndarray, k: int) -> np.ndarray:
    d = np.linalg.norm(V - nodes[node_of], axis=1)
    cnt = np.bincount(node_of, minlength=k)
    return np.bincount(node_of, weights=d, minlength=k) / np.maximum(cnt, 1)
