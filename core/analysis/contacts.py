"""Bonded contact between shells and the skeleton: each shell is tied to the steps it rests on.

A shell face bears on the skeleton where a skeleton face faces it (normals opposed within
``FACING``) no farther than the tolerance (the decomposition's clearance plus a margin for the
coarsened surfaces). Given the model's own surface, only faces that lie along it (the shell's
underside on the treads, not its rim beside the risers) bear; the report says which rule held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.distance import closest_points
from .calculix import Tie
from .tetmesh import TET_FACE_MIDS, TetMesh

#: Faces bear on each other when their normals are opposed within this cosine.
FACING = -0.7
#: A bearing face lies along the model's surface: |n . n_surface| at least this.
ALONG_SURFACE = 0.7
#: Candidate faces checked per point (the nearest by centre).
CANDIDATES = 8


@dataclass(frozen=True)
class BoundaryFaces:
    """A mesh's boundary faces: element, face (k,), outward corner triangles (k, 3), centres and
    unit normals (k, 3), and the body each belongs to (k,)."""

    element: np.ndarray
    face: np.ndarray
    triangles: np.ndarray
    centres: np.ndarray
    normals: np.ndarray
    body: np.ndarray

    @classmethod
    def of(cls, mesh: TetMesh) -> "BoundaryFaces":
        element, face = mesh.boundary_faces()
        tri = mesh.face_triangles(element, face)
        p = mesh.nodes[tri]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        return cls(element, face, tri, p.mean(axis=1), n, mesh.body[element])


def _nearest_facing(mesh: TetMesh, faces: BoundaryFaces, queries: np.ndarray, targets: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """For each query face, the nearest target face whose normal opposes it: (distance mm (q,),
    target index (q,), -1 where none of the candidates opposes)."""
    tree = cKDTree(faces.centres[targets])
    k = min(CANDIDATES, len(targets))
    _, cand = tree.query(faces.centres[queries], k=k)
    cand = targets[cand.reshape(len(queries), k)]
    best = np.full(len(queries), np.inf)
    which = np.full(len(queries), -1)
    for j in range(k):
        c = cand[:, j]
        p = mesh.nodes[faces.triangles[c]]
        d2, _ = closest_points(faces.centres[queries], p[:, 0], p[:, 1], p[:, 2])
        d = np.sqrt(d2)
        ok = (np.einsum("ij,ij->i", faces.normals[queries], faces.normals[c]) < FACING) & (d < best)
        best[ok], which[ok] = d[ok], c[ok]
    return best, which


def shell_ties(mesh: TetMesh, roles: list[str], tolerance: float,
               surface_normal=None) -> tuple[Tie | None, np.ndarray, str]:
    """The tie that bonds every shell body to the skeleton faces it bears on.

    roles : per body ('shell', 'skeleton', ...); tolerance : mm; surface_normal : optional
    callable (k, 3) points -> (k, 3) unit normals of the model's surface. Returns the tie (None
    where nothing bears), a (bodies, bodies) count of bonded faces between body pairs, and the
    rule that selected the faces (for the report)."""
    faces = BoundaryFaces.of(mesh)
    role = np.asarray(roles)[faces.body]
    shells, skeleton = np.flatnonzero(role == "shell"), np.flatnonzero(role == "skeleton")
    pairs = np.zeros((len(roles), len(roles)), dtype=np.int64)
    rule = (f"a shell face and a skeleton face facing each other within {tolerance:.2f} mm")
    if not len(shells) or not len(skeleton):
        return None, pairs, rule
    if surface_normal is not None:
        rule += ", both lying along the model's surface (the shells' undersides on the steps' treads)"
        shells = shells[np.abs(np.einsum("ij,ij->i", faces.normals[shells], surface_normal(faces.centres[shells])))
                        >= ALONG_SURFACE]
        skeleton = skeleton[np.abs(np.einsum("ij,ij->i", faces.normals[skeleton],
                                             surface_normal(faces.centres[skeleton]))) >= ALONG_SURFACE]
        if not len(shells) or not len(skeleton):
            return None, pairs, rule
    d_shell, target = _nearest_facing(mesh, faces, shells, skeleton)
    slave, below = shells[d_shell <= tolerance], target[d_shell <= tolerance]
    d_skeleton, _ = _nearest_facing(mesh, faces, skeleton, shells)
    master = skeleton[d_skeleton <= tolerance]
    if not len(slave) or not len(master):
        return None, pairs, rule
    np.add.at(pairs, (faces.body[slave], faces.body[below]), 1)
    pairs = pairs + pairs.T

    nodes = np.concatenate([faces.triangles[slave].ravel(),
                            mesh.elements[faces.element[slave, None], TET_FACE_MIDS[faces.face[slave]]].ravel()])
    return Tie(np.unique(nodes), faces.element[master], faces.face[master], tolerance), pairs, rule
