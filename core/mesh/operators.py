"""Discrete operators on a triangle mesh: cotangent Laplacian, lumped mass, incidence.

Conventions: ``L`` is the positive semi-definite cotangent stiffness matrix
(``L @ ones == 0``, ``x^T L x >= 0`` for clamped weights), ``mass`` the lumped (barycentric)
vertex areas, so the surface Laplacian of a field ``f`` is ``-(L @ f) / mass``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def unique_pairs(pairs: np.ndarray, return_inverse: bool = False, return_counts: bool = False):
    """``np.unique(pairs, axis=0, ...)`` for (k, 2) non-negative integer rows, through one int64 key
    per row and a sort (numpy's row-wise unique sorts structured rows, and its hashed 1-D unique
    is slower than a sort on mesh-sized arrays: both several times slower).

    Returns the unique rows (u, 2) int64 in lexicographic order, then the inverse (k,) and the
    counts (u,) if asked for, as ``np.unique`` does."""
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    base = int(p.max()) + 1 if len(p) else 1
    key = p[:, 0] * base + p[:, 1]
    if return_inverse or return_counts:
        order = np.argsort(key, kind="stable")
        key = key[order]
    else:
        key = np.sort(key)
    first = np.ones(len(key), dtype=bool)
    first[1:] = key[1:] != key[:-1]
    keys = key[first]
    rows = np.stack([keys // base, keys % base], axis=1)
    if not (return_inverse or return_counts):
        return rows
    out = [rows]
    if return_inverse:
        inverse = np.empty(len(key), dtype=np.int64)
        inverse[order] = np.cumsum(first) - 1
        out.append(inverse)
    if return_counts:
        out.append(np.diff(np.append(np.flatnonzero(first), len(key))))
    return tuple(out)


def edges_unique(faces: np.ndarray) -> np.ndarray:
    """Undirected edges of a triangle mesh.

    faces : (m, 3) int
    returns : (e, 2) int64, each row sorted (i < j), rows unique and sorted.
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    e.sort(axis=1)
    return unique_pairs(e)


def mean_edge_length(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray | None = None) -> float:
    """Mean length of the unique edges, in the vertices' units (edges: ``edges_unique(faces)`` when
    the caller has it)."""
    e = edges_unique(faces) if edges is None else edges
    return float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas. vertices : (n, 3) float; faces : (m, 3) int; returns (m,) float."""
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)


def lumped_mass(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas: a third of each incident triangle. Returns (n,) float."""
    a = face_areas(vertices, faces) / 3.0
    return np.bincount(faces.ravel(), weights=np.repeat(a, 3), minlength=len(vertices))


def cotangent_weights(vertices: np.ndarray, faces: np.ndarray, clamp: bool = True) -> sp.csr_matrix:
    """Symmetric matrix of cotangent edge weights ``w_ij = (cot a_ij + cot b_ij) / 2``.

    clamp : replace negative weights (edges opposite obtuse angles on both sides) by a tiny
        positive value. Explicit time stepping with negative weights loses the discrete maximum
        principle and oscillates; a positive weight also keeps every mesh edge in the sparsity
        pattern, which the growth code relies on to find neighbouring cells.
    returns : (n, n) csr float64, zero diagonal, one entry per mesh edge each way.
    """
    n = len(vertices)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        u = vertices[i] - vertices[o]
        v = vertices[j] - vertices[o]
        cross = np.linalg.norm(np.cross(u, v), axis=1)
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(cross, 1e-30)
        rows.append(i)
        cols.append(j)
        vals.append(0.5 * cot)
    r = np.concatenate(rows + cols)
    c = np.concatenate(cols + rows)
    w = np.concatenate(vals + vals)
    W = sp.csr_matrix((w, (r, c)), shape=(n, n))
    W.sum_duplicates()
    if clamp:
        floor = 1e-6 * max(float(np.abs(W.data).mean()), 1e-30)
        W.data = np.maximum(W.data, floor)
    return W


def stiffness(W: sp.csr_matrix) -> sp.csr_matrix:
    """Laplacian ``L = diag(W 1) - W`` (positive semi-definite for non-negative W)."""
    d = np.asarray(W.sum(axis=1)).ravel()
    return (sp.diags(d) - W).tocsr()


def vertex_face_incidence(n_vertices: int, faces: np.ndarray) -> sp.csr_matrix:
    """Binary vertex-face incidence ``M`` with ``M[v, f] = 1`` if v is a corner of f. (n, m) csr."""
    m = len(faces)
    rows = faces.ravel()
    cols = np.repeat(np.arange(m), 3)
    return sp.csr_matrix((np.ones(3 * m, dtype=np.int8), (rows, cols)), shape=(n_vertices, m))


def largest_eigenvalue(L: sp.csr_matrix, mass: np.ndarray) -> float:
    """Largest eigenvalue of ``M^-1 L`` (the generalised problem ``L x = lambda M x``)."""
    from scipy.sparse.linalg import eigsh

    s = 1.0 / np.sqrt(mass)
    A = sp.diags(s) @ L @ sp.diags(s)
    try:
        v0 = np.random.default_rng(0).standard_normal(A.shape[0])  # fixed start: reproducible dt
        val = eigsh(A, k=1, which="LA", tol=1e-3, maxiter=5000, v0=v0, return_eigenvectors=False)
        lam = float(val[0])
    except Exception:  # noqa: BLE001 - fall back to a Gershgorin bound, always valid
        lam = float(np.max(2.0 * A.diagonal()))
    return lam
