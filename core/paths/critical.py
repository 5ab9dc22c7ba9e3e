"""Critical points of a per-vertex field and the Reeb graph they give (mm).

A vertex's kind follows the signs of f(j) - f(v) around its link (ties broken by vertex index,
so no two values are equal): no change and all higher, a minimum; no change and all lower, a
maximum; two changes, regular; 2 + 2k changes, a saddle of multiplicity k. Counted per face:
the link edge of corner v in face (v, a, b) changes sign when a and b lie on opposite sides of
v, so the count is a bincount over the faces' corners. Boundary vertices (open links) are left
out. A candidate saddle counts only if, within a radius around it, the field's upper and lower
sets each fall into two or more pieces (noise makes saddle-maximum pairs that do not).

The Reeb graph is built on bands of the field: each connected piece of the faces whose mean
value falls in a band is a node, pieces of neighbouring bands that share an edge are joined;
its independent cycles (edges - nodes + components) are the mesh's handles seen by the field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .targets import edge_adjacency

#: Laplacian steps before the critical points are looked for
SMOOTHING = 5


@dataclass(frozen=True)
class CriticalPoint:
    """kind: "minimum", "maximum" or "saddle"; vertex; position (3,) mm; value; multiplicity."""

    kind: str
    vertex: int
    position: tuple[float, float, float]
    value: float
    multiplicity: int = 1

    def to_dict(self) -> dict:
        return {"kind": self.kind, "vertex": self.vertex, "position_mm": [round(x, 4) for x in self.position],
                "value": round(self.value, 6), "multiplicity": self.multiplicity}


def _higher(f: np.ndarray, a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """f[a] > f[v] with ties broken by index (simulation of simplicity)."""
    return (f[a] > f[v]) | ((f[a] == f[v]) & (a > v))


def link_counts(faces: np.ndarray, f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per vertex (n,): sign changes around the link, neighbours counted higher, faces."""
    changes = np.zeros(n, dtype=np.int64)
    higher = np.zeros(n, dtype=np.int64)
    for k in range(3):
        v, a, b = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        ha, hb = _higher(f, a, v), _higher(f, b, v)
        changes += np.bincount(v, weights=(ha != hb), minlength=n).astype(np.int64)
        higher += np.bincount(v, weights=ha, minlength=n).astype(np.int64)
    corners = np.bincount(faces.ravel(), minlength=n)
    return changes, higher, corners


def smooth(f: np.ndarray, faces: np.ndarray, iterations: int, fixed: np.ndarray | None = None) -> np.ndarray:
    """Uniform Laplacian smoothing (each step halfway to the neighbours' mean); ``fixed`` (n,)
    bool vertices keep their value."""
    n = len(f)
    A = edge_adjacency(faces, n)
    deg = np.maximum(np.asarray(A.sum(axis=1)).ravel(), 1)
    g = f.astype(np.float64).copy()
    for _ in range(iterations):
        new = 0.5 * g + 0.5 * (A @ g) / deg
        if fixed is not None:
            new[fixed] = g[fixed]
        g = new
    return g


def classify(faces: np.ndarray, f: np.ndarray, boundary: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior minima, maxima and saddle candidates of f: three index arrays, the saddles'
    multiplicities being ``(changes - 2) // 2`` (see :func:`link_counts`)."""
    n = len(f)
    changes, higher, corners = link_counts(faces, f, n)
    interior = ~boundary & (corners > 0)
    minima = np.flatnonzero(interior & (changes == 0) & (higher == corners))
    maxima = np.flatnonzero(interior & (changes == 0) & (higher == 0))
    saddles = np.flatnonzero(interior & (changes >= 4))
    return minima, maxima, saddles


def _pieces(members: np.ndarray, A: sp.csr_matrix, minimum: int) -> int:
    """Connected pieces of the vertex set ``members`` (bool (n,)) with at least ``minimum``
    vertices."""
    idx = np.flatnonzero(members)
    if len(idx) == 0:
        return 0
    sub = A[idx][:, idx]
    _, lab = connected_components(sub, directed=False)
    return int((np.bincount(lab) >= minimum).sum())


def true_saddles(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, candidates: np.ndarray,
                 radius: float, boundary: np.ndarray) -> list[int]:
    """The candidates (vertex ids) around which, within ``radius`` mm (in edge rings), the
    upper and lower sets of f each have two or more pieces; one per cluster of candidates
    closer than ``radius`` (the one whose test passed with the largest pieces)."""
    n = len(f)
    A = edge_adjacency(faces, n)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    edge = float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())
    rings = max(2, int(round(radius / edge)))
    minimum = max(2, rings // 2)
    passed: list[int] = []
    # candidates nearest the middle of a cluster first: sort by value, cluster in space
    for s in candidates[np.argsort(f[candidates])]:
        if any(np.linalg.norm(vertices[s] - vertices[p]) < radius for p in passed):
            continue
        ball = np.zeros(n, dtype=bool)
        ball[s] = True
        for _ in range(rings):
            ball = ball | (A @ ball.astype(np.float64) > 0)
        ball[s] = False
        ball &= ~boundary
        up = ball & _higher(f, np.arange(n), np.full(n, s))
        down = ball & ~up
        if _pieces(up, A, minimum) >= 2 and _pieces(down, A, minimum) >= 2:
            passed.append(int(s))
    return passed


def critical_points(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, boundary: np.ndarray,
                    radius: float, smoothing: int = SMOOTHING) -> list[CriticalPoint]:
    """Minima, maxima and (tested) saddles of f (n,) after ``smoothing`` Laplacian steps; the
    extrema kept are those highest (lowest) within ``radius`` mm, one per cluster."""
    from .targets import ring_max

    g = smooth(f, faces, smoothing, fixed=boundary)
    minima, maxima, cand = classify(faces, g, boundary)
    n = len(f)
    A = edge_adjacency(faces, n)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    edge = float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())
    rings = max(1, int(round(radius / edge)))
    out: list[CriticalPoint] = []
    for kind, ids, sign in (("minimum", minima, -1.0), ("maximum", maxima, 1.0)):
        top = ring_max(sign * g, A, rings)
        ids = ids[sign * g[ids] >= top[ids]]
        kept: list[int] = []
        for v in ids[np.argsort(-sign * g[ids])]:
            if all(np.linalg.norm(vertices[v] - vertices[k]) > radius for k in kept):
                kept.append(int(v))
        out += [CriticalPoint(kind, v, tuple(float(x) for x in vertices[v]), float(f[v])) for v in kept]
    changes, _, _ = link_counts(faces, g, n)
    for s in true_saddles(vertices, faces, g, cand, radius, boundary):
        out.append(CriticalPoint("saddle", s, tuple(float(x) for x in vertices[s]), float(f[s]),
                                 int(max(1, (changes[s] - 2) // 2))))
    return out


@dataclass(frozen=True)
class ReebGraph:
    """nodes: (k,) band of each node; positions (k, 3) mm (centroid of its faces); edges (j, 2);
    cycles: independent cycles; branches: node ids of degree 3 or more."""

    bands: np.ndarray
    positions: np.ndarray
    edges: np.ndarray
    cycles: int
    branches: np.ndarray

    def to_dict(self) -> dict:
        return {"nodes": int(len(self.bands)), "arcs": int(len(self.edges)), "cycles": self.cycles,
                "branch_points_mm": [[round(float(x), 3) for x in self.positions[b]] for b in self.branches]}


def reeb_graph(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, bands: int = 48) -> ReebGraph:
    """The band Reeb graph of f (module doc)."""
    m = len(faces)
    mid = f[faces].mean(axis=1)
    lo, hi = float(f.min()), float(f.max())
    band = np.clip(((mid - lo) / max(hi - lo, 1e-12) * bands).astype(int), 0, bands - 1)
    # face adjacency through shared edges
    fe = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    fe.sort(axis=1)
    owner = np.tile(np.arange(m), 3)
    key = fe[:, 0].astype(np.int64) * len(vertices) + fe[:, 1]
    order = np.argsort(key, kind="stable")
    ks, ow = key[order], owner[order]
    pair = ks[1:] == ks[:-1]
    fa, fb = ow[:-1][pair], ow[1:][pair]
    same = band[fa] == band[fb]
    G = sp.coo_matrix((np.ones(int(same.sum())), (fa[same], fb[same])), shape=(m, m))
    k, lab = connected_components(G, directed=False)
    cross = ~same
    ea = np.sort(np.stack([lab[fa[cross]], lab[fb[cross]]], 1), axis=1)
    ea = np.unique(ea, axis=0) if len(ea) else np.zeros((0, 2), dtype=np.int64)
    ea = ea[ea[:, 0] != ea[:, 1]]
    nb = np.bincount(lab, minlength=k)
    pos = np.stack([np.bincount(lab, weights=vertices[faces].mean(1)[:, c], minlength=k) for c in range(3)], 1) / nb[:, None]
    nband = np.bincount(lab, weights=band, minlength=k) / nb
    H = sp.coo_matrix((np.ones(len(ea)), (ea[:, 0], ea[:, 1])), shape=(k, k))
    comps, _ = connected_components(H, directed=False)
    deg = np.bincount(ea.ravel(), minlength=k)
    return ReebGraph(nband.astype(int), pos, ea, int(len(ea) - k + comps), np.flatnonzero(deg >= 3))
