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


@dataclass(frozen=True)
class DecomposeParams:
    """Decomposition parameters, mm (defaults for MJF PA12: walls >= 0.6-0.9 mm, mating gap >= 0.4 mm).

    border : skeleton width between two shells at the surface
    shell : shell thickness
    steps : staircase steps under the top layer (0: a mould-like flat inlay)
    rise : thickness of each step
    inlay : how much further each step reaches under the shell
    clearance : gap between a shell and the skeleton, sideways and below
    """

    border: float = 4.0
    shell: float = 1.0
    steps: int = 2
    rise: float = 1.0
    inlay: float = 1.5
    clearance: float = 0.4

    def __post_init__(self) -> None:
        for name in ("border", "shell", "rise", "inlay"):
            if not getattr(self, name) > 0:
                raise TesseraError(f"--{name} must be > 0 mm, got {getattr(self, name)}")
        if self.clearance < 0:
            raise TesseraError(f"--clearance must be >= 0 mm, got {self.clearance}")
        if not isinstance(self.steps, (int, np.integer)) or self.steps < 0:
            raise TesseraError(f"--steps must be an integer >= 0, got {self.steps}")
        if self.steps and self.inlay <= self.clearance:
            raise TesseraError(f"--inlay {self.inlay} mm must exceed --clearance {self.clearance} mm, or the steps "
                               "would not reach under the shells")


def _band_patch(tess: Tessellation, retraction: Retraction):
    """The skeleton band of a retraction: (split mesh, faces above the base = 0.5 isoline)."""
    ctx = tess.context
    split = split_by_level(ctx.vertices, ctx.faces, retraction.state.base - 0.5)
    return split, split.faces[split.above]


def skeleton_solid(tess: Tessellation, backend, params: DecomposeParams) -> Part:
    """The skeleton: its top layer (the band of width ``border``, from the surface down to the
    shell's bottom plus clearance) and ``steps`` layers below, each reaching ``inlay`` further
    under the shells, unioned into one closed solid (manifold3d)."""
    import manifold3d as m3d

    from .reversal import retract

    depth0 = params.shell + params.clearance
    # consecutive layers overlap a little in depth, so that their union is one solid although
    # their patches come from different cuts (their offset surfaces differ by float noise)
    overlap = 0.1 * min(params.rise, depth0)
    layers = [(params.border, 0.0, depth0)]
    for k in range(1, params.steps + 1):
        top = depth0 + (k - 1) * params.rise
        layers.append((params.border + 2 * k * params.inlay, top - overlap, top + params.rise))
    solids = []
    for width, top, bottom in layers:
        r = retract(tess, backend, width)
        split, faces = _band_patch(tess, r)
        normals = vertex_normals(split.vertices, split.faces)
        v, f = slab(split.vertices, faces, normals, top, bottom)
        solids.append(m3d.Manifold(m3d.Mesh(vert_properties=v.astype(np.float32), tri_verts=f.astype(np.uint32))))
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add) if len(solids) > 1 else solids[0]
    # the union can leave zero-volume slivers where layer walls nearly coincide: drop them
    pieces = [piece for piece in union.decompose() if piece.volume() > 1e-6]
    union = m3d.Manifold.compose(pieces) if pieces else union
    if union.status() != m3d.Error.NoError or union.is_empty():
        raise TesseraError(f"the skeleton is not a closed solid ({union.status()})")
    mesh = union.to_mesh()
    return Part("skeleton", np.asarray(mesh.vert_properties[:, :3], dtype=np.float64),
                np.asarray(mesh.tri_verts, dtype=np.int64), -1, float(union.volume()))
