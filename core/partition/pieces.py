"""Pieces of the model as closed solids (manifold3d): plane splits, re-joining what a plane cut
off but does not belong to the part, which input vertices each piece holds, the seams measured on
a piece, and the ``Workshop`` that keeps the pieces under stable ids while they are cut."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import TesseraError
from ..geometry.cad import from_manifold, to_manifold
from .cuts import section_length


@dataclass
class Piece:
    """A closed solid. manifold : manifold3d.Manifold (mm); vertices : (h,) int, the input mesh
    vertices it holds (on its surface)."""

    manifold: object
    vertices: np.ndarray

    @property
    def volume(self) -> float:
        return float(self.manifold.volume())

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (k, 3) mm, faces (f, 3))."""
        m = from_manifold(self.manifold)
        return m.vertices, m.faces


def close_holes(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Close every boundary loop with a fan around its centroid (a scan's holes, a game model's
    open eyes): (vertices (n + h, 3) with the input's first, faces, the number of holes closed).
    A closed mesh comes back unchanged."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(he, axis=1)
    base = int(V.shape[0]) + 1
    k = key[:, 0] * base + key[:, 1]
    _, inv, cnt = np.unique(k, return_inverse=True, return_counts=True)
    border = he[cnt[inv.ravel()] == 1]                    # directed as in their faces
    if len(border) == 0:
        return V, F, 0
    nxt: dict[int, list[int]] = {}
    for a, b in border.tolist():
        nxt.setdefault(a, []).append(b)
    used: set[tuple[int, int]] = set()
    new_v, new_f = [], []
    for a0, b0 in border.tolist():
        if (a0, b0) in used:
            continue
        loop, a, b = [], a0, b0
        while (a, b) not in used:
            used.add((a, b))
            loop.append(a)
            options = [x for x in nxt.get(b, []) if (b, x) not in used]
            if not options:
                break
            a, b = b, options[0]
        if len(loop) < 3:
            continue
        c = len(V) + len(new_v)
        new_v.append(V[loop].mean(axis=0))
        ring = loop + [loop[0]]
        new_f += [[ring[i + 1], ring[i], c] for i in range(len(loop))]
    if not new_v:
        return V, F, 0
    return np.vstack([V, new_v]), np.vstack([F, np.asarray(new_f, dtype=np.int64)]), len(new_v)


def whole(vertices: np.ndarray, faces: np.ndarray) -> Piece:
    """The model as one piece (overlapping bodies united); TesseraError when it is not a closed
    manifold surface."""
    import manifold3d as m3d

    man = to_manifold(vertices, faces)
    if man.status() != m3d.Error.NoError or man.is_empty():
        raise TesseraError(f"the model is not a closed manifold solid ({man.status()}): repair it first "
                           "(tessera info MESH lists what is wrong; --repair auto fixes most)")
    bodies = man.decompose()
    if len(bodies) > 1:
        man = m3d.Manifold.batch_boolean(bodies, m3d.OpType.Add)
    man = man.as_original()           # its faces keep this id through splits: cut faces get others
    if not man.volume() > 0:
        size = np.ptp(np.asarray(vertices), axis=0)
        raise TesseraError(f"the model encloses no volume (its box is {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} "
                           "mm): partitioning needs a solid; give it thickness (e.g. Solidify in Blender) first")
    return Piece(man, np.arange(len(vertices)))


def _owned(component, points: np.ndarray, candidates: np.ndarray, tol: float) -> np.ndarray:
    """The candidates (input vertex ids) whose points lie on the component's surface vertices."""
    if len(candidates) == 0:
        return candidates
    v = np.asarray(component.to_mesh64().vert_properties[:, :3], dtype=np.float64)
    if len(v) == 0:
        return candidates[:0]
    d, _ = cKDTree(v).query(points[candidates], distance_upper_bound=tol)
    return candidates[np.isfinite(d)]


def components(piece: Piece, man, points: np.ndarray, tol: float) -> list[Piece]:
    """The connected components of a manifold cut from ``piece``, each with its input vertices."""
    out = []
    for c in man.decompose():
        if c.is_empty() or c.volume() <= 0:
            continue
        out.append(Piece(c, _owned(c, points, piece.vertices, tol)))
    return out


def split(piece: Piece, normal: np.ndarray, offset: float, points: np.ndarray, tol: float
          ) -> tuple[list[Piece], list[Piece]]:
    """Split by the plane ``x . normal = offset``: (components on the + side, on the - side)."""
    n = np.asarray(normal, dtype=np.float64)
    pos, neg = piece.manifold.split_by_plane(tuple(float(x) for x in n), float(offset))
    return components(piece, pos, points, tol), components(piece, neg, points, tol)


def seam_length(piece: Piece, surface_id: int) -> float:
    """Length (mm) of the piece's seams: the edges between a face of the model's own surface
    (manifold3d original id ``surface_id``) and a cut face."""
    mesh = piece.manifold.to_mesh64()
    F = np.asarray(mesh.tri_verts, dtype=np.int64)
    V = np.asarray(mesh.vert_properties[:, :3], dtype=np.float64)
    if len(F) == 0:
        return 0.0
    run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3
    run_ids = np.asarray(mesh.run_original_id, dtype=np.int64)
    original = np.zeros(len(F), dtype=bool)
    for k, rid in enumerate(run_ids):
        if rid == surface_id:
            original[run_index[k]:run_index[k + 1]] = True
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e.sort(axis=1)
    flag = np.tile(original, 3)
    key = e[:, 0] * (len(V) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, flag, e = key[order], flag[order], e[order]
    same = key[1:] == key[:-1]
    mixed = same & (flag[1:] != flag[:-1])
    pairs = e[1:][mixed]
    return float(np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1).sum())


def join(pieces: list[Piece]) -> Piece:
    """The union of pieces that touch along a common cut (their input vertices together)."""
    import manifold3d as m3d

    if len(pieces) == 1:
        return pieces[0]
    man = m3d.Manifold.batch_boolean([p.manifold for p in pieces], m3d.OpType.Add)
    return Piece(man, np.unique(np.concatenate([p.vertices for p in pieces])))


class Workshop:
    """The pieces while they are being cut, with stable ids. V : (n, 3) the input vertices (mm);
    pieces : id -> Piece; surface_id : manifold3d's original id of the model's own faces."""

    def __init__(self, V: np.ndarray, F: np.ndarray):
        self.V = V
        self.tol = max(1e-7, 1e-9 * float(np.linalg.norm(np.ptp(V, axis=0))))
        self.pieces: dict[int, Piece] = {0: whole(V, F)}
        self.surface_id = int(self.pieces[0].manifold.original_id())
        self.next_id = 1

    def holder(self, vertices: np.ndarray) -> int:
        best, hit = -1, -1
        for pid, p in self.pieces.items():
            h = int(np.isin(vertices, p.vertices, assume_unique=False).sum())
            if h > hit:
                best, hit = pid, h
        return best

    def cut(self, pid: int, normal: np.ndarray, offset: float, child_vertices: np.ndarray,
            pieces: int | None = None) -> tuple[int, list[int]] | None:
        """Split piece pid by the plane; the + component holding most of child_vertices becomes a
        new piece; the rest is joined back (one piece per connected remainder). Returns (child id,
        remainder ids) or None when the plane does not split it, or would leave more than
        ``pieces`` pieces (None: any number)."""
        piece = self.pieces[pid]
        pos, neg = split(piece, normal, offset, self.V, self.tol)
        if not pos or not neg:
            return None
        hits = [int(np.isin(c.vertices, child_vertices).sum()) for c in pos]
        k = int(np.argmax(hits))
        child = pos[k]
        rest = join(neg + [c for i, c in enumerate(pos) if i != k])
        bodies = rest.manifold.decompose()
        if pieces is not None and 1 + len(bodies) > pieces:
            return None
        comps = [rest] if len(bodies) == 1 else components(rest, rest.manifold, self.V, self.tol)
        del self.pieces[pid]
        cid = self.next_id
        self.next_id += 1
        self.pieces[cid] = child
        rest_ids = []
        comps.sort(key=lambda c: -c.volume)
        for i, c in enumerate(comps):
            rid = pid if i == 0 else self.next_id
            if i:
                self.next_id += 1
            self.pieces[rid] = c
            rest_ids.append(rid)
        return cid, rest_ids


def section_after_cut(work: Workshop, b: int, normal: np.ndarray, offset: float) -> float:
    """Seam length of a plane cut between two finished pieces: the section of piece b's surface
    just above the plane (its cut face's boundary)."""
    v, f = work.pieces[b].mesh()
    s = v @ normal - offset - 1e-6 * max(1.0, float(np.ptp(v)))
    return section_length(v, f, s)
