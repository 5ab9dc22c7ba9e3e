"""Many isolines of one per-vertex field at once, chained into oriented polylines (mm).

Each face crossed by a level gives one segment between its two crossed edges, oriented so that
the higher side lies on its left seen from outside (along the face normal): two faces sharing
an edge then agree on the crossing point's role (one segment ends where the next begins), so
the successor of a segment is found by a key lookup, and each chain is ordered by pointer
jumping (list ranking): no per-point Python loop. Chains end where an isoline meets the
mesh's boundary; others close.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


@dataclass(frozen=True)
class Polyline:
    """points (k, 3) mm in print order; closed: the last point joins the first; level: its
    field value; edges (k, 2): the mesh edge (vertex pair) each point lies on, weight (k,) the
    position along it."""

    points: np.ndarray
    closed: bool
    level: float
    edges: np.ndarray
    weights: np.ndarray

    @property
    def length(self) -> float:
        """mm along the polyline (closing segment included when closed)."""
        p = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    def segments(self) -> np.ndarray:
        """(s, 2, 3) the polyline's segments."""
        p = np.vstack([self.points, self.points[:1]]) if self.closed and len(self.points) > 2 else self.points
        return np.stack([p[:-1], p[1:]], axis=1)


def isolines(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, levels: np.ndarray) -> list[list[Polyline]]:
    """The polylines of each level (one list per level, in the order of ``levels``).

    vertices (n, 3) mm; faces (m, 3) int, consistently wound; f (n,); levels (K,).
    """
    levels = np.asarray(levels, dtype=np.float64)
    n = len(vertices)
    out: list[list[Polyline]] = [[] for _ in levels]
    if len(levels) == 0 or len(faces) == 0:
        return out
    order = np.argsort(levels)
    lv = levels[order]
    # keep vertex values off the levels: a value equal to a level counts as just above it
    span = max(float(np.ptp(f)), 1e-12)
    g = f.astype(np.float64).copy()
    at = np.searchsorted(lv, g)
    hit = (at < len(lv)) & (np.abs(lv[np.minimum(at, len(lv) - 1)] - g) <= 1e-12 * span)
    g[hit] += 2e-12 * span
    fv = g[faces]
    lo_i = np.searchsorted(lv, fv.min(1), side="right")      # first level above the face's min
    hi_i = np.searchsorted(lv, fv.max(1), side="left")       # levels below the face's max
    count = np.maximum(hi_i - lo_i, 0)
    face = np.repeat(np.arange(len(faces)), count)
    if len(face) == 0:
        return out
    start = np.repeat(np.cumsum(count) - count, count)
    li = np.repeat(lo_i, count) + (np.arange(len(face)) - start)
    L = lv[li]
    tri = faces[face]
    val = g[tri]
    above = val > L[:, None]
    n_above = above.sum(1)
    lone_is_above = n_above == 1
    lone = np.where(lone_is_above, np.argmax(above, 1), np.argmax(~above, 1))
    r = (lone[:, None] + np.arange(3)[None]) % 3
    a, b, c = (np.take_along_axis(tri, r[:, k:k + 1], 1)[:, 0] for k in range(3))
    # crossing points on edges (a, b) and (c, a); the higher side on the left
    e1 = np.stack([a, b], 1)
    e2 = np.stack([c, a], 1)
    first = np.where(lone_is_above[:, None], e1, e2)
    second = np.where(lone_is_above[:, None], e2, e1)

    def key(e: np.ndarray) -> np.ndarray:
        lo, hi = np.minimum(e[:, 0], e[:, 1]), np.maximum(e[:, 0], e[:, 1])
        return (li.astype(np.int64) * n + lo) * n + hi

    k_start, k_end = key(first), key(second)
    s = len(face)
    srt = np.argsort(k_start)
    pos = np.minimum(np.searchsorted(k_start[srt], k_end), s - 1)
    cand = srt[pos]
    succ = np.where(k_start[cand] == k_end, cand, -1)
    pred = np.full(s, -1)
    pred[succ[succ >= 0]] = np.flatnonzero(succ >= 0)
    # chains: components of the successor graph
    src = np.flatnonzero(succ >= 0)
    G = coo_matrix((np.ones(len(src)), (src, succ[src])), shape=(s, s))
    ncomp, comp = connected_components(G, directed=True, connection="weak")
    has_head = np.zeros(ncomp, dtype=bool)
    has_head[comp[pred < 0]] = True
    # a closed chain: cut it before its lowest segment index
    low = np.full(ncomp, s)
    np.minimum.at(low, comp, np.arange(s))
    closed_comp = ~has_head
    cut = low[closed_comp]
    nxt = succ.copy()
    nxt[pred[cut]] = -1
    # list ranking: distance to the chain's end
    dist = (nxt >= 0).astype(np.int64)
    jump = nxt.copy()
    while (jump >= 0).any():
        ok = jump >= 0
        dist[ok] += dist[jump[ok]]
        jump[ok] = jump[jump[ok]]
    rank_order = np.lexsort((-dist, comp))

    def point(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fa, fb = g[e[:, 0]], g[e[:, 1]]
        t = (L - fa) / (fb - fa)
        return (1 - t)[:, None] * vertices[e[:, 0]] + t[:, None] * vertices[e[:, 1]], t

    p_start, t_start = point(first)
    p_end, t_end = point(second)
    bounds = np.flatnonzero(np.diff(comp[rank_order])) + 1
    for chunk in np.split(rank_order, bounds):
        cid = comp[chunk[0]]
        closed = bool(closed_comp[cid])
        pts, ed, wt = p_start[chunk], first[chunk], t_start[chunk]
        if not closed:
            pts = np.vstack([pts, p_end[chunk[-1:]]])
            ed = np.vstack([ed, second[chunk[-1:]]])
            wt = np.concatenate([wt, t_end[chunk[-1:]]])
        level_index = order[li[chunk[0]]]
        out[level_index].append(Polyline(pts, closed, float(levels[level_index]), ed, wt))
    for k in range(len(out)):
        out[k].sort(key=lambda p: -len(p.points))
    return out
