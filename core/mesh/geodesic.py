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
