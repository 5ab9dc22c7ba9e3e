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

import dataclasses
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import TesseraError
from ..mesh.operators import edges_unique
from ..geometry.isolines import SegmentDistance, level_segment_ends, rows_of_edges, split_by_level
from .reversal import Retraction
from ..geometry.solids import MAX_MITER, boundary_edges, depth_limit, fold_depth, offset_directions, true_depth_scale
from ..tessellation.tessellate import Tessellation


MEDIAL_JUMP = 3.0     # an edge is on a cell's medial line where its ends' nearest border points lie
MEDIAL_SLACK = 0.5    # this many times farther apart than the ends, plus this many mm


@dataclass(frozen=True)
class InlayLayout:
    """The cut surface.

    vertices : (n, 3) mm; faces : (m, 3), outward oriented like the input
    directions : (n, 3) unit inward offset directions, miter : (n,) their mitre (``solids.offset_directions``
        on the growth mesh, interpolated to the cut vertices, so a cut face offsets like its parent)
    distance : (n,) mm from the border into the cell (exact at cut vertices; < 0 in the band)
    fold : (m,) mm, the depth at which each face's offset would turn over (its growth-mesh parent's:
        the cuts' slivers would make it noisy); about the local radius of curvature
    face_normal : (m, 3) unit outward normal of each face (its growth-mesh parent's, likewise)
    limit : (n,) mm, how deep each vertex may be offset (``solids.depth_limit``; a cut vertex takes
        its edge's smaller one)
    vertex_cell : (n,) the cell each vertex lies in (band vertices: the growth label)
    cell : (m,) the cell of each face, -1 for faces in the skeleton's band
    beyond : (m, L) bool, face lies further into its cell than offset ``offsets[l]``
    offsets : (L,) mm, the offsets cut along (a local extra offset may have been added to one)
    to_border : the distance to the border (points (p, 3) mm, their cells (p,)) -> (p,) mm
    retreat : (m,) bool or None, faces under a shell that the steps leave out (no room below the
        shell there: ``parts.step_retreat``); None before the shells' edge is cut
    open_edges : (h, 2) the surface's own open boundary (holes), as sorted vertex pairs
    last_cut : (edges (k, 2), t (k,)): where the last cut crossed its parent layout's edges (its
        last k vertices), for a later cut of the same parent (``cut(again=...)``)
    """

    vertices: np.ndarray
    faces: np.ndarray
    directions: np.ndarray
    miter: np.ndarray
    distance: np.ndarray
    fold: np.ndarray
    face_normal: np.ndarray
    limit: np.ndarray
    vertex_cell: np.ndarray
    cell: np.ndarray
    beyond: np.ndarray
    offsets: tuple[float, ...]
    to_border: SegmentDistance
    open_edges: np.ndarray
    retreat: np.ndarray | None = None
    last_cut: tuple[np.ndarray, np.ndarray] | None = None

    def displacement(self, depth: float, gap: float = 0.0) -> np.ndarray:
        """(n, 3) mm: each vertex moved ``depth`` inward plus a mitred ``gap`` (which stays at
        least ``gap`` thick across every face)."""
        return self.directions * (depth + self.miter * gap)[:, None]

    def at_true_depth(self, depth: float) -> "InlayLayout":
        """This layout with each offset direction lengthened so that ``depth`` mm along it is
        ``depth`` mm from the surface (``solids.true_depth_scale``): a shell of that thickness is
        as thick where the directions lean away from the normal. ``limit`` is kept as measured
        along the unit directions (dividing it by the scale refuses the bunny's base at 300 mm)."""
        scale = true_depth_scale(self.vertices, self.faces, self.directions, depth)
        return dataclasses.replace(self, directions=self.directions * scale[:, None])

    def within(self, level: int) -> np.ndarray:
        """(m,) bool: faces nearer the border than offset ``level`` (band included); -1: the band only."""
        return self.cell < 0 if level < 0 else ~self.beyond[:, level]

    def footprint(self, level: int) -> np.ndarray:
        """(m,) bool: the skeleton's footprint at layout level ``level`` (``within``, less the
        faces the steps retreat from; level -1, the band, never retreats)."""
        inside = self.within(level)
        return inside if level < 0 or self.retreat is None else inside & ~self.retreat

    def cut(self, offset: float, extra: Callable[[np.ndarray], np.ndarray] | None = None,
            first: bool = False, scale: np.ndarray | None = None,
            again: tuple["InlayLayout", np.ndarray] | None = None) -> "InlayLayout":
        """This layout cut once more, at ``offset`` mm from the border plus ``extra(points (p, 3))``
        mm where given (a local margin, >= 0, smooth); its column goes last (or first). ``scale``
        (cells,) > 0: each cell's factor on ``offset`` (narrower steps in small cells). ``again``:
        (an earlier cut of this layout at the same offset and scale, (n,) bool this layout's
        vertices around which ``extra`` is unchanged since, along every edge from them): the
        earlier cut's crossings of edges between two such vertices are kept."""
        if not offset > 0:
            raise TesseraError(f"inlay offsets must be > 0 mm, got {offset}")
        more = extra or (lambda p: np.zeros(len(p)))
        vcell, dist = self.vertex_cell, self.distance
        per_cell = np.ones(int(vcell.max(initial=0)) + 1) if scale is None else np.asarray(scale, dtype=np.float64)

        def exact(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
            cells = vcell[edges[:, 0]]
            return self.to_border(points, cells) / per_cell[cells] - more(points)

        values = np.where(dist < 0, -1.0, dist / per_cell[vcell] - more(self.vertices))
        n = len(self.vertices)
        known, known_dist = None, np.zeros(0)
        if again is not None and again[0].last_cut is not None:
            (edges, t), settled = again[0].last_cut, again[1]
            keep = settled[edges[:, 0]] & settled[edges[:, 1]]
            known, known_dist = (edges[keep], t[keep]), again[0].distance[n:][keep]
        s = split_by_level(self.vertices, self.faces, values, offset, exact=exact, known=known)
        a, b = s.parents[:, 0], s.parents[:, 1]
        new_cell = vcell[np.where(dist[a] >= dist[b], a, b)]
        new_pts = s.vertices[n:]
        new_dist = np.zeros(len(new_pts))
        row = rows_of_edges(s.parents, known[0], n) if known is not None and len(known[0]) else np.full(len(new_pts), -1)
        new_dist[row >= 0] = known_dist[row[row >= 0]]     # the same crossing: the same point
        fresh = row < 0
        if fresh.any():
            new_dist[fresh] = self.to_border(new_pts[fresh], new_cell[fresh])
        column = s.above[:, None]
        beyond = np.column_stack([column, self.beyond[s.source]] if first else [self.beyond[s.source], column])
        offsets = (float(offset),) + self.offsets if first else self.offsets + (float(offset),)
        return InlayLayout(s.vertices, s.faces, s.interpolate(self.directions), s.interpolate(self.miter),
                           np.concatenate([dist, new_dist]), self.fold[s.source], self.face_normal[s.source],
                           _edge_min(self.limit, s.parents),
                           np.concatenate([vcell, new_cell]), self.cell[s.source], beyond, offsets, self.to_border,
                           _split_open(self.open_edges, s.parents, n), last_cut=(s.parents, s.weights))

    def aligned_to_border(self, reach: float, blend: float) -> "InlayLayout":
        """This layout with the offset directions of every vertex within ``reach`` mm of the border
        taken from the nearest border point (blending back to its own over ``blend`` mm further):
        the walls of the staircase and the shells' sides then run parallel to the skeleton's wall,
        instead of converging where the surface bends; across a crease (directions more than 30
        to 60 degrees apart) a vertex keeps its own, and so does a vertex on the cell's medial
        line (where the nearest border point jumps from one side to the other), blending over
        ``blend`` mm from it: the borrowed directions jump there too, and the offsets of the two
        sides would cross. The mitre follows the new directions."""
        border = self.border_edges()
        if len(border) == 0:
            return self
        near = SegmentDistance(self.vertices[border], groups=self.vertex_cell[border[:, 0]])
        inside = np.flatnonzero(self.distance > 0)
        _, seg, u = near.nearest(self.vertices[inside], self.vertex_cell[inside])
        at_border = (1 - u)[:, None] * self.directions[border[seg, 0]] + u[:, None] * self.directions[border[seg, 1]]
        foot = (1 - u)[:, None] * self.vertices[border[seg, 0]] + u[:, None] * self.vertices[border[seg, 1]]
        alpha = np.clip(1 - (self.distance[inside] - reach) / max(blend, 1e-9), 0.0, 1.0)
        alpha *= np.clip(self._from_medial(inside, foot, blend) / max(blend, 1e-9), 0.0, 1.0)
        # across a crease the border's direction is another face's: keep the vertex's own there
        # (fully below 60 degrees apart, blending in between)
        cos = np.einsum("ij,ij->i", at_border, self.directions[inside])
        alpha = (alpha * np.clip((cos - 0.5) / (np.cos(np.radians(30)) - 0.5), 0.0, 1.0))[:, None]
        directions = self.directions.copy()
        mixed = alpha * at_border + (1 - alpha) * directions[inside]
        directions[inside] = mixed / np.maximum(np.linalg.norm(mixed, axis=1, keepdims=True), 1e-300)
        cos = np.ones(len(self.vertices))
        for k in range(3):
            np.minimum.at(cos, self.faces[:, k], -np.einsum("ij,ij->i", directions[self.faces[:, k]], self.face_normal))
        miter = 1.0 / np.clip(cos, 1.0 / MAX_MITER, 1.0)
        return dataclasses.replace(self, directions=directions, miter=miter)

    def _from_medial(self, inside: np.ndarray, foot: np.ndarray, limit: float) -> np.ndarray:
        """(i,) mm along the surface from each vertex of ``inside`` (i,) to the nearest medial edge
        (its two ends' nearest border points ``foot`` (i, 3) mm lie MEDIAL_JUMP times farther
        apart than the ends, plus MEDIAL_SLACK mm), up to ``limit`` (inf beyond)."""
        import scipy.sparse as sp
        from scipy.sparse.csgraph import dijkstra

        at = np.full(len(self.vertices), -1)
        at[inside] = np.arange(len(inside))
        e = edges_unique(self.faces)
        e = e[(at[e[:, 0]] >= 0) & (at[e[:, 1]] >= 0)]
        a, b = at[e[:, 0]], at[e[:, 1]]
        length = np.linalg.norm(self.vertices[e[:, 0]] - self.vertices[e[:, 1]], axis=1)
        jump = np.linalg.norm(foot[a] - foot[b], axis=1) > MEDIAL_JUMP * length + MEDIAL_SLACK
        sources = np.unique(np.concatenate([a[jump], b[jump]]))
        if len(sources) == 0:
            return np.full(len(inside), np.inf)
        graph = sp.coo_matrix((np.maximum(length, 1e-12), (a, b)), shape=(len(inside), len(inside))).tocsr()
        return dijkstra(graph, directed=False, indices=sources, min_only=True, limit=limit)

    def border_edges(self) -> np.ndarray:
        """(k, 2) the skeleton border's edges (the band's boundary), as cut vertices; the
        surface's own open boundaries (holes) are not borders."""
        return self._not_open(boundary_edges(self.faces[self.cell >= 0]))

    def rim_edges(self, level: int) -> np.ndarray:
        """(k, 2) the edges of offset ``level`` (the boundary of the faces beyond it, less holes)."""
        return self._not_open(boundary_edges(self.faces[self.beyond[:, level]]))

    def _not_open(self, edges: np.ndarray) -> np.ndarray:
        """Drop the edges that lie on the surface's open boundary."""
        if len(self.open_edges) == 0 or len(edges) == 0:
            return edges
        return edges[rows_of_edges(np.sort(edges, axis=1), self.open_edges, len(self.vertices)) < 0]


@dataclass(frozen=True)
class SurfaceOffsets:
    """Per-vertex offset data of the growth mesh, shared by every layout cut from it.
    directions (n, 3), miter (n,), limit (n,) as in InlayLayout; fold (m,), face_normal (m, 3) per growth face."""

    directions: np.ndarray
    miter: np.ndarray
    fold: np.ndarray
    face_normal: np.ndarray
    limit: np.ndarray

    @classmethod
    def of(cls, vertices: np.ndarray, faces: np.ndarray, smoothing: float, depth: float,
           apart: float = 0.0) -> "SurfaceOffsets":
        """``smoothing`` (mm) as in ``solids.offset_directions``; ``depth`` (mm) the deepest offset
        wanted; ``apart`` (mm) kept between offsets from the two sides of a thin wall."""
        directions, miter = offset_directions(vertices, faces, smoothing)
        fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
        return cls(directions, miter, fold_depth(vertices, faces, directions), fn,
                   depth_limit(vertices, faces, directions, depth, apart))


def inlay_layout(tess: Tessellation, retraction: Retraction, offsets: Sequence[float] = (),
                 surface: SurfaceOffsets | None = None, scale: np.ndarray | None = None) -> InlayLayout:
    """Cut the growth mesh along the retracted border and along its offsets (mm, each > 0);
    ``surface``: its offset data (default: unsmoothed normals, limits for 1 mm); ``scale``
    (cells,): each cell's factor on the offsets (``InlayLayout.cut``)."""
    ctx = tess.context
    verts, faces = ctx.vertices, ctx.faces
    base = retraction.state.base
    surface = surface or SurfaceOffsets.of(verts, faces, 0.0, 1.0)

    split = split_by_level(verts, faces, base - 0.5)
    n = len(verts)
    inside_end = np.where(base[split.parents[:, 0]] < 0.5, split.parents[:, 0], split.parents[:, 1])
    vcell = np.concatenate([tess.labels, tess.labels[inside_end]])
    ends = level_segment_ends(split, n)
    if len(ends) == 0:
        raise TesseraError("the retracted borders are empty: there is no skeleton to build (more cells?)")
    to_border = SegmentDistance(split.vertices[ends], groups=vcell[ends[:, 0]])

    in_band = np.concatenate([base > 0.5, np.zeros(len(split.parents), dtype=bool)])
    dist = np.where(in_band, -1.0, 0.0)
    interior = np.flatnonzero(~in_band[:n])
    dist[interior] = to_border(split.vertices[interior], vcell[interior])
    # a face's cell: that of its vertex deepest in a cell (band faces: -1)
    deepest = np.take_along_axis(split.faces, np.argmax(dist[split.faces], axis=1)[:, None], axis=1)[:, 0]
    fcell = np.where(split.above, -1, vcell[deepest]).astype(np.int64)
    layout = InlayLayout(split.vertices, split.faces, split.interpolate(surface.directions),
                         split.interpolate(surface.miter), dist, surface.fold[split.source],
                         surface.face_normal[split.source],
                         _edge_min(surface.limit, split.parents), vcell, fcell,
                         np.zeros((len(split.faces), 0), dtype=bool), (), to_border,
                         np.sort(boundary_edges(split.faces), axis=1))
    for offset in offsets:
        layout = layout.cut(float(offset), scale=scale)
    return layout


def _split_open(open_edges: np.ndarray, parents: np.ndarray, n: int) -> np.ndarray:
    """The open boundary (h, 2) sorted pairs of a layout with n vertices after a cut that added a
    vertex on each of ``parents`` (k, 2) (vertex n + i on edge i): a crossed open edge becomes its
    two halves."""
    if len(open_edges) == 0 or len(parents) == 0:
        return open_edges
    row = rows_of_edges(open_edges, parents, n)
    crossed = row >= 0
    a, b, mid = open_edges[crossed, 0], open_edges[crossed, 1], n + row[crossed]
    return np.concatenate([open_edges[~crossed], np.column_stack([a, mid]), np.column_stack([b, mid])])


def _edge_min(values: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Extend per-vertex values to a split's new vertices by the smaller of their edge's ends."""
    return np.concatenate([values, np.minimum(values[parents[:, 0]], values[parents[:, 1]])])
