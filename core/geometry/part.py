"""A part: one closed solid of the model (mm), and making sure its STL reads back closed."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import TesseraError
from .solids import WELD, float32_coincident, reads_closed_as_stl, separate_coincident


@dataclass(frozen=True)
class Part:
    """A closed solid. vertices : (k, 3) mm; faces : (f, 3); cell : the cell it belongs to (-1 for
    skeleton parts); volume : mm^3."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    cell: int
    volume: float

    def manifold(self):
        """The part as a manifold3d Manifold (float32 vertices, as an STL keeps them), built on
        the first call and kept (a cache beside the fields: ``replace`` makes a part without)."""
        man = self.__dict__.get("_manifold")
        if man is None:
            man = stl_manifold(self.vertices, self.faces)
            object.__setattr__(self, "_manifold", man)
        return man

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_manifold"}


def stl_manifold(vertices: np.ndarray, faces: np.ndarray):
    """A manifold3d Manifold of a mesh (k, 3) mm, (f, 3), its vertices in float32 as an STL's."""
    import manifold3d as m3d

    return m3d.Manifold(m3d.Mesh(vert_properties=np.asarray(vertices, dtype=np.float32),
                                 tri_verts=np.asarray(faces, dtype=np.uint32)))


def stl_safe(part: Part) -> Part:
    """The part, mended where its STL would not read back as a closed solid: where vertices at
    one float32 point (which a reader merges) break it (sheets a boolean left touching fuse into
    a non-manifold edge), edges shorter than ``solids.WELD`` are collapsed and vertices still at
    one point parted by ``solids.separate_coincident``; TesseraError, naming it, if that fails.
    Coincident ends of a tiny edge that merge cleanly are left as they are."""
    import manifold3d as m3d

    if not float32_coincident(part.vertices).any() or reads_closed_as_stl(part.vertices, part.faces):
        return part
    man = m3d.Manifold(m3d.Mesh64(vert_properties=np.array(part.vertices, dtype=np.float64, order="C"),
                                  tri_verts=np.array(part.faces, dtype=np.uint64, order="C"))).simplify(WELD)
    mesh = man.to_mesh64()
    faces = np.array(mesh.tri_verts, dtype=np.int64)
    vertices = separate_coincident(np.array(mesh.vert_properties[:, :3], dtype=np.float64), faces)
    if man.status() != m3d.Error.NoError or not reads_closed_as_stl(vertices, faces):
        raise TesseraError(f"{part.name} has vertices at one float32 point that could not be parted, so its STL "
                           "would not be a closed solid; change what shapes it there (for a fabricated part: move "
                           "the cut next to it with a cuts file's offset)")
    return replace(part, vertices=vertices, faces=faces, volume=float(man.volume()))
