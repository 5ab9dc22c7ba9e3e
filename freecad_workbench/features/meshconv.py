"""Between FreeCAD meshes (``Mesh.Mesh``) and numpy arrays.

FreeCAD stores mesh points as float32 and keeps the point and facet order it is given through
its topology form ``(points, facets)``; both directions here use that form, so vertex ``k`` of
an array mesh is point ``k`` of the FreeCAD mesh.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np


def mesh_arrays(mesh) -> Tuple[np.ndarray, np.ndarray]:
    """``Mesh.Mesh`` -> ``vertices : (n, 3) float64`` (mm, the mesh's placement applied) and
    ``faces : (m, 3) int64``."""
    points, facets = mesh.Topology
    vertices = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64).reshape(-1, 3)
    faces = np.array(facets, dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def freecad_mesh(vertices: np.ndarray, faces: np.ndarray):
    """``vertices : (n, 3)``, ``faces : (m, 3) int`` -> a new ``Mesh.Mesh`` with the same order."""
    import FreeCAD
    import Mesh

    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    points = [FreeCAD.Vector(*p) for p in vertices.tolist()]
    return Mesh.Mesh((points, [tuple(f) for f in faces.tolist()]))
