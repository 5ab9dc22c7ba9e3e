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

SAMPLES = (0.0, 0.25, 0.5, 0.75)  # positions along each rim edge where the gap is measured
DEPTH_SAMPLES = (0.25, 0.5, 0.75, 1.0)  # and depths below the surface, as shares of the shell's thickness (the wall's diagonals too)
TARGET_SLACK = 0.01  # mm above the clearance that a measured point must reach


@dataclass(frozen=True)
class RimGaps:
    """Gaps (mm) measured along a shell rim: points (p, 3) at the surface, their gap (p,), the
    smallest gap at the surface and below it (down to the shell's depth)."""

    points: np.ndarray
    gap: np.ndarray
    at_surface: float
    at_depth: float


def rim_gaps(layout: InlayLayout, depth: float, gap: float = 0.0,
             near: tuple[np.ndarray, float] | None = None, bottom: float = 0.0) -> RimGaps:
    """Measure the gap between the shells' edge (layout offset 0) and the skeleton's border
    wall: rim points at the surface and at DEPTH_SAMPLES of ``depth`` mm (the shell's bottom), as
    :func:`wall_gaps` samples the finished parts, against the wall's quads (both diagonals), from
    the border at the surface down to its foot (``depth`` plus the mitred ``gap`` under the shells). Where the offset directions lean along the border (a
    crease) the wall between its top and its foot is nearer than either. Quick, for the cut is
    repeated on it; :func:`wall_gaps` measures the finished parts, treads included. ``near``:
    (sites (s, 3), radius mm): measure only the rim within that radius of the sites (where the
    last margin moved it; elsewhere the cut is what it was). ``bottom`` > 0: the skeleton's depth
    (mm); the band's bottom at that depth (its mitred gap included, within the room the surface
    leaves) is measured too: where the directions converge sharply (an ear's base) it comes back
    up beside the shell's side."""
    from ..geometry.distance import TriangleDistance

    rim = layout.rim_edges(0)
    border = layout.border_edges()
    band = layout.faces[layout.cell < 0] if bottom > 0 else np.zeros((0, 3), dtype=np.int64)
    if near is not None and len(rim):
        sites, radius = cKDTree(near[0]), near[1]
        rim = rim[np.isfinite(sites.query(layout.vertices[rim[:, 0]], distance_upper_bound=radius)[0])]
        border = border[np.isfinite(sites.query(layout.vertices[border[:, 0]],
                                                distance_upper_bound=radius + 2 * (depth + gap))[0])]
        band = band[np.isfinite(sites.query(layout.vertices[band[:, 0]], distance_upper_bound=radius + 2 * bottom)[0])]
    if len(rim) == 0 or len(border) == 0:
        return RimGaps(np.zeros((0, 3)), np.zeros(0), np.inf, np.inf)
    top, foot = layout.vertices, layout.vertices + layout.displacement(depth, gap)
    a, b = border[:, 0], border[:, 1]
    # each quad of the wall split along both diagonals: the skeleton's riser takes one of them
    # (as its footprint's edge runs), and where the directions twist the two folds differ
    wall = TriangleDistance(np.concatenate([np.stack([top[a], foot[a], foot[b]], axis=1),
                                            np.stack([top[a], foot[b], top[b]], axis=1),
                                            np.stack([top[b], foot[b], foot[a]], axis=1),
                                            np.stack([top[b], foot[a], top[a]], axis=1)]))
    if len(band):
        floor = layout.vertices + layout.directions * np.minimum(bottom + (layout.miter - 1) * gap, layout.limit)[:, None]
        return _gaps_along_rim(layout, rim, [wall, TriangleDistance(floor[band])], depth, DEPTH_SAMPLES)
    return _gaps_along_rim(layout, rim, [wall], depth, DEPTH_SAMPLES)



def _gaps_along_rim(layout: InlayLayout, rim: np.ndarray, sets: list, depth: float, shares) -> RimGaps:
    """Gaps from points on the shells' side walls as built to the nearest triangle of ``sets``
    (``distance.TriangleDistance``): each rim edge (a, b) walls down to ``depth`` mm with the
    shell's two triangles (a, a', b') and (a, b', b) (primes at depth), sampled at SAMPLES along
    the edge, at the surface and at ``shares`` of the wall's height. Where the offset directions
    turn along the rim the two triangles fold, and the wall bulges off the straight lines between
    its corners. The points of one sample's column, at most half the depth from its middle, share
    the candidates COLUMN_CANDIDATES times a set's k nearest the middle."""
    top = layout.vertices
    bottom = top + layout.displacement(depth)
    a, b = rim[:, 0], rim[:, 1]
    s = np.asarray(SAMPLES)[None, :, None]

    def wall(t: float) -> np.ndarray:
        """(k * len(SAMPLES), 3) points at height share t (0: surface, 1: depth)."""
        first = top[a][:, None] + t * (bottom[a] - top[a])[:, None] + s * (bottom[b] - bottom[a])[:, None]
        second = top[a][:, None] + s * (top[b] - top[a])[:, None] + t * (bottom[b] - top[b])[:, None]
        return np.where(t >= s, first, second).reshape(-1, 3)

    middle = wall(0.5 * max(shares))
    rows = [near.nearest_rows(middle, COLUMN_CANDIDATES * near.k) for near in sets]

    def distance(points: np.ndarray) -> np.ndarray:
        return np.min([near.among(points, r) for near, r in zip(sets, rows)], axis=0)

    g0 = distance(wall(0.0))
    g1 = np.min([distance(wall(share)) for share in shares], axis=0)
    return RimGaps(wall(0.0), np.minimum(g0, g1), float(g0.min()), float(g1.min()))


COLUMN_CANDIDATES = 3  # a rim column's candidates: this many times the nearest a single point takes


class LocalMargin:
    """A sum of hats: extra offset (mm) near points where the gap fell short, callable on
    points (p, 3) -> (p,) mm."""

    def __init__(self, radius: float) -> None:
        self.radius = float(radius)
        self.rounds: list[tuple[cKDTree, np.ndarray]] = []

    def add(self, sites: np.ndarray, heights: np.ndarray) -> None:
        if len(sites):
            self.rounds.append((cKDTree(sites), np.asarray(heights, dtype=np.float64)))

    def unchanged_by_last(self, points: np.ndarray, pad: float) -> np.ndarray:
        """(p,) bool: the points (p, 3) farther than the radius plus ``pad`` mm from every site
        of the last addition (there, and within ``pad`` of them, the margin is what it was
        before it)."""
        if not self.rounds:
            return np.ones(len(points), dtype=bool)
        tree = self.rounds[-1][0]
        return ~np.isfinite(tree.query(points, distance_upper_bound=self.radius + pad, workers=-1)[0])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        out = np.zeros(len(points))
        for tree, heights in self.rounds:
            near = np.flatnonzero(np.isfinite(tree.query(points, distance_upper_bound=self.radius, workers=-1)[0]))
            if len(near) == 0:
                continue
            k = min(16, len(heights))
            dist, idx = tree.query(points[near], k=k, distance_upper_bound=self.radius, workers=-1)
            dist, idx = np.asarray(dist).reshape(len(near), k), np.asarray(idx).reshape(len(near), k)
            hit = np.isfinite(dist)
            bump = np.where(hit, heights[np.minimum(idx, len(heights) - 1)] * (1 - dist / self.radius), 0.0)
            out[near] += bump.max(axis=1)
        return out


def cut_shells_with_clearance(steps: InlayLayout, clearance: float, depth: float, start: float,
                              rounds: int = 6, margin: LocalMargin | None = None, moved: np.ndarray | None = None,
                              bottom: float = 0.0) -> tuple[InlayLayout, RimGaps, LocalMargin]:
    """Cut the shells' edge into ``steps`` (a layout with the steps' offsets) at ``start`` mm,
    then locally further in until every measured rim point is ``clearance`` away (see the
    module docstring); ``margin``: one to start from (a later round's, see :func:`wall_gaps`),
    ``moved`` (s, 3): the sites its last addition moved (the rim is measured only near them:
    elsewhere the cut is what was measured before), ``bottom`` the skeleton's depth (see
    :func:`rim_gaps`). Returns the layout (shell column first), the last measurement and the
    margin used; the caller decides what a remaining shortfall means."""
    corners = steps.vertices[steps.faces]
    lengths = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
    if margin is None:
        margin = LocalMargin(radius=max(3 * float(np.median(lengths[:, 0])), 4 * clearance))
    longest = float(lengths.max(initial=0.0))
    layout = steps.cut(start, margin, first=True)
    gaps = rim_gaps(layout, depth, clearance, near=None if moved is None else (moved, 1.5 * margin.radius),
                    bottom=bottom)
    last: tuple[cKDTree, np.ndarray, np.ndarray] | None = None   # the last round's short sites, gaps, heights
    for _ in range(rounds):
        short = gaps.gap < clearance + TARGET_SLACK
        if not short.any():
            break
        sites, gap = gaps.points[short], gaps.gap[short]
        heights = _secant_heights(sites, gap, clearance + 2 * TARGET_SLACK, last, margin.radius / 2)
        margin.add(sites, heights)
        last = (cKDTree(sites), gap, heights)
        # the margin grew only near the sites: elsewhere the cut crosses the edges where it did
        layout = steps.cut(start, margin, first=True, again=(layout, margin.unchanged_by_last(steps.vertices, longest)))
        gaps = rim_gaps(layout, depth, clearance, near=(sites, 1.5 * margin.radius), bottom=bottom)
    return layout, gaps, margin


MIN_GAIN = 0.25  # the least gain (mm of gap per mm of margin) a secant step assumes: at most 4x the shortfall


def _secant_heights(sites: np.ndarray, gap: np.ndarray, target: float,
                    last: tuple[cKDTree, np.ndarray, np.ndarray] | None, radius: float) -> np.ndarray:
    """(p,) mm of margin to add at short ``sites`` (p, 3) with ``gap`` (p,) mm: the shortfall to
    ``target``, divided by the gain the last round's margin had there (its gap's rise per mm of
    margin, at the nearest of its sites within ``radius``; between MIN_GAIN and 1). Where the
    walls lean under the shell (a sharp bend) a mm of margin gains a fraction of a mm of gap, and
    the plain shortfall would take many rounds to get there."""
    shortfall = target - gap
    if last is None:
        return shortfall
    tree, before, height = last
    dist, idx = tree.query(sites, distance_upper_bound=radius, workers=-1)
    seen = np.isfinite(dist)
    gain = np.ones(len(sites))
    i = idx[seen]
    gain[seen] = np.clip((gap[seen] - before[i]) / np.maximum(height[i], 1e-9), MIN_GAIN, 1.0)
    return shortfall / gain


def wall_gaps(layout: InlayLayout, skeleton_vertices: np.ndarray, skeleton_faces: np.ndarray,
              depth: float) -> RimGaps:
    """The gap between each shell's side wall and the skeleton as built (its triangles): points
    along the shell's rim, at the surface and at DEPTH_SAMPLES of the shell's ``depth`` (mm). The
    skeleton's steps are only final once the gap under the shells is set, which moves the wall's
    lower end; this measures what the parts are."""
    from ..geometry.distance import TriangleDistance

    rim = layout.rim_edges(0)
    if len(rim) == 0:
        return RimGaps(np.zeros((0, 3)), np.zeros(0), np.inf, np.inf)
    return _gaps_along_rim(layout, rim, [TriangleDistance(skeleton_vertices[skeleton_faces])], depth, DEPTH_SAMPLES)


# --------------------------------------------------------------------------- below the shells

GAP_ROUNDS = 6  # rounds of measuring the gap under the shells and deepening the step below
SLIVER_CANDIDATES = 8  # nearest triangle centres measured per vertex between the sheets (its two rings' faces are measured too)
PROBE_CANDIDATES = 8  # triangle centres nearest a probed face's centre measured for its probes (the faces touching it are measured too)
MAX_GAP_MITER = 4.0  # the clearance under a shell is lengthened at most this many times


@dataclass(frozen=True)
class BelowGaps:
    """The clearance under the shells: miter (n,), the factor on the clearance per vertex that
    keeps it; gap, the smallest gap measured (mm) between a shell's bottom and the step below;
    point (3,) where (mm, on the surface); vertex_gap (n,) the gap measured at each vertex of the
    step under the shells (mm; inf elsewhere)."""

    miter: np.ndarray
    gap: float
    point: np.ndarray
    vertex_gap: np.ndarray

    def without(self, gone: np.ndarray, vertices: np.ndarray, clearance: float) -> "BelowGaps":
        """These gaps less the vertices ``gone`` (n,) bool (where the steps retreated);
        ``vertices`` (n, 3) mm, to say where the smallest is; ``clearance`` (mm) stands for the
        gap where no step is left under a shell."""
        kept = np.where(gone, np.inf, self.vertex_gap)
        worst = int(np.argmin(kept))
        gap = float(kept[worst]) if np.isfinite(kept[worst]) else float(clearance)
        return BelowGaps(self.miter, gap, vertices[worst], kept)


def gaps_below_shells(layout: InlayLayout, shell: float, clearance: float, keep: float = 0.0,
                      rounds: int = GAP_ROUNDS, start: np.ndarray | None = None) -> BelowGaps:
    """Deepen the first step under the shells until it is ``clearance`` (mm) below the shells'
    bottom everywhere, measured, not estimated.

    The shells' bottom is the surface offset ``shell`` mm along the offset directions; the step's
    top lies ``miter x clearance`` deeper. Where the directions converge (a crease, a tight
    bend) the two sheets come nearer than the difference of their depths, so the gap is measured
    between the sheets as triangles (each sheet's vertices against the other's faces, both ways);
    where it falls short of the clearance plus TARGET_SLACK, that vertex's mitre grows by the
    shortfall over the gap's gain per unit of mitre (a secant step from its last two
    measurements; its neighbours' grows a little, so the step stays smooth), aiming at the
    clearance plus twice the slack (the sheets start there: a flat place is not short), up to
    MAX_GAP_MITER, for ``rounds`` rounds. Nowhere does
    it grow past the room the surface leaves (``layout.limit``) less ``keep`` mm of skeleton under
    the step: there the gap stays short and is reported (``gap``, ``point``), not refused.
    ``start`` (k,): mitres found before for the first k vertices (an earlier cut of the same
    steps: its vertices keep their numbers), to start from.
    """
    from ..geometry.distance import TriangleDistance
    from ..geometry.solids import _averaging

    target, enough = clearance + 2 * TARGET_SLACK, clearance + TARGET_SLACK   # what a growth aims at; what is short
    miter = starting_miter(layout.miter, clearance)
    room = np.maximum(miter, (np.asarray(layout.limit) - shell - keep) / max(clearance, 1e-9))  # (n,) the most it may grow
    if start is not None:
        k = min(len(start), len(miter))
        miter[:k] = np.minimum(np.maximum(miter[:k], start[:k]), room[:k])
    # the step's top under the shells and between them and the skeleton's wall
    under = layout.footprint(1) & (layout.cell >= 0) if layout.beyond.shape[1] > 1 else np.zeros(len(layout.faces), bool)
    if not under.any() or clearance <= 0:
        return BelowGaps(miter, float(clearance), np.zeros(3), np.full(len(miter), np.inf))
    shell_faces = layout.faces[layout.beyond[:, 0]]
    step_faces = layout.faces[under]
    moving = np.unique(layout.faces[under])
    bottom = layout.vertices + shell * layout.directions
    below = TriangleDistance(bottom[shell_faces], k=SLIVER_CANDIDATES)
    spread = _averaging(len(layout.vertices), layout.faces)
    slot = np.full(len(miter), -1)
    slot[moving] = np.arange(len(moving))
    candidates: list[np.ndarray | None] = [None, None]  # the probes' triangles, found in the first round
    # the faces near each vertex and each probed face on the other sheet are candidates too (the
    # nearest centres miss a large triangle): a vertex's two rings (a cut vertex a hair away from
    # another holds none of the faces the other does), the faces touching a probed face
    shell_rows, step_rows = np.flatnonzero(layout.beyond[:, 0]), np.flatnonzero(under)
    incidence = _incidence(layout.faces, len(layout.vertices))                      # (n, m)
    ring = incidence[moving] @ incidence.T                                           # (moving, n)
    sheets = [incidence[:, shell_rows], incidence[:, step_rows]]                     # (n, faces of each sheet)
    own = [_padded_rows(ring @ sheet) for sheet in sheets]
    over_rows = shell_rows[np.isin(shell_faces, moving).all(axis=1)]
    touching = [_padded_rows(incidence.T[rows] @ sheet) for rows, sheet in ((step_rows, sheets[0]), (over_rows, sheets[1]))]
    gap = np.full(len(moving), np.inf)
    check = np.ones(len(moving), dtype=bool)  # what to measure (again): all, then what moved
    seen = np.full(len(moving), np.inf), np.zeros(len(moving))   # each vertex's gap and mitre measured before the last
    last = np.zeros(len(moving))                                 # its mitre at the last measurement
    step_top: TriangleDistance | None = None                     # the step's top, as it moves
    for _ in range(rounds + 1):
        top = layout.vertices + (shell + miter * clearance)[:, None] * layout.directions
        v = moving[check]
        seen = np.where(check, gap, seen[0]), np.where(check, last, seen[1])
        last = np.where(check, miter[moving], last)
        if step_top is None:  # each vertex's candidates: its nearest centres then (the sheets move little)
            step_top = TriangleDistance(top[step_faces], k=SLIVER_CANDIDATES)
            rows = [np.concatenate([below.nearest_rows(top[moving]), own[0]], axis=1),
                    np.concatenate([step_top.nearest_rows(bottom[moving]), own[1]], axis=1)]
        else:
            step_top = step_top.moved(top[step_faces])
        at = np.flatnonzero(check)
        gap[check] = np.minimum(below.among(top[v], rows[0], rows=at), step_top.among(bottom[v], rows[1], rows=at))
        # between the sheets' vertices the gap can dip lower (the sheets tilt against each other
        # across a face): each face's centre and edge midpoints count for its corners too
        for side, (faces, sheet, other) in enumerate(((step_faces, top, below), (layout.faces[over_rows], bottom, step_top))):
            ends = slot[faces]
            redo = check[ends].any(axis=1)
            corners = sheet[faces]                                                # (f, 3, 3)
            probes = np.concatenate([corners.mean(axis=1)[:, None], 0.5 * (corners + np.roll(corners, 1, axis=1))],
                                    axis=1).reshape(-1, 3)
            if candidates[side] is None:  # the sheets move little from round to round: keep the triangles
                nearest = other.nearest_rows(corners.mean(axis=1), PROBE_CANDIDATES)        # the face centre's nearest centres
                candidates[side] = np.concatenate([nearest, touching[side]], axis=1)
            d = other.among(probes.reshape(len(faces), 4, 3)[redo].reshape(-1, 3), candidates[side],
                            rows=np.repeat(np.flatnonzero(redo), 4))
            np.minimum.at(gap, ends[redo], d.reshape(-1, 4).min(axis=1)[:, None])
        short = gap < enough
        if not short.any() or _ == rounds:
            break
        # each short vertex's mitre grows by its shortfall over the gap's gain per unit of mitre:
        # the secant from its last measurement, or (first) the gap's share of the sheets' distance
        m = miter[moving]
        secant = np.isfinite(seen[0]) & (m > seen[1] + 1e-6)
        gain = np.where(secant, (gap - seen[0]) / (clearance * np.where(secant, m - seen[1], 1.0)),
                        np.maximum(gap, 0.05 * clearance) / (clearance * m))
        gain = np.clip(gain, np.where(secant, MIN_GAIN, 0.0), 1.0)
        grow = np.ones(len(miter))
        grow[moving[short]] = 1 + (target - gap[short]) / (clearance * gain[short] * m[short])
        grow = np.maximum(grow, spread @ grow)  # the neighbours move a little too
        before = miter
        miter = np.minimum(np.minimum(miter * grow, MAX_GAP_MITER), room)
        changed = miter > before + 1e-9  # (the averaging's rounding moves every vertex by 1e-16)
        if not changed.any():  # what is still short is capped by the room: measured already
            break
        check = changed[moving] | (spread @ changed.astype(float) > 0)[moving]
    worst = int(np.argmin(gap))
    vertex_gap = np.full(len(miter), np.inf)
    vertex_gap[moving] = gap
    return BelowGaps(miter, float(gap[worst]), layout.vertices[moving[worst]], vertex_gap)


def starting_miter(miter: np.ndarray, clearance: float) -> np.ndarray:
    """(n,) the mitres :func:`gaps_below_shells` starts from: ``miter`` (n,) scaled so that a flat
    place aims at the clearance plus twice TARGET_SLACK (it is then not short)."""
    return np.asarray(miter, dtype=np.float64) * ((clearance + 2 * TARGET_SLACK) / max(clearance, 1e-9))


def _incidence(faces: np.ndarray, n_vertices: int):
    """(n, m) sparse: vertex i lies on face j."""
    from scipy.sparse import csr_matrix

    m = len(faces)
    return csr_matrix((np.ones(3 * m), (faces.ravel(), np.repeat(np.arange(m), 3))), shape=(n_vertices, m))


def _padded_rows(matrix) -> np.ndarray:
    """(r, k) the column indices of each row's entries of a sparse (r, c) matrix, -1 padding."""
    near = matrix.tocsr()
    counts = np.diff(near.indptr)
    out = np.full((near.shape[0], int(counts.max(initial=0))), -1, dtype=np.int64)
    rows = np.repeat(np.arange(near.shape[0]), counts)
    out[rows, np.arange(len(near.indices)) - near.indptr[rows]] = near.indices
    return out
