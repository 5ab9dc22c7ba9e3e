"""Conforming refinement of long edges (red-green splitting), keeping the input vertices.

Layered fields cannot cross triangles much wider than their band (fronts get pinned on the
lattice), so the growth runs on a copy of the mesh whose long edges are split at their
midpoints. Input vertices keep their indices ``0..n-1``; new vertices are appended, so any
per-vertex result on the refined mesh restricts to the input mesh by slicing ``[:n]``.
"""

from __future__ import annotations

import numpy as np

from .operators import unique_pairs


def _face_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique edges (e, 2), per face the index of its edges (a,b), (b,c), (c,a): (m, 3), and
    how many faces use each edge (e,)."""
    fe = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    fe = np.sort(fe, axis=1)
    edges, inverse, uses = unique_pairs(fe, return_inverse=True, return_counts=True)
    return edges, inverse.reshape(-1, 3), uses


def _split_once(vertices: np.ndarray, faces: np.ndarray, max_length: float,
                boundary_only: bool = False) -> tuple[np.ndarray, np.ndarray, bool]:
    edges, fe, uses = _face_edges(faces)
    length = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    marked = (length > max_length) & ((uses == 1) if boundary_only else True)
    if not marked.any():
        return vertices, faces, False
    mid_index = np.full(len(edges), -1, dtype=np.int64)
    mid_index[marked] = len(vertices) + np.arange(int(marked.sum()))
    new_vertices = np.concatenate([vertices, 0.5 * (vertices[edges[marked, 0]] + vertices[edges[marked, 1]])])

    m = mid_index[fe]                     # (m, 3) midpoint of edge k or -1
    count = (m >= 0).sum(axis=1)
    out = [faces[count == 0]]
    # rotate each face so its pattern is canonical: r = first marked edge (1 or 3 marked) or
    # the edge after the unmarked one (2 marked, so edges r and r+1 are marked)
    first_marked = np.argmax(m >= 0, axis=1)
    unmarked = np.argmax(m < 0, axis=1)
    r = np.where(count == 2, (unmarked + 1) % 3, first_marked)
    idx = (r[:, None] + np.arange(3)[None, :]) % 3
    f = np.take_along_axis(faces, idx, axis=1)
    mm = np.take_along_axis(m, idx, axis=1)
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    m0, m1, m2 = mm[:, 0], mm[:, 1], mm[:, 2]

    one = count == 1
    out += [np.stack([a, m0, c], 1)[one], np.stack([m0, b, c], 1)[one]]
    two = count == 2
    d_a_m1 = np.linalg.norm(new_vertices[a] - new_vertices[np.maximum(m1, 0)], axis=1)
    d_m0_c = np.linalg.norm(new_vertices[np.maximum(m0, 0)] - new_vertices[c], axis=1)
    diag_a = two & (d_a_m1 <= d_m0_c)
    diag_c = two & ~(d_a_m1 <= d_m0_c)
    out += [np.stack([m0, b, m1], 1)[two],
            np.stack([a, m0, m1], 1)[diag_a], np.stack([a, m1, c], 1)[diag_a],
            np.stack([a, m0, c], 1)[diag_c], np.stack([m0, m1, c], 1)[diag_c]]
    three = count == 3
    out += [np.stack([a, m0, m2], 1)[three], np.stack([m0, b, m1], 1)[three],
            np.stack([m2, m1, c], 1)[three], np.stack([m0, m1, m2], 1)[three]]
    return new_vertices, np.concatenate(out).astype(np.int64), True


def refine_long_edges(vertices: np.ndarray, faces: np.ndarray, max_length: float,
                      max_passes: int = 12, boundary_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Split edges longer than ``max_length`` until none is left (or max_passes is reached).

    vertices : (n, 3) float, mm; faces : (m, 3) int; max_length : mm; boundary_only : split
    only edges on the mesh's boundary (used by one face).
    returns : (n', 3) vertices with the first n unchanged, (m', 3) faces, same orientation.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    for _ in range(max_passes):
        v, f, changed = _split_once(v, f, max_length, boundary_only)
        if not changed:
            break
    return v, f
