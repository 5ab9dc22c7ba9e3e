"""The inlay layout: the surface cut along the skeleton's border and nested offsets of it.

One field reversal gives the skeleton's border (the base = 0.5 isoline). Every other boundary of
a decomposition is an offset of that border into its cell, at an exact distance: the
Euclidean distance (mm) to the border polyline of the same cell (not to the border across a
thin wall of the model). The shell's edge lies at the clearance, step k's edge at k inlays.
Cutting one mesh along all of them keeps the boundaries nested, puts every cut vertex at its
distance (regula falsi along its edge), and lets every layer share the same vertices, so the
offsets of two layers over the same face are exactly parallel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import TesseraError
from .isolines import SegmentDistance, level_segment_ends, split_by_level
from .reversal import Retraction
from .solids import boundary_edges, depth_limit, fold_depth, offset_directions
from .tessellation import Tessellation


@dataclass(frozen=True)
class InlayLayout:
    """The cut surface.

    vertices : (n, 3) mm; faces : (m, 3), outward oriented like the input
    directions : (n, 3) unit inward offset directions, miter : (n,) their mitre (``solids.offset_directions``
        on the growth mesh, interpolated to the cut vertices, so a cut face offsets like its parent)
    distance : (n,) mm from the border into the cell (exact at cut vertices; < 0 in the band)
    fold : (m,) mm, the depth at which each face's offset would turn over (its growth-mesh parent's:
        the cuts' slivers would make it noisy); about the local radius of curvature
    limit : (n,) mm, how deep each vertex may be offset (``solids.depth_limit``; a cut vertex takes
        its edge's smaller one)
    cell : (m,) the cell of each face, -1 for faces in the skeleton's band
    beyond : (m, L) bool, face lies further into its cell than offset ``offsets[l]``
    offsets : (L,) mm, the offsets cut along, in the order given
    to_border : the distance to the border (points (p, 3) mm, their cells (p,)) -> (p,) mm
    """

    vertices: np.ndarray
    faces: np.ndarray
    directions: np.ndarray
    miter: np.ndarray
    distance: np.ndarray
    fold: np.ndarray
    limit: np.ndarray
    cell: np.ndarray
    beyond: np.ndarray
    offsets: tuple[float, ...]
    to_border: SegmentDistance

    def displacement(self, depth: float, gap: float = 0.0, pivot: float = 0.0,
                     scale: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) mm: each vertex moved ``depth`` inward plus a mitred ``gap`` (which stays at
        least ``gap`` thick across every face); with ``scale`` (n,) the depth below ``pivot`` is
        compressed by it (where the surface is too curved or too thin for the full depth)."""
        z = np.full(len(self.vertices), float(depth))
        if scale is not None and depth > pivot:
            z = pivot + (depth - pivot) * scale
        return self.directions * (z + self.miter * gap)[:, None]

    def within(self, level: int) -> np.ndarray:
        """(m,) bool: faces nearer the border than offset ``level`` (band included); -1: the band only."""
        return self.cell < 0 if level < 0 else ~self.beyond[:, level]

    def nearest_approach(self, level: int, samples: int = 8) -> float:
        """The smallest distance (mm) to the border along the edge of offset ``level``: its cut
        vertices lie at the offset, but the straight edges between them can come nearer where
        the border bends (sampled at ``samples`` points per edge)."""
        keep = self.beyond[:, level]
        edges = boundary_edges(self.faces[keep])
        if len(edges) == 0:
            return np.inf
        owner = np.zeros(len(self.vertices), dtype=np.int64)
        owner[self.faces[keep].ravel()] = np.repeat(self.cell[keep], 3)
        t = (np.arange(samples) + 0.5) / samples
        a, b = self.vertices[edges[:, 0]], self.vertices[edges[:, 1]]
        pts = (a[:, None] * (1 - t)[None, :, None] + b[:, None] * t[None, :, None]).reshape(-1, 3)
        return float(self.to_border(pts, np.repeat(owner[edges[:, 0]], samples)).min())


@dataclass(frozen=True)
class SurfaceOffsets:
    """Per-vertex offset data of the growth mesh, shared by every layout cut from it.
    directions (n, 3), miter (n,), limit (n,) as in InlayLayout; fold (m,) per growth face."""

    directions: np.ndarray
    miter: np.ndarray
    fold: np.ndarray
    limit: np.ndarray

    @classmethod
    def of(cls, vertices: np.ndarray, faces: np.ndarray, smoothing: float, depth: float) -> "SurfaceOffsets":
        """``smoothing`` (mm) as in ``solids.offset_directions``; ``depth`` (mm) the deepest offset wanted."""
        directions, miter = offset_directions(vertices, faces, smoothing)
        return cls(directions, miter, fold_depth(vertices, faces, directions),
                   depth_limit(vertices, faces, directions, depth))


def inlay_layout(tess: Tessellation, retraction: Retraction, offsets: Sequence[float],
                 surface: SurfaceOffsets | None = None) -> InlayLayout:
    """Cut the growth mesh along the retracted border and along its offsets (mm, each > 0);
    ``surface``: its offset data (default: unsmoothed normals, limits for 1 mm)."""
    offsets = tuple(float(o) for o in offsets)
    if any(not o > 0 for o in offsets):
        raise TesseraError(f"inlay offsets must be > 0 mm, got {offsets}")
    ctx = tess.context
    verts, faces = ctx.vertices, ctx.faces
    base = retraction.state.base
    surface = surface or SurfaceOffsets.of(verts, faces, 0.0, 1.0)
    directions, miter, fold, limit = surface.directions, surface.miter, surface.fold, surface.limit

    split = split_by_level(verts, faces, base - 0.5)
    n = len(verts)
    inside_end = np.where(base[split.parents[:, 0]] < 0.5, split.parents[:, 0], split.parents[:, 1])
    vcell = np.concatenate([tess.labels, tess.labels[inside_end]])
    ends = level_segment_ends(split, n)
    if len(ends) == 0:
        raise TesseraError("the retracted borders are empty: there is no skeleton to build (more cells?)")
    to_border = SegmentDistance(split.vertices[ends], groups=vcell[ends[:, 0]])

    verts_c = split.vertices
    dirs_c = split.interpolate(directions)
    miter_c = split.interpolate(miter)
    limit = _edge_min(limit, split.parents)
    source = split.source
    in_band = np.concatenate([base > 0.5, np.zeros(len(split.parents), dtype=bool)])
    dist = np.where(in_band, -1.0, 0.0)
    interior = np.flatnonzero(~in_band[:n])
    dist[interior] = to_border(verts_c[interior], vcell[interior])
    faces_c = split.faces
    face_band = split.above.copy()
    beyond = np.zeros((len(faces_c), 0), dtype=bool)

    for level in offsets:
        cells_now = vcell

        def exact(points: np.ndarray, edges: np.ndarray, cells=cells_now) -> np.ndarray:
            return to_border(points, cells[edges[:, 0]])

        values = np.where(dist < 0, -1.0, dist)
        s = split_by_level(verts_c, faces_c, values, level, exact=exact)
        new_cell = vcell[np.where(dist[s.parents[:, 0]] >= dist[s.parents[:, 1]], s.parents[:, 0], s.parents[:, 1])]
        new_pts = s.vertices[len(verts_c):]
        new_dist = to_border(new_pts, new_cell) if len(new_pts) else np.zeros(0)
        dirs_c = s.interpolate(dirs_c)
        miter_c = s.interpolate(miter_c)
        limit = _edge_min(limit, s.parents)
        source = source[s.source]
        beyond = np.column_stack([beyond[s.source], s.above])
        face_band = face_band[s.source]
        vcell = np.concatenate([vcell, new_cell])
        dist = np.concatenate([dist, new_dist])
        verts_c, faces_c = s.vertices, s.faces

    # a face's cell: that of its vertex deepest in a cell (band faces: -1)
    deepest = np.take_along_axis(faces_c, np.argmax(dist[faces_c], axis=1)[:, None], axis=1)[:, 0]
    fcell = np.where(face_band, -1, vcell[deepest])
    return InlayLayout(verts_c, faces_c, dirs_c, miter_c, dist, fold[source], limit, fcell.astype(np.int64), beyond, offsets, to_border)


def _edge_min(values: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Extend per-vertex values to a split's new vertices by the smaller of their edge's ends."""
    return np.concatenate([values, np.minimum(values[parents[:, 0]], values[parents[:, 1]])])
