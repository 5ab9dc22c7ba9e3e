"""Solid-modelling primitives shared by the connectors and the shells' snaps (all lengths in mm).

cadquery builds the solids (boxes, cylinders, fusions) and exports them as BREP text for FreeCAD;
manifold3d checks them and runs the booleans; ``TriMesh`` carries them between the two. Both
libraries are imported inside the functions that use them.
"""

from __future__ import annotations

import io
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError, TesseraError


class TriMesh(NamedTuple):
    """A triangle mesh: vertices (k, 3) float mm, faces (f, 3) int. Empty: k = f = 0."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


EMPTY = TriMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))


#: Intersection volumes below this count as zero (mm^3).
VOLUME_TOL = 1e-3


#: Tessellation of cadquery solids: linear deflection (mm) and angular deflection (rad).
TESS_TOL = 0.01


TESS_ANGLE = 0.1


def box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float):
    import cadquery as cq

    return cq.Solid.makeBox(x1 - x0, y1 - y0, z1 - z0, pnt=cq.Vector(x0, y0, z0))


def cylinder(r: float, y: float, z0: float, z1: float):
    """Cylinder of radius r along z through (0, y), from z0 to z1."""
    import cadquery as cq

    return cq.Solid.makeCylinder(r, z1 - z0, pnt=cq.Vector(0, y, z0), dir=cq.Vector(0, 0, 1))


def fuse(*shapes):
    out = shapes[0]
    for s in shapes[1:]:
        out = out.fuse(s)
    return out.clean()


def to_manifold(vertices: np.ndarray, faces: np.ndarray):
    import manifold3d as m3d

    mesh = m3d.Mesh64(vert_properties=np.array(vertices, dtype=np.float64, order="C"),  # writable copies
                      tri_verts=np.array(faces, dtype=np.uint64, order="C"))
    return m3d.Manifold(mesh)


def from_manifold(man) -> TriMesh:
    mesh = man.to_mesh64()
    return TriMesh(np.array(mesh.vert_properties[:, :3], dtype=np.float64), np.array(mesh.tri_verts, dtype=np.int64))


def require_manifold(man, what: str) -> None:
    import manifold3d as m3d

    if man.status() != m3d.Error.NoError:
        raise TesseraError(f"{what} is not a closed manifold ({man.status()})")


def tessellate_shape(shape, name: str = "solid", tolerance: float = TESS_TOL,
                     angular_tolerance: float = TESS_ANGLE) -> TriMesh:
    """A cadquery solid as a closed triangle mesh (vertices merged), checked with manifold3d."""
    verts, tris = shape.tessellate(tolerance, angular_tolerance)
    v = np.array([p.toTuple() for p in verts], dtype=np.float64)
    f = np.array(tris, dtype=np.int64).reshape(-1, 3)
    _, first, inverse = np.unique(np.round(v, 6), axis=0, return_index=True, return_inverse=True)
    v, f = v[first], inverse.ravel()[f]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    man = to_manifold(v, f)
    require_manifold(man, f"connector solid {name!r}")
    if man.volume() <= 0:
        raise TesseraError(f"connector solid {name!r} came out inside out")
    return from_manifold(man)


def check_frame(frame) -> np.ndarray:
    f = np.asarray(frame, dtype=float)
    if f.shape != (4, 4):
        raise ParameterError(f"a frame is a 4x4 matrix, got shape {f.shape}")
    r = f[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0 or not np.allclose(f[3], [0, 0, 0, 1]):
        raise ParameterError("a frame must be a rigid motion (orthonormal, right-handed, last row 0 0 0 1); "
                             "build it with cut_frame(origin, normal, up)")
    return f


def move(mesh: TriMesh, frame: np.ndarray) -> TriMesh:
    if mesh.empty:
        return mesh
    return TriMesh(mesh.vertices @ frame[:3, :3].T + frame[:3, 3], mesh.faces)


def brep_texts(shapes: dict, frame=None) -> dict[str, str]:
    """cadquery solids (by name) as BREP text, moved by a rigid (4, 4) frame (default identity)."""
    if not shapes:
        return {}
    import cadquery as cq
    from OCP.gp import gp_Trsf

    f = check_frame(np.eye(4) if frame is None else frame)
    trsf = gp_Trsf()
    trsf.SetValues(*[float(x) for x in f[:3].ravel()])
    out = {}
    for name, shape in shapes.items():
        buf = io.BytesIO()
        shape.moved(cq.Location(trsf)).exportBrep(buf)
        out[name] = buf.getvalue().decode("utf-8")
    return out
