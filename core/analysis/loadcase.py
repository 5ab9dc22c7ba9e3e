"""The load case: where the model is held and where the force acts, found on a tetrahedral mesh."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .tetmesh import TET_FACE_MIDS, TetMesh


@dataclass(frozen=True)
class LoadCase:
    """fix_below : every node at z <= this (mm) is held in x, y and z; force : N; at : (3,) mm, the
    point the force acts around; radius : mm, the patch of surface it is spread over (a uniform
    traction); direction : (3,) the force's direction (normalised here; default -z)."""

    fix_below: float
    force: float
    at: tuple[float, float, float]
    radius: float = 10.0
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        if not np.isfinite(self.fix_below):
            raise ParameterError(f"--fix-below must be a height in mm, got {self.fix_below!r}")
        if not self.force > 0:
            raise ParameterError(f"--load must be a force > 0 N, got {self.force!r}")
        if not self.radius > 0:
            raise ParameterError(f"--radius must be > 0 mm, got {self.radius!r}")
        if len(self.at) != 3 or not np.isfinite(self.at).all():
            raise ParameterError(f"--at must be three numbers (mm), got {self.at!r}")
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
            raise ParameterError(f"--direction must be three numbers, not all zero, got {self.direction!r}")

    @property
    def unit_direction(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    def check_against(self, triangles: np.ndarray) -> None:
        """ParameterError before any meshing where the case cannot hold on a model with these
        surface triangles (m, 3, 3) mm: nothing below --fix-below, all of it below, the load point
        farther than --radius from the surface."""
        from ..geometry.distance import triangle_distance

        z = triangles[:, :, 2]
        if self.fix_below < z.min():
            raise ParameterError(f"no fixed region: --fix-below {self.fix_below:g} mm is below the model's lowest "
                                 f"point (z = {z.min():.2f} mm); give a height a little above it, e.g. "
                                 f"--fix-below {z.min() + 1:.1f}")
        if self.fix_below >= z.max():
            raise ParameterError(f"--fix-below {self.fix_below:g} mm holds the whole model (its top is at "
                                 f"z = {z.max():.2f} mm); give a height near its base")
        at = np.broadcast_to(np.asarray(self.at, dtype=float), (len(triangles), 3))
        gap = float(triangle_distance(at, triangles[:, 0], triangles[:, 1], triangles[:, 2]).min())
        if gap > self.radius:
            raise ParameterError(f"the load point {tuple(round(float(c), 2) for c in self.at)} is {gap:.1f} mm off "
                                 f"the model (more than --radius {self.radius:g} mm); give a point on its surface")


@dataclass(frozen=True)
class AppliedLoad:
    """What a load case became on one mesh. fixed : (k,) node ids; forces : (n, 3) N per node;
    loaded_faces : (j, 3) outward corner triangles of the load patch; area : mm^2 of the patch."""

    fixed: np.ndarray
    forces: np.ndarray
    loaded_faces: np.ndarray
    area: float


def apply(case: LoadCase, mesh: TetMesh, element: np.ndarray, face: np.ndarray) -> AppliedLoad:
    """Fixed nodes and consistent nodal forces of ``case`` on ``mesh``, given its boundary faces
    (``element``, ``face`` from ``TetMesh.boundary_faces``). The force is a uniform traction over
    the boundary faces within ``radius`` of ``at`` that face the same way as the face nearest to
    it; on a 6-node triangle a uniform traction loads only the mid-edge nodes, a third each."""
    fixed = np.flatnonzero(mesh.nodes[:, 2] <= case.fix_below)
    if not len(fixed):
        raise ParameterError(f"no fixed region: no node of the mesh lies at z <= {case.fix_below:g} mm")
    tri = mesh.face_triangles(element, face)
    p = mesh.nodes[tri]
    centre = p.mean(axis=1)
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal /= np.maximum(2.0 * area, 1e-300)[:, None]
    dist = np.linalg.norm(centre - np.asarray(case.at), axis=1)
    nearest = int(np.argmin(dist))
    if dist[nearest] > case.radius:
        raise ParameterError(f"the load point is {dist[nearest]:.1f} mm from the meshed surface (more than "
                             f"--radius {case.radius:g} mm); give a point on the model")
    patch = np.flatnonzero((dist <= case.radius) & (normal @ normal[nearest] > 0.5))
    total = area[patch].sum()
    forces = np.zeros((len(mesh.nodes), 3))
    mids = mesh.elements[element[patch, None], TET_FACE_MIDS[face[patch]]]      # (j, 3)
    share = (area[patch] / total / 3.0)[:, None] * (case.force * case.unit_direction)[None, :]
    for k in range(3):
        np.add.at(forces, mids[:, k], share)
    return AppliedLoad(fixed, forces, tri[patch], float(total))
