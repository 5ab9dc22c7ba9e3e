"""Second-order tetrahedral meshes of closed bodies, made by gmsh from each body's own surface."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import MeshError
from .bodies import Body, surface_pieces

#: gmsh's 10-node tetrahedron lists its edge nodes (01, 12, 20, 30, 32, 31); CalculiX's C3D10
#: wants (01, 12, 20, 30, 31, 32): the last two swap.
GMSH_TO_C3D10 = np.array([0, 1, 2, 3, 4, 5, 6, 7, 9, 8])
#: C3D10's faces by corner nodes (0-based), numbered S1..S4 in an input deck.
TET_FACES = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
#: Tetrahedra smaller than this fraction of the mean volume are flat slivers.
FLAT = 1e-6
#: The corner each face does not hold.
TET_OPPOSITE = np.array([3, 2, 0, 1])
#: Each face's mid-edge nodes, in the order of the face's corners (01, 12, 20 of that face).
TET_FACE_MIDS = np.array([[4, 5, 6], [7, 8, 4], [8, 9, 5], [9, 7, 6]])


@dataclass(frozen=True)
class TetMesh:
    """Second-order tetrahedra of one or more bodies. nodes : (n, 3) mm; elements : (m, 10) node
    ids in C3D10 order; body : (m,) index into ``names``."""

    nodes: np.ndarray
    elements: np.ndarray
    body: np.ndarray
    names: list[str]

    def boundary_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """Faces on the mesh's boundary: (element (k,), face number 0..3 (k,)). Outward facing."""
        corners = self.elements[:, :4][:, TET_FACES]                  # (m, 4, 3)
        key = np.sort(corners.reshape(-1, 3), axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        once = np.flatnonzero(counts[inverse.ravel()] == 1)
        return once // 4, once % 4

    def face_triangles(self, element: np.ndarray, face: np.ndarray) -> np.ndarray:
        """(k, 3) corner node ids of the given element faces, ordered so that their normal points
        away from the element's fourth corner (out of the mesh, on a boundary face)."""
        tri = self.elements[element[:, None], TET_FACES[face]]
        other = self.elements[element, TET_OPPOSITE[face]]
        p = self.nodes[tri]
        normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        inward = np.einsum("ij,ij->i", normal, self.nodes[other] - p[:, 0]) > 0
        tri[inward] = tri[inward][:, ::-1]
        return tri

    def volumes(self) -> np.ndarray:
        """(m,) volume of each element, mm^3 (by its corners: exact for straight-sided tetrahedra)."""
        p = self.nodes[self.elements[:, :4]]
        return np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))) / 6.0


def _mesh_one(body: Body, threads: int) -> tuple[np.ndarray, np.ndarray]:
    import gmsh

    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", threads)
        gmsh.model.add(body.name)
        loops, start = [], 1
        for faces in surface_pieces(body.vertices, body.faces):
            surface = gmsh.model.addDiscreteEntity(2)
            used, local = np.unique(faces, return_inverse=True)
            gmsh.model.mesh.addNodes(2, surface, np.arange(start, start + len(used)), body.vertices[used].ravel())
            gmsh.model.mesh.addElementsByType(surface, 2, [], (local.reshape(-1, 3) + start).ravel())
            loops.append(gmsh.model.geo.addSurfaceLoop([surface]))
            start += len(used)
        gmsh.model.geo.addVolume(loops)
        gmsh.model.geo.synchronize()
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 1)   # mid-edge nodes on the straight edges
        gmsh.option.setNumber("Mesh.OptimizeNetgen", 1)      # removes flat slivers gmsh's own pass leaves
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:   # gmsh raises plain Exceptions with its last error
            raise MeshError(f"{body.name}: gmsh could not fill it with tetrahedra ({exc}); its surface may "
                            "cross itself: check it in MeshLab (Select Self Intersecting Faces)") from None
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, elem_nodes = gmsh.model.mesh.getElementsByType(11)
    finally:
        gmsh.finalize()
    order = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    order[tags.astype(np.int64)] = np.arange(len(tags))
    elements = order[elem_nodes.astype(np.int64)].reshape(-1, 10)[:, GMSH_TO_C3D10]
    nodes = coords.reshape(-1, 3)
    if not len(elements):
        raise MeshError(f"{body.name}: gmsh made no tetrahedra; the part may be too thin for its surface mesh")
    p = nodes[elements[:, :4]]
    signed = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    flat = np.abs(signed) <= FLAT * np.abs(signed).mean()
    if (signed[~flat] < 0).any():
        raise MeshError(f"{body.name}: {int((signed[~flat] < 0).sum())} of gmsh's tetrahedra are inverted; "
                        "try another --element-size")
    # a flat tetrahedron lies in the surface (four corners on one plane of it): without it the
    # boundary runs along its other two faces, in the same plane
    elements = elements[~flat]
    return nodes, elements


def mesh_body(body: Body, threads: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """One body's second-order tetrahedra: nodes (n, 3) mm (only those used) and elements (m, 10)
    in C3D10 order. MeshError where gmsh cannot fill it."""
    n, e = _mesh_one(body, threads)
    used = np.unique(e)                      # gmsh keeps the surface's nodes even where unused
    remap = np.full(len(n), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return n[used], remap[e]


def joined(names: Sequence[str], meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> TetMesh:
    """One TetMesh of several bodies' (nodes, elements), nodes not shared."""
    offsets = np.cumsum([0] + [len(n) for n, _ in meshes])
    return TetMesh(np.concatenate([n for n, _ in meshes]),
                   np.concatenate([e + o for (_, e), o in zip(meshes, offsets)]),
                   np.concatenate([np.full(len(e), k, dtype=np.int64) for k, (_, e) in enumerate(meshes)]),
                   list(names))


def tet_mesh(bodies: Sequence[Body], threads: int = 2) -> TetMesh:
    """One second-order tetrahedral mesh of ``bodies`` (each meshed on its own, nodes not shared)."""
    return joined([b.name for b in bodies], [mesh_body(b, threads) for b in bodies])


def keep_bodies(mesh: TetMesh, keep: np.ndarray) -> TetMesh:
    """The mesh of only the bodies where ``keep`` (bodies,) is true, nodes renumbered."""
    elements = mesh.elements[keep[mesh.body]]
    used = np.unique(elements)
    remap = np.full(len(mesh.nodes), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TetMesh(mesh.nodes[used], remap[elements], mesh.body[keep[mesh.body]], mesh.names)
