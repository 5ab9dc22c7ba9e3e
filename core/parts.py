"""Parts of a decomposition. This slice: one shell solid per cell (its patch inside the
retracted border, thickened inward); the skeleton's staircase comes next."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .errors import TesseraError
from .isolines import split_by_level
from .reversal import Retraction
from .solids import check_solid, convex_radius, slab, vertex_normals
from .tessellation import Tessellation


@dataclass(frozen=True)
class Part:
    """A closed solid. vertices : (k, 3) mm; faces : (f, 3); cell : the cell it belongs to (-1 for
    skeleton parts); volume : mm^3."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    cell: int
    volume: float


def shell_patches(tess: Tessellation, retraction: Retraction):
    """Cut the growth mesh along the retracted borders (base field = 0.5).

    Returns the split mesh and, per cell, the faces of its shell patch: (split, {cell: (f, 3) faces}).
    """
    ctx = tess.context
    split = split_by_level(ctx.vertices, ctx.faces, retraction.state.base - 0.5)
    below = np.flatnonzero(~split.above)
    faces = split.faces[below]
    n = len(split.vertices)
    inc = sp.csr_matrix((np.ones(faces.size), (np.repeat(np.arange(len(faces)), 3), faces.ravel())),
                        shape=(len(faces), n))
    _, piece = connected_components(inc @ inc.T, directed=False)
    lab = np.concatenate([tess.labels, np.full(n - len(tess.labels), -1)])
    patches: dict[int, np.ndarray] = {}
    for k in range(int(piece.max()) + 1 if len(piece) else 0):
        f = faces[piece == k]
        cells = lab[f.ravel()]
        cells = cells[cells >= 0]
        if len(cells) == 0:
            continue
        cell = int(np.bincount(cells).argmax())
        if cell in patches:
            raise TesseraError(f"cell {cell}'s shell came out in several pieces; use a narrower border")
        patches[cell] = f
    return split, patches


def shell_solids(tess: Tessellation, retraction: Retraction, thickness: float) -> list[Part]:
    """One closed shell per cell: its patch from the outer surface down to ``thickness`` mm."""
    if not thickness > 0:
        raise TesseraError(f"--shell thickness must be > 0 mm, got {thickness}")
    split, patches = shell_patches(tess, retraction)
    missing = sorted(set(range(tess.n_cells)) - set(patches))
    if missing:
        raise TesseraError(f"cells {missing[:5]} have no shell left inside the border; use a narrower border")
    normals = vertex_normals(split.vertices, split.faces)
    ctx = tess.context  # curvature from the growth mesh: the cut's short edges would make it noisy
    r0 = convex_radius(ctx.vertices, ctx.faces, vertex_normals(ctx.vertices, ctx.faces))
    radius = np.concatenate([r0, np.minimum(r0[split.parents[:, 0]], r0[split.parents[:, 1]])])
    parts = []
    for cell in sorted(patches):
        used = np.unique(patches[cell])
        worst = used[np.argmin(radius[used])]
        if thickness >= 0.9 * radius[worst]:
            x, y, z = split.vertices[worst]
            raise TesseraError(f"shell of cell {cell}: {thickness:g} mm is thicker than the surface's radius of curvature "
                               f"{radius[worst]:.2f} mm at ({x:.1f}, {y:.1f}, {z:.1f}) mm; use a thinner shell or "
                               "smooth the model there")
        v, f = slab(split.vertices, patches[cell], normals, 0.0, float(thickness))
        check = check_solid(v, f)
        if not check.ok:
            raise TesseraError(f"shell of cell {cell} is not a closed solid ({check.status}); the shell may be thicker "
                               "than the surface's radius of curvature there")
        parts.append(Part(f"shell_{cell:03d}", v, f, cell, check.volume))
    return parts
