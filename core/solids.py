"""Solids from surface patches: a patch offset inward between two depths, closed by side walls.

A *slab* is the region between a surface patch moved inward along the vertex normals by
``top`` and by ``bottom`` millimetres: the top and bottom copies of the patch plus a wall
along each boundary loop. On a closed, outward-oriented mesh the slab is a closed, oriented
solid as long as the depth stays below the local radius of curvature (checked afterwards by
``check_solid``, which uses manifold3d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TesseraError


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals. vertices : (n, 3) mm; faces : (m, 3); returns (n, 3)."""
    fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(length, 1e-300)


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed edges (a, b) used by one face only, in that face's orientation. (k, 2)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e[counts[inverse.ravel()] == 1]


def slab(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, top: float, bottom: float) -> tuple[np.ndarray, np.ndarray]:
    """The solid between the patch ``faces`` offset inward by ``top`` and by ``bottom`` (mm, top < bottom).

    vertices, normals : (n, 3) of the whole mesh (the patch uses a subset); faces : (m, 3).
    returns : vertices (2k, 3) mm and faces (f, 3) of a closed solid, outward oriented.
    """
    if not bottom > top:
        raise TesseraError(f"a slab needs bottom depth > top depth, got {top} and {bottom}")
    used, local = np.unique(faces, return_inverse=True)
    local = local.reshape(faces.shape)
    k = len(used)
    p, nrm = vertices[used], normals[used]
    v = np.concatenate([p - top * nrm, p - bottom * nrm])
    walls = boundary_edges(local)
    a, b = walls[:, 0], walls[:, 1]
    f = np.concatenate([
        local,                                   # top: as the surface, facing out
        local[:, ::-1] + k,                      # bottom: reversed, facing in
        np.stack([a, a + k, b + k], axis=1),     # walls, facing away from the patch
        np.stack([a, b + k, b], axis=1),
    ])
    return v, f.astype(np.int64)


def convex_radius(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(n,) smallest radius of curvature (mm) over each vertex's edges where the surface bends away
    from its normal (inf where it does not): an inward offset deeper than this folds over itself.

    For an edge e from v the sphere tangent at v through the neighbour has radius |e|^2 / (2 |n.e|).
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    d = vertices[e[:, 1]] - vertices[e[:, 0]]
    drop = -np.einsum("ij,ij->i", normals[e[:, 0]], d)
    radius = np.where(drop > 0, np.einsum("ij,ij->i", d, d) / (2 * np.maximum(drop, 1e-300)), np.inf)
    out = np.full(len(vertices), np.inf)
    np.minimum.at(out, e[:, 0], radius)
    return out


@dataclass(frozen=True)
class SolidCheck:
    """What manifold3d says of a triangle mesh: closed and manifold (ok), volume mm^3, genus."""

    ok: bool
    status: str
    volume: float
    genus: int


def check_solid(vertices: np.ndarray, faces: np.ndarray) -> SolidCheck:
    """Is this a closed, oriented, manifold solid? (manifold3d imported here: optional dependency)."""
    try:
        import manifold3d as m3d
    except ImportError as exc:
        raise TesseraError("checking solids needs manifold3d: pip install manifold3d") from exc
    mesh = m3d.Mesh(vert_properties=np.ascontiguousarray(vertices, dtype=np.float32),
                    tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
    man = m3d.Manifold(mesh)
    status = man.status()
    ok = status == m3d.Error.NoError and not man.is_empty()
    return SolidCheck(bool(ok), str(status), float(man.volume()) if ok else 0.0, int(man.genus()) if ok else -1)
