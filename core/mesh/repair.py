"""Topology repair on intake: make a triangle soup a manifold surface, saying what was changed.

Runs after the vertex merge and the removal of degenerate and duplicate faces (``core.mesh.intake``):

1. non-manifold edges (used by three or more faces): at each such edge the faces are paired,
   each face running the edge one way with one running it the other way (the way two sides of
   a sheet meet), in face order; the faces left over are detached along that edge (the edge
   becomes an open boundary for them);
2. non-manifold vertices (faces around a vertex forming several fans that touch only there,
   including those the detaching made): each fan but the first gets a vertex of its own, moved
   ``SPLIT_SHIFT`` of its distance towards the fan's neighbours so that the parts no longer
   touch (a copy at the same point would be merged again by any reader that merges by
   position, such as an STL's);
3. tiny pieces: connected pieces with less than ``TINY_PIECE_SHARE`` of the total area (scanner
   debris, stray triangles) are removed.

A step that cannot finish (a fold that stays non-manifold after ``ROUNDS`` rounds) removes the
faces still at fault. Everything is pure numpy/scipy, so the result is the same in every
process (the CLI, MeshLab's Python, FreeCAD's). Each change is a :class:`Repair` with its
count and a few places in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

SPLIT_SHIFT = 0.01  # share of the way towards its fan's neighbours that a split vertex copy moves
TINY_PIECE_SHARE = 1e-4  # pieces with less than this share of the total area are removed
ROUNDS = 3  # rounds of edge pairing and vertex splitting before what is left is removed
PLACES = 3  # places (mm) listed per repair


@dataclass(frozen=True)
class Repair:
    """One kind of change made on intake.

    kind : ``non_manifold_edges``, ``non_manifold_vertices``, ``tiny_pieces`` or ``faces_removed``
    count : how many edges, vertices, pieces or faces
    detail : what was done, in words
    where : up to PLACES points (mm) where it was done
    """

    kind: str
    count: int
    detail: str
    where: tuple[tuple[float, float, float], ...] = ()

    def to_dict(self) -> dict:
        return {"kind": self.kind, "count": self.count, "detail": self.detail,
                "where_mm": [list(p) for p in self.where]}

    def line(self) -> str:
        at = f" (first at {', '.join(_fmt(p) for p in self.where[:1])})" if self.where else ""
        return f"repaired: {self.detail}{at}"


def _fmt(p) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in p) + ") mm"


def _places(points: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    return tuple(tuple(float(x) for x in p) for p in np.asarray(points).reshape(-1, 3)[:PLACES])


@dataclass(frozen=True)
class RepairResult:
    """vertices (n', 3) mm; faces (m', 3); origin (n',) int64: the vertex of the mesh given
    that each vertex came from (split copies share their original's); repairs: what changed."""

    vertices: np.ndarray
    faces: np.ndarray
    origin: np.ndarray
    repairs: tuple[Repair, ...]


class _Edges:
    """Half-edges ``h = 3 * face + k`` (``faces[face, k]`` to ``faces[face, (k + 1) % 3]``)
    grouped by undirected edge."""

    def __init__(self, faces: np.ndarray, n: int) -> None:
        self.tail = faces.ravel()
        self.head = np.roll(faces, -1, axis=1).ravel()
        keys = np.minimum(self.tail, self.head) * n + np.maximum(self.tail, self.head)
        self.order = np.argsort(keys, kind="stable")
        sorted_keys = keys[self.order]
        starts = np.ones(len(keys), dtype=bool)
        starts[1:] = sorted_keys[1:] != sorted_keys[:-1]
        self.start = np.flatnonzero(starts)
        self.uses = np.diff(np.append(self.start, len(keys)))

    def joined_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h1, h2, crowded): the half-edge pairs that join faces, and the edges (first
        half-edge of each) used by more than two faces. Two uses join; at a crowded edge, each
        forward half-edge joins the next backward one in face order, the rest join nothing."""
        two = self.start[self.uses == 2]
        h1, h2 = [self.order[two]], [self.order[two + 1]]
        crowded = np.flatnonzero(self.uses > 2)
        for e in crowded:
            hs = self.order[self.start[e]:self.start[e] + self.uses[e]]
            forward = hs[self.tail[hs] < self.head[hs]]
            backward = hs[self.tail[hs] > self.head[hs]]
            k = min(len(forward), len(backward))
            h1.append(forward[:k])
            h2.append(backward[:k])
        return np.concatenate(h1), np.concatenate(h2), self.order[self.start[crowded]]


def _head_corner(h: np.ndarray) -> np.ndarray:
    """The corner at the head of half-edge ``h``: the next corner of its face."""
    return h - h % 3 + (h % 3 + 1) % 3


def _fans(faces: np.ndarray, n: int, h1: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """(3m,) fan id of each corner: corners of one vertex joined across the joined pairs."""
    edges = _Edges(faces, n)
    same = edges.tail[h1] == edges.tail[h2]
    at_tail = np.where(same, h2, _head_corner(h2))
    at_head = np.where(same, _head_corner(h2), h2)
    rows = np.concatenate([h1, _head_corner(h1)])
    cols = np.concatenate([at_tail, at_head])
    corners = 3 * len(faces)
    graph = sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(corners, corners))
    return csgraph.connected_components(graph, directed=False)[1]


def _split_fans(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int, np.ndarray]:
    """One round: pair crowded edges, give every fan of a vertex its own vertex.

    Returns vertices, faces, origin, crowded edges seen, vertices split, and the places of the
    split vertices (mm)."""
    n = len(vertices)
    edges = _Edges(faces, n)
    h1, h2, crowded = edges.joined_pairs()
    fan = _fans(faces, n, h1, h2)
    corner_vertex = faces.ravel()
    key = corner_vertex.astype(np.int64) * (3 * len(faces)) + fan
    unique_keys, corner_group = np.unique(key, return_inverse=True)
    group_vertex = unique_keys // (3 * len(faces))
    fans_of = np.bincount(group_vertex, minlength=n)
    split = np.flatnonzero(fans_of > 1)
    if not len(split):
        return vertices, faces, origin, len(crowded), 0, np.zeros((0, 3))
    # the first group of each vertex keeps the vertex; the others become new vertices
    first = np.ones(len(group_vertex), dtype=bool)
    first[1:] = group_vertex[1:] != group_vertex[:-1]
    new_index = np.where(first, group_vertex, 0)
    extra = np.flatnonzero(~first)
    new_index[extra] = n + np.arange(len(extra))
    out_faces = new_index[corner_group].reshape(-1, 3)
    out_vertices = np.concatenate([vertices, vertices[group_vertex[extra]]])
    out_origin = np.concatenate([origin, origin[group_vertex[extra]]])
    # move every copy of a split vertex a little towards its own fan's neighbours
    moved = np.flatnonzero(fans_of[group_vertex] > 1)
    corners_in = np.flatnonzero(np.isin(corner_group, moved))
    face_of, k = corners_in // 3, corners_in % 3
    nb = (vertices[faces[face_of, (k + 1) % 3]] + vertices[faces[face_of, (k + 2) % 3]]) / 2
    g = corner_group[corners_in]
    towards = np.zeros((len(group_vertex), 3))
    count = np.bincount(g, minlength=len(group_vertex)).astype(float)
    for axis in range(3):
        towards[:, axis] = np.bincount(g, weights=nb[:, axis], minlength=len(group_vertex))
    targets = new_index[moved]
    centre = towards[moved] / count[moved, None]
    out_vertices[targets] += SPLIT_SHIFT * (centre - out_vertices[targets])
    return out_vertices, out_faces, out_origin, len(crowded), len(split), vertices[split]


def _still_crowded_faces(faces: np.ndarray, n: int) -> np.ndarray:
    """(m,) bool: faces on an edge used by more than two faces."""
    edges = _Edges(faces, n)
    bad = np.zeros(len(faces), dtype=bool)
    for e in np.flatnonzero(edges.uses > 2):
        bad[edges.order[edges.start[e]:edges.start[e] + edges.uses[e]] // 3] = True
    return bad


def _area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def repair_topology(vertices: np.ndarray, faces: np.ndarray) -> RepairResult:
    """Make a merged, clean triangle mesh manifold (see the module doc).

    vertices : (n, 3) float64 mm, every vertex used by a face; faces : (m, 3) int64, no
    degenerate or duplicate faces. The result has every vertex used; ``origin`` maps back.
    """
    repairs: list[Repair] = []
    origin = np.arange(len(vertices), dtype=np.int64)
    crowded_first = None
    split_total, split_places = 0, np.zeros((0, 3))
    for _ in range(ROUNDS):
        if crowded_first is None:
            edges = _Edges(faces, len(vertices))
            bad = np.flatnonzero(edges.uses > 2)
            crowded_first = (len(bad), vertices[edges.tail[edges.order[edges.start[bad]]]])
        vertices, faces, origin, _, split, places = _split_fans(vertices, faces, origin)
        if not split:
            break
        split_total += split
        split_places = np.concatenate([split_places, places])
    if crowded_first[0]:
        repairs.append(Repair("non_manifold_edges", crowded_first[0],
                              f"{crowded_first[0]} non-manifold edges (used by 3 or more faces): the faces paired "
                              f"two by two at each, the others detached along it", _places(crowded_first[1])))
    left = _still_crowded_faces(faces, len(vertices))
    if left.any():
        repairs.append(Repair("faces_removed", int(left.sum()),
                              f"{int(left.sum())} faces removed that stayed on non-manifold edges after "
                              f"{ROUNDS} rounds of splitting", _places(vertices[faces[left, 0]])))
        faces = faces[~left]
        vertices, faces, origin, _, split, places = _split_fans(vertices, faces, origin)
        split_total += split
        split_places = np.concatenate([split_places, places])
    if split_total:
        repairs.append(Repair("non_manifold_vertices", split_total,
                              f"{split_total} non-manifold vertices (separate fans of faces touching at one "
                              f"point) split, each copy moved {SPLIT_SHIFT:g} of the way into its own fan",
                              _places(split_places)))
    faces, tiny = _drop_tiny_pieces(vertices, faces)
    if tiny is not None:
        repairs.append(tiny)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    renumber = np.cumsum(used) - 1
    return RepairResult(np.ascontiguousarray(vertices[used]), renumber[faces], origin[used], tuple(repairs))


def _drop_tiny_pieces(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, Repair | None]:
    """Remove connected pieces (through shared vertices) below TINY_PIECE_SHARE of the area."""
    m = len(faces)
    rows = np.repeat(np.arange(m), 3)
    graph = sparse.coo_matrix((np.ones(3 * m, dtype=np.int8), (rows, faces.ravel())),
                              shape=(m, len(vertices))).tocsr()
    n_pieces, label = csgraph.connected_components(graph @ graph.T, directed=False)
    if n_pieces < 2:
        return faces, None
    area = _area(vertices, faces)
    piece_area = np.bincount(label, weights=area, minlength=n_pieces)
    tiny = piece_area < TINY_PIECE_SHARE * area.sum()
    if not tiny.any() or tiny.all():
        return faces, None
    gone = tiny[label]
    centres = np.array([vertices[faces[label == p]].reshape(-1, 3).mean(axis=0) for p in np.flatnonzero(tiny)[:PLACES]])
    share = piece_area[tiny].sum() / area.sum()
    return faces[~gone], Repair("tiny_pieces", int(tiny.sum()),
                                f"{int(tiny.sum())} tiny separate pieces removed ({int(gone.sum())} faces, "
                                f"{100 * share:.3g}% of the area; each below {100 * TINY_PIECE_SHARE:g}%)",
                                _places(centres))
