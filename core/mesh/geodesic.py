"""Graph geodesics on a mesh: edge-length graph, multi-source Voronoi, bounded seed insertion.

The graph metric (Dijkstra along mesh edges) is the cheap alternative to layered fields that
users know from other tools; it is kept here as a baseline and for previews.
"""

from __future__ import annotations

import heapq

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra


def edge_graph(vertices: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    """Symmetric (n, n) csr of edge lengths (mm). vertices : (n, 3); edges : (e, 2)."""
    n = len(vertices)
    w = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    return sp.coo_matrix((np.r_[w, w], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                         shape=(n, n)).tocsr()


def graph_voronoi(graph: sp.csr_matrix, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest seed by graph distance. Returns labels (n,) int (index into seeds) and distances (n,) mm."""
    seeds = np.asarray(seeds, dtype=np.int64)
    dist, _, source = dijkstra(graph, directed=False, indices=seeds, min_only=True, return_predecessors=True)
    lookup = np.full(graph.shape[0], -1, dtype=np.int64)
    lookup[seeds] = np.arange(len(seeds))
    labels = np.where(source >= 0, lookup[np.maximum(source, 0)], -1)
    return labels, dist


def insert_seed_bounded(graph: sp.csr_matrix, labels: np.ndarray, dist: np.ndarray, vertex: int, cell: int) -> int:
    """Add a seed to a graph Voronoi in place, visiting only the vertices it captures.

    A Dijkstra from ``vertex`` that stops wherever it is no closer than the current distance:
    exactly the vertices whose nearest seed changes. Returns how many vertices changed.
    """
    indptr, indices, data = graph.indptr, graph.indices, graph.data
    dist[vertex] = 0.0
    labels[vertex] = cell
    heap = [(0.0, int(vertex))]
    changed = 1
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for k in range(indptr[u], indptr[u + 1]):
            v = indices[k]
            nd = d + data[k]
            if nd < dist[v]:
                if labels[v] != cell:
                    changed += 1
                dist[v] = nd
                labels[v] = cell
                heapq.heappush(heap, (nd, int(v)))
    return changed


def unfolded_graph(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    """The edge graph plus, across every interior edge, the two opposite corners joined by their
    straight distance in the unfolded pair of triangles (where that segment crosses the edge):
    about half the zig-zag error of the plain edge graph. Symmetric (n, n) csr, the vertices' unit.

    vertices : (n, 3); faces : (m, 3) int; edges : (e, 2) unique edges (``operators.edges_unique``).
    """
    n = len(vertices)
    a, b = edges[:, 0], edges[:, 1]
    f = np.asarray(faces, dtype=np.int64)
    u, v, w = f.ravel(), f[:, [1, 2, 0]].ravel(), f[:, [2, 0, 1]].ravel()   # half-edge u->v, corner w
    key = np.minimum(u, v) * n + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    pair = pair[(pair + 2 >= len(ks)) | (ks[np.minimum(pair + 2, len(ks) - 1)] != ks[pair])]   # two faces only
    h1, h2 = order[pair], order[pair + 1]
    pa, pb, c, d = vertices[u[h1]], vertices[v[h1]], vertices[w[h1]], vertices[w[h2]]
    e = pb - pa
    le = np.linalg.norm(e, axis=1)
    eh = e / np.maximum(le, 1e-300)[:, None]
    xc, xd = ((c - pa) * eh).sum(1), ((d - pa) * eh).sum(1)
    yc = np.linalg.norm(c - pa - xc[:, None] * eh, axis=1)
    yd = np.linalg.norm(d - pa - xd[:, None] * eh, axis=1)
    t = yc / np.maximum(yc + yd, 1e-300)                     # where the segment meets the edge's line
    x = xc + t * (xd - xc)
    ok = (x > 0) & (x < le) & (w[h1] != w[h2])
    rows = np.r_[a, w[h1][ok]]
    cols = np.r_[b, w[h2][ok]]
    lengths = np.r_[np.linalg.norm(vertices[a] - vertices[b], axis=1), np.hypot(xc - xd, yc + yd)[ok]]
    g = sp.coo_matrix((np.r_[lengths, lengths], (np.r_[rows, cols], np.r_[cols, rows])), shape=(n, n)).tocsr()
    g.sum_duplicates()
    return g


def two_nearest_seeds(graph: sp.csr_matrix, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest and second-nearest seed of every vertex by graph distance.

    graph : (n, n) csr lengths; seeds : (s,) vertex indices. Returns (n, 2) int64 indices into
    seeds (-1 where none) and (n, 2) float64 distances (inf where none). The second distance is
    that of paths entering the vertex's own region once: exact near the borders, where it counts.
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    n = graph.shape[0]
    first, d1 = graph_voronoi(graph, seeds)
    coo = graph.tocoo()
    r, c, w = coo.row, coo.col, coo.data
    cross = (first[r] != first[c]) & (first[r] >= 0) & (first[c] >= 0)
    # one virtual source per vertex next to another region, entering its region with the best
    # distance that region offers through a border edge
    into, offer, region = c[cross], d1[r[cross]] + w[cross], first[r[cross]]
    o = np.lexsort((offer, into))
    best = np.r_[True, into[o][1:] != into[o][:-1]]
    tv, td, tl = into[o][best], offer[o][best], region[o][best]
    inside = ~cross & (first[r] >= 0)
    k = len(tv)
    inner = sp.coo_matrix((np.r_[w[inside], td], (np.r_[r[inside], n + np.arange(k)], np.r_[c[inside], tv])),
                          shape=(n + k, n + k)).tocsr()
    d2, _, src = dijkstra(inner, directed=True, indices=n + np.arange(k), min_only=True, return_predecessors=True)
    second = np.where(src[:n] >= 0, tl[np.maximum(src[:n] - n, 0)], -1)
    return np.stack([first, second], axis=1), np.stack([d1, d2[:n]], axis=1)
