"""Cell topology from the fields: adjacency, junctions, the dual mesh, cell connectivity.

The SPEC's estimate thresholds the fields at 0.25 into a binary matrix B (cells x vertices)
and multiplies by the vertex-face incidence M: ``A = (B M)(B M)^T`` marks cells whose bands
touch a common face. That estimate also links cells that only touch at a corner of a
four-cell meeting point; the cleanup keeps a pair only where the two cells' labels also meet
across a mesh edge (a border of positive length). Junctions are the meeting points of three
or more cells: connected groups of faces whose corners carry three or more labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..mesh import operators as ops
from ..mesh.operators import vertex_face_incidence


def threshold_adjacency(phi: sp.csr_matrix, faces: np.ndarray, threshold: float = 0.25) -> np.ndarray:
    """SPEC estimate of adjacent cells. phi : (c, n) fields; returns (k, 2) int pairs i < j."""
    B = (phi >= threshold).astype(np.float64)
    BM = B @ vertex_face_incidence(phi.shape[1], faces).astype(np.float64)
    BM.data[:] = 1.0
    A = sp.triu(BM @ BM.T, k=1).tocoo()
    return np.stack([A.row, A.col], axis=1).astype(np.int64) if A.nnz else np.zeros((0, 2), np.int64)


def border_pairs(labels: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Label pairs across mesh edges: (k, 2) pairs i < j and (k,) number of edges for each."""
    a, b = labels[edges[:, 0]], labels[edges[:, 1]]
    cross = (a != b) & (a >= 0) & (b >= 0)
    p = np.sort(np.stack([a[cross], b[cross]], axis=1), axis=1)
    if len(p) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    pairs, counts = ops.unique_pairs(p, return_counts=True)
    return pairs.astype(np.int64), counts


def cell_adjacency(phi: sp.csr_matrix, labels: np.ndarray, faces: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Adjacent cells: the threshold estimate, cleaned to pairs sharing a border. (k, 2) int."""
    est = threshold_adjacency(phi, faces)
    border, _ = border_pairs(labels, edges)
    if len(est) == 0 or len(border) == 0:
        return np.zeros((0, 2), np.int64)
    n = int(max(est.max(), border.max())) + 1
    est_keys = set((est[:, 0] * n + est[:, 1]).tolist())
    keep = np.array([int(i * n + j) in est_keys for i, j in border], dtype=bool)
    return border[keep]


def junctions(labels: np.ndarray, faces: np.ndarray) -> list[tuple[int, ...]]:
    """Meeting points of three cells: one sorted cell triple per connected group of faces
    whose corners carry exactly those three labels (the same triple may meet at two places).

    Four cells meeting at a point show up as two triples, which keeps every dual edge in two
    junctions on a closed surface (a triangulated dual).
    """
    fl = labels[faces]
    distinct = (fl[:, 0] != fl[:, 1]) & (fl[:, 1] != fl[:, 2]) & (fl[:, 0] != fl[:, 2]) & (fl >= 0).all(axis=1)
    multi = np.flatnonzero(distinct)
    if len(multi) == 0:
        return []
    triples = np.sort(fl[multi], axis=1)
    _, group = np.unique(triples, axis=0, return_inverse=True)
    group = group.ravel()
    sub = faces[multi]
    n_v = int(faces.max()) + 1
    inc = sp.csr_matrix((np.ones(sub.size), (np.repeat(np.arange(len(multi)), 3), sub.ravel())), shape=(len(multi), n_v))
    touch = (inc @ inc.T).tocoo()
    same = group[touch.row] == group[touch.col]
    g = sp.coo_matrix((np.ones(int(same.sum())), (touch.row[same], touch.col[same])), shape=(len(multi), len(multi)))
    _, piece = connected_components(g, directed=False)
    _, first = np.unique(piece, return_index=True)
    return sorted(tuple(int(c) for c in triples[i]) for i in first)


@dataclass(frozen=True)
class DualMesh:
    """The tessellation's dual: cells are vertices, borders are edges, junctions are faces.

    points : (c, 3) float, mm, a point on the surface for each cell (its centroid vertex)
    edges : (k, 2) int, adjacent cells i < j
    faces : list of cell tuples, each a junction (three or more cells)
    """

    points: np.ndarray
    edges: np.ndarray
    faces: list[tuple[int, ...]]

    def edge_face_counts(self) -> np.ndarray:
        """(k,) number of junctions each dual edge belongs to (2 on a closed manifold dual)."""
        index = {(int(i), int(j)): e for e, (i, j) in enumerate(self.edges)}
        counts = np.zeros(len(self.edges), dtype=np.int64)
        for f in self.faces:
            for a in range(len(f)):
                for b in range(a + 1, len(f)):
                    e = index.get((f[a], f[b]))
                    if e is not None:
                        counts[e] += 1
        return counts

    def is_manifold(self) -> bool:
        """No dual edge in more than two junctions."""
        return bool(np.all(self.edge_face_counts() <= 2))

    def to_dict(self) -> dict:
        return {
            "cells": int(len(self.points)),
            "edges": self.edges.tolist(),
            "junctions": [list(f) for f in self.faces],
            "manifold": self.is_manifold(),
        }


def cell_components(labels: np.ndarray, edges: np.ndarray, n_cells: int) -> np.ndarray:
    """(n_cells,) number of connected pieces of each cell (1 for a connected cell, 0 if empty)."""
    same = labels[edges[:, 0]] == labels[edges[:, 1]]
    e = edges[same]
    n = len(labels)
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = connected_components(A, directed=False)
    valid = labels >= 0
    pairs = ops.unique_pairs(np.stack([labels[valid], comp[valid]], axis=1))
    return np.bincount(pairs[:, 0], minlength=n_cells)


def cell_areas(labels: np.ndarray, mass: np.ndarray, n_cells: int) -> np.ndarray:
    """(n_cells,) cell areas in mm^2 (sum of lumped vertex areas). mass : (n,) mm^2."""
    valid = labels >= 0
    return np.bincount(labels[valid], weights=mass[valid], minlength=n_cells)


def cell_centroids(vertices: np.ndarray, labels: np.ndarray, mass: np.ndarray, n_cells: int) -> np.ndarray:
    """(n_cells, 3) area-weighted centroids in mm (off the surface on curved cells)."""
    valid = labels >= 0
    area = np.maximum(cell_areas(labels, mass, n_cells), 1e-300)
    return np.stack([np.bincount(labels[valid], weights=mass[valid] * vertices[valid, k], minlength=n_cells)
                     for k in range(3)], axis=1) / area[:, None]


def connected_labels(labels: np.ndarray, edges: np.ndarray, seed_vertices: np.ndarray,
                     seed_cells: np.ndarray, ids: np.ndarray, vals: np.ndarray) -> np.ndarray:
    """Labels with every cell one connected piece: the piece holding the cell's seed.

    Where several fields mix (four cells at a junction) the largest field can single out a
    vertex cut off from its cell. Such stray pieces take, vertex by vertex from their rim, the
    neighbouring cell with the largest field at the vertex (ids, vals : (n, K) slots).
    labels : (n,) int; edges : (e, 2); returns (n,) int32. The fields are not changed.
    """
    n = len(labels)
    same = labels[edges[:, 0]] == labels[edges[:, 1]]
    e = edges[same]
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = connected_components(A, directed=False)
    keep = np.zeros(n, dtype=bool)
    seed_comp = np.unique(comp[seed_vertices])
    keep[np.isin(comp, seed_comp)] = True
    out = labels.astype(np.int32).copy()
    out[~keep] = -1
    if keep.all():
        return out
    adj = sp.coo_matrix((np.ones(2 * len(edges)), (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                        shape=(n, n)).tocsr()
    todo = list(np.flatnonzero(out < 0))
    while todo:
        rest = []
        for v in todo:
            nb = out[adj.indices[adj.indptr[v]:adj.indptr[v + 1]]]
            nb = nb[nb >= 0]
            if len(nb) == 0:
                rest.append(v)
                continue
            score = {int(c): 0.0 for c in nb}
            for c, x in zip(ids[v], vals[v]):
                if int(c) in score:
                    score[int(c)] = max(score[int(c)], float(x))
            out[v] = max(sorted(score), key=lambda c: score[c])
        if len(rest) == len(todo):
            break
        todo = rest
    return out
