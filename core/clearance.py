"""The shells' clearance: moving each shell's edge in, locally, until it is at least the
clearance away from the skeleton's wall everywhere.

The shell's edge is first cut at the clearance from the border. Two things bring it nearer: the
straight edges between its cut vertices cut corners where the border bends, and the two walls
(the skeleton's at the border, the shell's at its edge) run down along offset directions that
converge where the surface curves (by about depth / radius). Both are measured on the cut: points
along the shell's rim, at the surface and at the shell's depth, against the border polyline at the
same depth. Where a point is too near, a smooth local margin (a hat of a few edge lengths) moves
the edge further in, and the cut is made again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .inlay import InlayLayout
from .isolines import SegmentDistance

SAMPLES = (0.0, 0.25, 0.5, 0.75)  # positions along each rim edge where the gap is measured
TARGET_SLACK = 0.01  # mm above the clearance that a measured point must reach


@dataclass(frozen=True)
class RimGaps:
    """Gaps (mm) measured along a shell rim: points (p, 3) at the surface, their gap (p,), the
    smallest gap at the surface and at the shell's depth."""

    points: np.ndarray
    gap: np.ndarray
    at_surface: float
    at_depth: float


def rim_gaps(layout: InlayLayout, depth: float) -> RimGaps:
    """Measure the gap between the shells' edge (layout offset 0) and the skeleton's border
    wall, at the surface and ``depth`` mm down (the shell's bottom)."""
    rim = layout.rim_edges(0)
    if len(rim) == 0:
        return RimGaps(np.zeros((0, 3)), np.zeros(0), np.inf, np.inf)
    t = np.asarray(SAMPLES)
    a, b = rim[:, 0], rim[:, 1]
    cells = np.repeat(layout.vertex_cell[a], len(t))

    def along(values: np.ndarray) -> np.ndarray:
        return (values[a][:, None] * (1 - t)[None, :, None] + values[b][:, None] * t[None, :, None]).reshape(-1, 3)

    surface_pts = along(layout.vertices)
    deep_pts = along(layout.vertices + depth * layout.directions)
    border = layout.border_edges()
    shifted = layout.vertices + depth * layout.directions
    deep_border = SegmentDistance(np.stack([shifted[border[:, 0]], shifted[border[:, 1]]], axis=1),
                                  groups=layout.vertex_cell[border[:, 0]])
    g0 = layout.to_border(surface_pts, cells)
    g1 = deep_border(deep_pts, cells)
    return RimGaps(surface_pts, np.minimum(g0, g1), float(g0.min()), float(g1.min()))


class LocalMargin:
    """A sum of hats: extra offset (mm) near points where the gap fell short, callable on
    points (p, 3) -> (p,) mm."""

    def __init__(self, radius: float) -> None:
        self.radius = float(radius)
        self.rounds: list[tuple[cKDTree, np.ndarray]] = []

    def add(self, sites: np.ndarray, heights: np.ndarray) -> None:
        if len(sites):
            self.rounds.append((cKDTree(sites), np.asarray(heights, dtype=np.float64)))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        out = np.zeros(len(points))
        for tree, heights in self.rounds:
            k = min(16, len(heights))
            dist, idx = tree.query(points, k=k, distance_upper_bound=self.radius)
            dist, idx = np.asarray(dist).reshape(len(points), k), np.asarray(idx).reshape(len(points), k)
            hit = np.isfinite(dist)
            bump = np.where(hit, heights[np.minimum(idx, len(heights) - 1)] * (1 - dist / self.radius), 0.0)
            out += bump.max(axis=1)
        return out


def cut_shells_with_clearance(steps: InlayLayout, clearance: float, depth: float, start: float,
                              rounds: int = 6) -> tuple[InlayLayout, RimGaps, LocalMargin]:
    """Cut the shells' edge into ``steps`` (a layout with the steps' offsets) at ``start`` mm,
    then locally further in until every measured rim point is ``clearance`` away (see the
    module docstring). Returns the layout (shell column first), the last measurement and the
    margin used; the caller decides what a remaining shortfall means."""
    edges = steps.vertices[steps.faces]
    h = float(np.median(np.linalg.norm(edges[:, 0] - edges[:, 1], axis=1)))
    margin = LocalMargin(radius=max(3 * h, 4 * clearance))
    layout = steps.cut(start, margin, first=True)
    gaps = rim_gaps(layout, depth)
    for _ in range(rounds):
        short = gaps.gap < clearance + TARGET_SLACK
        if not short.any():
            break
        margin.add(gaps.points[short], clearance + 2 * TARGET_SLACK - gaps.gap[short])
        layout = steps.cut(start, margin, first=True)
        gaps = rim_gaps(layout, depth)
    return layout, gaps, margin
