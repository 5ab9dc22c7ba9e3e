"""Separate pieces too small for a cell: set aside before a decomposition, kept as solid parts.

A model from a scan or a character rig often comes in many pieces (eyes, teeth, buttons). A
piece with less area than ``SMALL_PIECE_SHARE`` of a cell (the surface's area over the cells
asked for) cannot hold a shell and a skeleton around it. Before decomposing, such pieces are
taken out of the mesh; a closed one is printed as it is (a solid part of its own), an open one
(a sheet, no inside) is dropped. Both are listed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

SMALL_PIECE_SHARE = 0.5  # a piece under this share of the mean cell area gets no cell


@dataclass(frozen=True)
class SetAside:
    """What was taken out: closed pieces as (vertices (k, 3) mm, faces (f, 3)) solids, and one
    JSON-ready entry per piece (index, faces, area_mm2, closed, what happened, centre_mm)."""

    solids: list[tuple[np.ndarray, np.ndarray]]
    entries: list[dict]

    def parts(self) -> list:
        """The closed pieces as closed solid Parts ``solid_KK`` (cell -1), checked with manifold3d."""
        from .parts import _solid_part

        return [_solid_part(f"solid_{k:02d}", v, f, -1, f"separate piece {k}") for k, (v, f) in enumerate(self.solids)]

    def line(self) -> str:
        kept = sum(e["closed"] for e in self.entries)
        return (f"{len(self.entries)} separate piece(s) set aside (too small for a cell, or no room in them): {kept} "
                f"closed, printed as "
                f"solid parts of their own; {len(self.entries) - kept} open, dropped (see pieces_set_aside)")


def _face_pieces(faces: np.ndarray, n: int) -> np.ndarray:
    """(m,) piece of each face, pieces joined through shared vertices."""
    m = len(faces)
    incidence = sparse.coo_matrix((np.ones(3 * m, dtype=np.int8), (np.repeat(np.arange(m), 3), faces.ravel())),
                                  shape=(m, n)).tocsr()
    return csgraph.connected_components(incidence @ incidence.T, directed=False)[1]


def _closed(faces: np.ndarray) -> bool:
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return bool(np.all(np.unique(edges, axis=0, return_counts=True)[1] == 2))


def set_aside_small_pieces(vertices: np.ndarray, faces: np.ndarray, cells: int, also=None
                           ) -> tuple[np.ndarray, np.ndarray, SetAside]:
    """The mesh without the pieces too small for a cell (see the module doc), and what was set aside.

    vertices : (n, 3) mm; faces : (m, 3); cells : the cells asked for; also : (k, 3) mm points
    whose pieces are set aside too (pieces a decomposition found no room in). The largest piece
    is always kept. Returns vertices (n', 3), faces (m', 3) renumbered, and the SetAside."""
    piece = _face_pieces(faces, len(vertices))
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    piece_area = np.bincount(piece, weights=area)
    small = piece_area < SMALL_PIECE_SHARE * area.sum() / max(int(cells), 1)
    if also is not None and len(also):
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(vertices).query(np.asarray(also, dtype=float).reshape(-1, 3))
        vertex_piece = np.zeros(len(vertices), dtype=np.int64)
        vertex_piece[faces.ravel()] = np.repeat(piece, 3)
        small[vertex_piece[nearest]] = True
    solids, entries = [], []
    for p in np.flatnonzero(small):
        mine = faces[piece == p]
        used, local = np.unique(mine, return_inverse=True)
        closed = _closed(mine)
        if closed:
            solids.append((vertices[used], local.reshape(-1, 3)))
        why = ("too small for a cell" if piece_area[p] < SMALL_PIECE_SHARE * area.sum() / max(int(cells), 1)
               else "no room in it for a shell and the skeleton")
        entries.append({"piece": int(p), "faces": int(len(mine)), "area_mm2": float(piece_area[p]), "closed": closed,
                        "why": why, "what": "printed as a solid part" if closed else "dropped (open: no inside to print)",
                        "centre_mm": [float(x) for x in vertices[used].mean(axis=0)]})
    small[int(np.argmax(piece_area))] = False
    keep = ~small[piece]
    used = np.zeros(len(vertices), dtype=bool)
    used[faces[keep]] = True
    renumber = np.cumsum(used) - 1
    return vertices[used], renumber[faces[keep]], SetAside(solids, entries)


MAX_SET_ASIDE = 8  # decompositions retried with one more piece set aside


def decompose_pieces(vertices: np.ndarray, faces: np.ndarray, cells: int, tessellate_fn, decompose_fn,
                     say=None):
    """Set aside the pieces too small for a cell, tessellate and decompose the rest; where a
    piece on its own has no room (a ``Misfit`` of kind ``isolated``), set it aside too and run
    again. ``tessellate_fn(vertices, faces)`` gives a Tessellation, ``decompose_fn(tess)`` a
    Decomposition. Returns the Decomposition with ``solids`` and ``set_aside`` filled."""
    from ..errors import Misfit

    points = np.zeros((0, 3))
    for _ in range(MAX_SET_ASIDE + 1):
        v, f, aside = set_aside_small_pieces(vertices, faces, cells, points)
        if aside.entries and say:
            say(aside.line())
        tess = tessellate_fn(v, f)
        try:
            dec = decompose_fn(tess)
        except Misfit as misfit:
            if misfit.kind != "isolated" or misfit.point is None or len(points) >= MAX_SET_ASIDE:
                raise
            points = np.vstack([points, misfit.point])
            continue
        dec.solids, dec.set_aside = aside.parts(), aside.entries
        return dec
    raise AssertionError("unreachable")
