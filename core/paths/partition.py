"""Saddle partitioning: cut the surface at the isolines through the field's saddles into parts
that each print as one uninterrupted path per layer (mm).

For each saddle (lowest value first) the mesh is split exactly along the level of the saddle
(``core.geometry.isolines.split_by_level``); the crossing points on the saddle's own edges are
merged into it (other values near the level first move off it by PUSH, so no
crossing makes a sliver), so the cut passes through the saddle, and only the isoline piece that goes
through the saddle cuts (other pieces of the same level do not). Parts are the pieces of the
face graph across uncut edges. For each part, the cuts it lies above are its lower boundary and
those it lies below its upper boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..geometry.isolines import split_by_level


@dataclass(frozen=True)
class Partition:
    """The mesh cut at saddles.

    vertices (n', 3) mm, the input's n vertices first; faces (m', 3); u (n',) the field on it;
    part (m',) int, the part of each face; cuts: per cut, its edges (k, 2) vertex pairs and its
    level; lower / upper: per part, a list of (cut index) it lies above / below; saddles: the
    saddle vertex of each cut.
    """

    vertices: np.ndarray
    faces: np.ndarray
    u: np.ndarray
    part: np.ndarray
    cuts: list[tuple[np.ndarray, float]]
    lower: list[list[int]]
    upper: list[list[int]]
    saddles: list[int]

    @property
    def parts(self) -> int:
        return int(self.part.max()) + 1 if len(self.part) else 0


#: values this near the level (a fraction of the median change of the field along an edge) move off it
PUSH = 0.2


def _face_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges of each face, (k, k+1) for k = 0, 1, 2: sorted vertex pairs (3m, 2), the face
    of each (3m,) and the face's third vertex (3m,)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    owner = np.tile(np.arange(len(faces)), 3)
    return np.sort(e, axis=1), owner, third


def _cut_once(vertices: np.ndarray, faces: np.ndarray, u: np.ndarray, s: int):
    """Split at u == u[s] through vertex s; returns vertices, faces, u, the cut's edges (k, 2)."""
    c = float(u[s])
    # values near the level move off it (to their own side) by PUSH of an edge's typical change,
    # so that no crossing lands near a vertex: no slivers for the parts' operators
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    delta = PUSH * float(np.median(np.abs(u[e[:, 0]] - u[e[:, 1]])))
    u = u.copy()
    near = np.abs(u - c) < delta
    near[s] = False
    u[near] = c + np.where(u[near] >= c, delta, -delta)
    split = split_by_level(vertices, faces, u, c, snap=1e-9 * max(float(np.ptp(u)), 1e-12))
    n = len(vertices)
    V = split.vertices
    U = split.interpolate(u)
    U[n:] = c
    remap = np.arange(len(V))
    on_s = (split.parents == s).any(axis=1)
    remap[n + np.flatnonzero(on_s)] = s
    F = remap[split.faces]
    ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    F, above = F[ok], split.above[ok]
    U[s] = c
    # isoline edges: shared by a face above and a face below
    e, owner, _ = _face_edges(F)
    key = e[:, 0].astype(np.int64) * len(V) + e[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    fa, fb = owner[order[pair]], owner[order[pair + 1]]
    iso = pair[above[fa] != above[fb]]
    iso_edges = e[order[iso]]
    if len(iso_edges) == 0:
        return V, F, U, iso_edges
    # keep the isoline piece through s
    G = sp.coo_matrix((np.ones(len(iso_edges)), (iso_edges[:, 0], iso_edges[:, 1])), shape=(len(V), len(V)))
    _, lab = connected_components(G, directed=False)
    mine = lab[iso_edges[:, 0]] == lab[s]
    return V, F, U, iso_edges[mine]


def partition(vertices: np.ndarray, faces: np.ndarray, u: np.ndarray, saddles: list[int]) -> Partition:
    """Cut at each saddle (vertex ids of the input) and label the parts (module doc)."""
    V, F, U = vertices, faces, u.astype(np.float64)
    cuts: list[tuple[np.ndarray, float]] = []
    used: list[int] = []
    for s in sorted(saddles, key=lambda k: u[k]):
        if any(abs(U[s] - level) <= 1e-9 for _, level in cuts) and any((edges == s).any() for edges, _ in cuts):
            continue  # already on a cut through another saddle of the same level
        V, F, U, edges = _cut_once(V, F, U, s)
        if len(edges):
            cuts.append((edges, float(U[s])))
            used.append(int(s))
    m = len(F)
    e, owner, third = _face_edges(F)
    key = e[:, 0].astype(np.int64) * len(V) + e[:, 1]
    cut_key = np.concatenate([c[:, 0].astype(np.int64) * len(V) + c[:, 1] for c, _ in cuts]) if cuts else np.zeros(0, np.int64)
    cut_of = np.concatenate([np.full(len(c), i) for i, (c, _) in enumerate(cuts)]) if cuts else np.zeros(0, np.int64)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    fa, fb = owner[order[pair]], owner[order[pair + 1]]
    is_cut = np.isin(ks[pair], cut_key)
    G = sp.coo_matrix((np.ones(int((~is_cut).sum())), (fa[~is_cut], fb[~is_cut])), shape=(m, m))
    _, part = connected_components(G, directed=False)
    n_parts = int(part.max()) + 1 if m else 0
    lower: list[set[int]] = [set() for _ in range(n_parts)]
    upper: list[set[int]] = [set() for _ in range(n_parts)]
    if len(cut_key):
        srt = np.argsort(cut_key)
        at = np.searchsorted(cut_key[srt], key)
        at = np.minimum(at, len(srt) - 1)
        hit = cut_key[srt[at]] == key
        for row in np.flatnonzero(hit):
            ci = int(cut_of[srt[at[row]]])
            p = int(part[owner[row]])
            (lower if U[third[row]] > cuts[ci][1] else upper)[p].add(ci)
    return Partition(V, F, U, part.astype(np.int64), cuts, [sorted(x) for x in lower],
                     [sorted(x) for x in upper], used)
