"""Cut planes between two skeleton subgraphs: sampled around the node they share, normals in the
child's cone of print directions, the shortest perimeter that crosses no other subgraph.

Each candidate plane is measured on the input surface: the side of the plane away from the
parent, restricted to the piece being cut, falls into mesh-connected components; the child's is
the one holding most of the child's vertices. A candidate is valid when that component holds at
least half the child's vertices, nothing of subgraphs other than the child and its descendants,
and the edges the plane crosses around it end on vertices of the parent, the child or the
child's descendants only (each surface vertex knows its skeleton node, each node its subgraphs).
Its seam is the length of the plane's section through those crossed faces; candidates are ranked
by the seam plus ``support_weight`` times the child's surface that would still overhang printed
standing on the cut (mm + weight * mm^2), so that the cone's freedom goes to the child's support. Candidates sit at the
shared node and forward along the child's arcs (when every plane at the node cuts into another
subgraph); when none is valid, the shortest that still takes the child's vertices is used and
the cut is marked ``crosses``. ``Cut`` records a cut that was made (any kind).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


@dataclass
class Cut:
    """A cut between two parts: plane (point (3,), normal (3,) from parent into child), seam (mm),
    the parts' ids and how it came about ('skeleton', 'resplit', 'build_volume')."""

    point: np.ndarray
    normal: np.ndarray
    perimeter: float
    parent: int
    child: int
    kind: str = "skeleton"
    crosses: bool = False
    connector: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CutPlane:
    """A plane ``x . normal = offset`` (normal unit, pointing into the child), the point it was
    sampled at (3,) mm, its seam length (mm) on the input surface, the child's surface vertices it
    takes (h,) int and whether it crosses another subgraph."""

    point: np.ndarray
    normal: np.ndarray
    offset: float
    perimeter: float
    child_vertices: np.ndarray
    crosses: bool


def section_length(vertices: np.ndarray, faces: np.ndarray, s: np.ndarray, face_mask: np.ndarray | None = None) -> float:
    """Length (mm) of the zero level of the signed distances s (n,) through the faces (m, 3)
    (only the faces in face_mask (m,) bool when given)."""
    f = faces if face_mask is None else faces[face_mask]
    if len(f) == 0:
        return 0.0
    sf = s[f]
    pos = sf > 0
    crossed = pos.any(axis=1) & ~pos.all(axis=1)
    f, sf, pos = f[crossed], sf[crossed], pos[crossed]
    if len(f) == 0:
        return 0.0
    pts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        sa, sb = sf[:, a], sf[:, b]
        t = np.clip(sa / np.where(sa - sb == 0, 1e-300, sa - sb), 0.0, 1.0)
        p = vertices[f[:, a]] + t[:, None] * (vertices[f[:, b]] - vertices[f[:, a]])
        pts.append((p, pos[:, a] != pos[:, b]))
    # two of the three edges cross; order them
    P = np.stack([p for p, _ in pts], axis=1)             # (c, 3, 3)
    M = np.stack([m for _, m in pts], axis=1)             # (c, 3)
    idx = np.argsort(~M, axis=1, kind="stable")[:, :2]
    A = P[np.arange(len(P)), idx[:, 0]]
    B = P[np.arange(len(P)), idx[:, 1]]
    return float(np.linalg.norm(A - B, axis=1).sum())


class CutSearch:
    """Candidate cuts on one input surface. vertices (n, 3) mm, faces (m, 3), edges (e, 2) the
    mesh's unique edges, vertex_sub (n, S) bool: the subgraphs at each vertex's node."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray, vertex_sub: np.ndarray,
                 overhang_deg: float = 45.0, support_weight: float = 10.0):
        from ..mesh.operators import face_areas
        from .overhang import face_normals

        self.V, self.F, self.E = vertices, faces, edges
        self.vsub = vertex_sub
        self.n = len(vertices)
        self.normals = face_normals(vertices, faces)
        self.areas = face_areas(vertices, faces)
        self.cos = float(np.cos(np.radians(overhang_deg)))
        self.support_weight = float(support_weight)

    def evaluate(self, point: np.ndarray, normal: np.ndarray, in_piece: np.ndarray, child: int,
                 child_side: np.ndarray, crossing_ok: np.ndarray) -> tuple[float, np.ndarray, bool] | None:
        """(perimeter, child's vertices, valid) of one plane, or None when it does not take the
        child. in_piece (n,) bool; child_side, crossing_ok (S,) bool: subgraphs allowed in the
        child's component and at the crossed edges' far ends."""
        s = (self.V - point) @ normal
        plus = (s > 0) & in_piece
        e = self.E
        keep = plus[e[:, 0]] & plus[e[:, 1]]
        ek = e[keep]
        g = sp.coo_matrix((np.ones(len(ek)), (ek[:, 0], ek[:, 1])), shape=(self.n, self.n))
        _, comp = connected_components(g, directed=False)
        mine = plus & self.vsub[:, child]
        total = int((self.vsub[:, child] & in_piece).sum())
        if not mine.any() or total == 0:
            return None
        c = np.bincount(comp[mine]).argmax()
        C = plus & (comp == c)
        if (C & self.vsub[:, child]).sum() < 0.5 * total:
            return None
        valid = True
        # a vertex of C is allowed when its node touches the child or its descendants
        if not (self.vsub[C] & child_side).any(axis=1).all():
            valid = False
        # crossed edges: one end in C, the other on the minus side
        cross = C[e[:, 0]] ^ C[e[:, 1]]
        ce = e[cross]
        far = np.where(C[ce[:, 0]], ce[:, 1], ce[:, 0])
        far = far[in_piece[far] & (s[far] <= 0)]
        if len(far) and not (self.vsub[far] & crossing_ok).any(axis=1).all():
            valid = False
        fmask = C[self.F].any(axis=1) & in_piece[self.F].all(axis=1)
        per = section_length(self.V, self.F, s, fmask)
        inside = C[self.F].all(axis=1)
        support = float(self.areas[inside & (self.normals @ normal < -self.cos)].sum())
        return per + self.support_weight * support, np.flatnonzero(C), valid, per

    def best(self, points: np.ndarray, normals: np.ndarray, in_piece: np.ndarray, child: int,
             child_side: np.ndarray, crossing_ok: np.ndarray, keep: int = 6) -> list[CutPlane]:
        """Up to ``keep`` cuts, best first: the valid ones at the first point along the path
        (points (p, 3)) that has any, by score, over normals (q, 3); when no point has a valid
        one, the candidates that take the child (``crosses``). Empty when no plane takes it."""
        fallback: list[tuple] = []
        for p in points:
            valid_here: list[tuple] = []
            for n in normals:
                r = self.evaluate(p, n, in_piece, child, child_side, crossing_ok)
                if r is None:
                    continue
                score, verts, valid, per = r
                (valid_here if valid else fallback).append((score, p, n, verts, per))
            if valid_here:                       # forward tracing: the first node along the path that works
                valid_here.sort(key=lambda c: c[0])
                return [self._plane(c, False) for c in valid_here[:keep]]
        fallback.sort(key=lambda c: c[0])
        return [self._plane(c, True) for c in fallback[:keep]]

    @staticmethod
    def _plane(c: tuple, crosses: bool) -> CutPlane:
        _, p, n, verts, per = c
        return CutPlane(np.asarray(p, dtype=np.float64), np.asarray(n, dtype=np.float64), float(n @ p), float(per),
                        verts, crosses)
