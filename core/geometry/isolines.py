"""Exact isolines of a per-vertex scalar: split the triangles they cross, not snap to vertices.

``split_by_level`` cuts a mesh along ``f == level``: each edge whose ends lie on opposite sides
gets a new vertex at the linear zero crossing, shared by both triangles of the edge, and each
crossed triangle is split into a triangle and a quad (two triangles). The result is conforming,
keeps the orientation, and every face lies entirely on one side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class LevelSplit:
    """A mesh cut along an isoline.

    vertices : (n + k, 3) mm, the input vertices first, then one per crossed edge
    faces : (m', 3) int
    above : (m',) bool, face lies where f > level
    parents : (k, 2) int, the edge each new vertex lies on; weights : (k,) the position t along it
        (new = (1 - t) * v[a] + t * v[b]), for interpolating other per-vertex values
    source : (m',) int, the input face each face was cut from
    """

    vertices: np.ndarray
    faces: np.ndarray
    above: np.ndarray
    parents: np.ndarray
    weights: np.ndarray
    source: np.ndarray

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Extend a per-vertex array (n, ...) of the input mesh to the split mesh's vertices."""
        a, b = self.parents[:, 0], self.parents[:, 1]
        t = self.weights.reshape((-1,) + (1,) * (values.ndim - 1))
        return np.concatenate([values, (1 - t) * values[a] + t * values[b]])


def rows_of_edges(edges: np.ndarray, table: np.ndarray, n: int) -> np.ndarray:
    """(k,) the row of each sorted vertex pair of ``edges`` (k, 2) in ``table`` (j, 2), -1 where
    absent; n: the vertex count."""
    if len(table) == 0:
        return np.full(len(edges), -1, dtype=np.int64)
    key = edges[:, 0].astype(np.int64) * n + edges[:, 1]
    table_key = table[:, 0].astype(np.int64) * n + table[:, 1]
    order = np.argsort(table_key)
    pos = np.minimum(np.searchsorted(table_key, key, sorter=order), len(order) - 1)
    row = order[pos]
    return np.where(table_key[row] == key, row, -1)


ROOT_ITERATIONS = 6   # evaluations of the exact function per cut edge at most
ROOT_TOLERANCE = 1e-9  # mm: an edge whose value is this near the level is done


def split_by_level(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, level: float = 0.0,
                   snap: float = 1e-9, exact: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                   iterations: int = ROOT_ITERATIONS,
                   known: tuple[np.ndarray, np.ndarray] | None = None) -> LevelSplit:
    """Cut along ``f == level``. vertices : (n, 3); faces : (m, 3); f : (n,) float.

    Values within ``snap`` of the level are moved just above it, so no new vertex lands on an
    existing one (no zero-area slivers) and each vertex has a side. Where ``f`` is a sampled
    function that can be evaluated anywhere, ``exact(points (k, 3), edges (k, 2)) -> (k,)``
    (``edges``: the input vertices of the edge each point lies on) moves each new vertex onto the
    true level set along its edge (at most ``iterations`` steps of the Illinois regula falsi
    within the edge's bracket, each edge until its value is within ROOT_TOLERANCE of the level),
    instead of the linear interpolation's crossing. ``known``: (edges (j, 2) sorted pairs, their
    t (j,)) where an earlier split of the same mesh found the root and ``exact`` has not changed
    since: kept, not searched again.
    """
    s = np.asarray(f, dtype=np.float64) - level
    s = np.where(np.abs(s) < snap, snap, s)
    pos = s > 0
    n = len(vertices)
    fe = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    crossing = pos[fe[:, 0]] != pos[fe[:, 1]]
    lo, hi = np.minimum(fe[crossing, 0], fe[crossing, 1]), np.maximum(fe[crossing, 0], fe[crossing, 1])
    code, inverse = np.unique(lo.astype(np.int64) * n + hi, return_inverse=True)
    edges = np.column_stack([code // n, code % n])                  # sorted pairs, in sorted order
    t = s[edges[:, 0]] / (s[edges[:, 0]] - s[edges[:, 1]])
    if exact is not None and len(edges):
        search = np.ones(len(edges), dtype=bool)
        if known is not None and len(known[0]):
            at = rows_of_edges(edges, known[0], n)
            search = at < 0
            t[~search] = known[1][at[~search]]
        e = edges[search]
        t[search] = _root_on_edges(vertices[e[:, 0]], vertices[e[:, 1]], s[e[:, 0]], s[e[:, 1]],
                                   lambda p, which: exact(p, e[which]) - level, t[search], iterations)
    new_v = (1 - t)[:, None] * vertices[edges[:, 0]] + t[:, None] * vertices[edges[:, 1]]
    mid = np.full(len(fe), -1, dtype=np.int64)
    mid[np.flatnonzero(crossing)] = n + inverse.ravel()
    mid = mid.reshape(-1, 3)                      # new vertex on edge k of each face, or -1

    side = pos[faces]                             # (m, 3)
    count = side.sum(axis=1)
    whole = (count == 0) | (count == 3)
    out_f = [faces[whole]]
    out_above = [count[whole] == 3]
    cut = ~whole
    # rotate so the lone vertex (the one on the minority side) comes first
    lone_pos = np.where(count == 1, np.argmax(side, axis=1), np.argmax(~side, axis=1))
    idx = (lone_pos[:, None] + np.arange(3)[None, :]) % 3
    f_r = np.take_along_axis(faces, idx, axis=1)[cut]
    m_r = np.take_along_axis(mid, idx, axis=1)[cut]   # edges (a,b), (b,c), (c,a) after rotation
    lone_above = (count == 1)[cut]
    a, b, c = f_r[:, 0], f_r[:, 1], f_r[:, 2]
    m_ab, m_ca = m_r[:, 0], m_r[:, 2]
    out_f += [np.stack([a, m_ab, m_ca], 1), np.stack([m_ab, b, c], 1), np.stack([m_ab, c, m_ca], 1)]
    out_above += [lone_above, ~lone_above, ~lone_above]
    cut_ids = np.flatnonzero(cut)
    source = np.concatenate([np.flatnonzero(whole), cut_ids, cut_ids, cut_ids])
    return LevelSplit(np.concatenate([vertices, new_v]), np.concatenate(out_f).astype(np.int64),
                      np.concatenate(out_above), edges.astype(np.int64), t, source.astype(np.int64))


def _root_on_edges(pa: np.ndarray, pb: np.ndarray, fa: np.ndarray, fb: np.ndarray,
                   func: Callable[[np.ndarray, np.ndarray], np.ndarray], t: np.ndarray, iterations: int) -> np.ndarray:
    """The root of f along edges pa -> pb (k, 3) with f(pa) = fa, f(pb) = fb of opposite signs,
    from t (k,): the Illinois variant of regula falsi (the end kept twice in a row has its value
    halved, so a curved f does not stall on one side), ``func(points (j, 3), edges (j,))`` evaluated
    only on the edges not yet within ROOT_TOLERANCE. Returns t, kept strictly inside (0, 1)."""
    t = t.astype(np.float64).copy()
    lo, hi = np.zeros_like(t), np.ones_like(t)
    flo, fhi = fa.astype(np.float64), fb.astype(np.float64)
    kept = np.zeros(len(t), dtype=np.int8)    # +1: lo kept last time, -1: hi kept last time
    live = np.arange(len(t))
    for _ in range(iterations):
        if len(live) == 0:
            break
        tl = t[live]
        ft = func((1 - tl)[:, None] * pa[live] + tl[:, None] * pb[live], live)
        done = np.abs(ft) <= ROOT_TOLERANCE
        same = np.sign(ft) == np.sign(flo[live])            # the root lies between t and hi
        keep = np.where(same, -1, 1).astype(np.int8)         # which old end stays
        halve = keep == kept[live]
        lo[live], flo[live] = np.where(same, tl, lo[live]), np.where(same, ft, np.where(halve, 0.5 * flo[live], flo[live]))
        hi[live], fhi[live] = np.where(same, hi[live], tl), np.where(same, np.where(halve, 0.5 * fhi[live], fhi[live]), ft)
        kept[live] = keep
        f0, f1 = flo[live], fhi[live]
        denom = f0 - f1
        step = lo[live] + (hi[live] - lo[live]) * f0 / np.where(denom == 0, 1, denom)
        t[live] = np.where(done, tl, np.where(np.abs(denom) > 0, step, tl))
        live = live[~done]
    return np.clip(t, 1e-6, 1 - 1e-6)


def level_segment_ends(split: LevelSplit, n_input: int) -> np.ndarray:
    """The isoline of a split as (s, 2) vertex indices: the edges between two new vertices."""
    fv = split.faces
    new = fv >= n_input
    two = new.sum(axis=1) == 2
    ends = np.sort(np.where(new[two], fv[two], -1), axis=1)[:, 1:]
    return np.unique(ends, axis=0)


def level_segments(split: LevelSplit, n_input: int) -> np.ndarray:
    """The isoline of a split as segments (s, 2, 3) mm."""
    return split.vertices[level_segment_ends(split, n_input)]


_GROUP_GAP = 1e7  # mm between groups in the search tree's fourth coordinate


class SegmentDistance:
    """Euclidean distance (mm) from points to a set of segments (s, 2, 3) mm.

    Each segment is sampled at a spacing of a quarter of the longest one; the segments of the
    ``k`` samples nearest to a point are measured exactly and the nearest one counts. With
    ``groups`` (s,) int, a point only sees the segments of its own group (pass the point's
    group when calling): a cell's border, not the one across a thin wall of the model.
    """

    def __init__(self, segments: np.ndarray, groups: np.ndarray | None = None, k: int = 12) -> None:
        self.a = np.ascontiguousarray(segments[:, 0], dtype=np.float64)
        self.b = np.ascontiguousarray(segments[:, 1], dtype=np.float64)
        length = np.linalg.norm(self.b - self.a, axis=1)
        spacing = max(float(length.max(initial=0.0)) / 4, 1e-9)
        per = np.maximum(np.ceil(length / spacing).astype(int), 1)
        owner = np.repeat(np.arange(len(segments)), per + 1)
        start = np.repeat(np.cumsum(per + 1) - (per + 1), per + 1)
        u = (np.arange(len(owner)) - start) / per[owner]
        self.owner = owner
        samples = (1 - u)[:, None] * self.a[owner] + u[:, None] * self.b[owner]
        self.grouped = groups is not None
        if self.grouped:
            samples = np.column_stack([samples, _GROUP_GAP * np.asarray(groups, dtype=np.float64)[owner]])
        self.tree = cKDTree(samples)
        self.k = min(k, len(owner))

    def __call__(self, points: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
        """(p,) distance of each point (p, 3) to the nearest segment (of its group (p,))."""
        return self.nearest(points, groups)[0]

    def nearest(self, points: np.ndarray, groups: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest segment of each point (p, 3): distance (p,) mm (inf if its group has no
        segment), segment index (p,) and position u (p,) in [0, 1] along it."""
        points = np.asarray(points, dtype=np.float64)
        if len(points) == 0 or self.k == 0:
            return np.full(len(points), np.inf), np.zeros(len(points), dtype=np.int64), np.zeros(len(points))
        query = points
        if self.grouped:
            if groups is None:
                raise ValueError("this SegmentDistance is grouped: pass the points' groups")
            query = np.column_stack([points, _GROUP_GAP * np.asarray(groups, dtype=np.float64)])
        _, idx = self.tree.query(query, k=self.k, workers=-1)
        idx = np.asarray(idx).reshape(len(points), -1)
        seg = self.owner[idx]                                                 # (p, k)
        a, b = self.a[seg], self.b[seg]
        ab = b - a
        u = np.einsum("pki,pki->pk", points[:, None] - a, ab) / np.maximum(np.einsum("pki,pki->pk", ab, ab), 1e-300)
        u = np.clip(u, 0, 1)
        dist = np.linalg.norm(points[:, None] - (a + u[..., None] * ab), axis=2)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(points))
        out = dist[rows, best]
        if self.grouped:  # a group with no segments: the nearest samples belong to other groups
            out[self.tree.data[idx[:, 0], 3] != query[:, 3]] = np.inf
        return out, seg[rows, best], u[rows, best]


def isoline_segments(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, level: float = 0.0,
                     snap: float = 1e-9) -> np.ndarray:
    """The isoline as segments: (s, 2, 3) mm, one per crossed triangle."""
    return level_segments(split_by_level(vertices, faces, f, level, snap), len(vertices))


def turning_per_length(segments: np.ndarray) -> float:
    """Total turning (radians) of polylines per unit length (1/mm): a smoothness measure.

    segments : (s, 2, 3); chains them by shared end points and sums the angles between
    consecutive segments, over the summed length.
    """
    if len(segments) == 0:
        return 0.0
    pts = segments.reshape(-1, 3)
    keys, inverse = np.unique(np.round(pts, 9), axis=0, return_inverse=True)
    e = inverse.reshape(-1, 2)
    length = float(np.linalg.norm(segments[:, 0] - segments[:, 1], axis=1).sum())
    incident: dict[int, list[int]] = {}
    for k, (i, j) in enumerate(e):
        incident.setdefault(int(i), []).append(k)
        incident.setdefault(int(j), []).append(k)
    turning = 0.0
    for p, segs in incident.items():
        if len(segs) != 2:
            continue
        d = []
        for k in segs:
            i, j = e[k]
            other = j if i == p else i
            d.append(keys[other] - keys[p])
        u, v = -d[0], d[1]
        cosang = np.dot(u, v) / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-300)
        turning += float(np.arccos(np.clip(cosang, -1.0, 1.0)))
    return turning / max(length, 1e-300)
