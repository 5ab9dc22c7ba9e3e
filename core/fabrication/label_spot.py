"""Where a part's label goes: a spot on the part's inner side, a reading direction and a layout.

The inner side is given as a mask of faces (those turned away from the model's outer surface);
it falls into patches (faces joined through their edges: a riser between two levels parts
them). Candidate spots are inner faces far from their patch's edge (at least SPREAD mm apart,
the roomiest first). At each, the text may read along the patch's principal axes around it
(along a junction's arm) or along and across the patch's nearest edge, centred on the patch's
run in that direction. A label too long for one line is broken after a dash onto two or three
lines. A quick test (every stroke point inside a face of the spot's patch) comes before the
measurement (``emboss.surface_fit`` with a relief that follows the surface, the thickness under
it included); the spots that pass come larger text first, fewer lines first.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .emboss import DEFAULT_LINE_WIDTH, MIN_HEIGHT, SurfaceFit, surface_fit, text_segments, text_size
from ..errors import TesseraError
from ..geometry.solids import boundary_edges, face_normals

SPREAD = 3.0       # mm between candidate spots
MAX_SPOTS = 10     # candidate spots tried per part
NORMAL_RADIUS = 2.0  # mm: the label's normal is the mean inner normal this near its spot
AXIS_RADIUS = 12.0   # mm: the reading direction follows the inner region this near its spot
MAX_LINES = 3
GAP = 1.5            # mm: a gap this wide between inner faces along the text ends their run
SAME_DIRECTION = math.cos(math.radians(10.0))  # reading directions nearer than 10 degrees are one
STROKE_STEP = 0.75   # mm between the stroke points of the quick test on the inner side


@dataclass(frozen=True)
class LabelSpot:
    """A label placed on a part: text (lines joined by '\\n'), height mm, point (3,) on the
    surface, normal (3,) out of the part there, up (3,) the reading direction's up; fit : the
    surface measured under it (``emboss.surface_fit``, relief following the surface)."""

    text: str
    height: float
    point: np.ndarray
    normal: np.ndarray
    up: np.ndarray
    fit: SurfaceFit = field(compare=False, repr=False)


def line_layouts(label: str, max_lines: int = MAX_LINES) -> list[str]:
    """The label on 1..max_lines lines, broken after dashes, lines as even as they can be:
    '12-13-17' -> ['12-13-17', '12-\\n13-17', '12-\\n13-\\n17']."""
    words = label.split("-")
    out = [label]
    for k in range(2, min(max_lines, len(words)) + 1):
        best = None
        for cut in itertools.combinations(range(1, len(words)), k - 1):
            bounds = (0, *cut, len(words))
            lines = ["-".join(words[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
            lines = [line + "-" for line in lines[:-1]] + [lines[-1]]
            widest = max(len(line) for line in lines)
            if best is None or widest < best[0]:
                best = (widest, "\n".join(lines))
        out.append(best[1])
    return out


def _inner_patches(vertices: np.ndarray, faces: np.ndarray, inner: np.ndarray,
                   centroids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each inner face (len(inner),): its patch (inner faces joined through their edges: a
    riser or a step between two levels of the inner side parts them), the distance (mm) from its
    centroid to the patch's edge, and that nearest edge's direction (len(inner), 3) (zero if the
    patch has no edge)."""
    edges = np.sort(faces[inner][:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    key = edges[:, 0] * len(vertices) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    a, b = order[same] // 3, order[same + 1] // 3  # the two inner faces on one edge
    graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(len(inner), len(inner)))
    patch = connected_components(graph, directed=False)[1]
    rim = np.unique(np.sort(boundary_edges(faces[inner]), axis=1), axis=0)  # undirected: each edge low -> high
    if len(rim) == 0:
        return patch, np.full(len(inner), np.inf), np.zeros((len(inner), 3))
    p, q = vertices[rim[:, 0]], vertices[rim[:, 1]]
    samples, owner = _points_along(p, q, 0.25)
    room, nearest = cKDTree(samples).query(centroids[inner])
    edge = (q - p)[owner[nearest]]
    return patch, room, edge / np.maximum(np.linalg.norm(edge, axis=1), 1e-12)[:, None]


def _points_along(a: np.ndarray, b: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along segments a -> b (k, d), ends included, at most ``step`` mm apart, and the
    segment each lies on."""
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step)).astype(int)
    t = np.concatenate([np.arange(k + 1) / k for k in n])
    i = np.repeat(np.arange(len(a)), n + 1)
    return a[i] + t[:, None] * (b[i] - a[i]), i


def _spots(centroids: np.ndarray, room: np.ndarray, inner: np.ndarray) -> list[int]:
    """Up to MAX_SPOTS inner faces, roomiest first, at least SPREAD mm apart."""
    chosen: list[int] = []
    for k in np.argsort(-room, kind="stable"):
        c = centroids[inner[k]]
        if all(np.linalg.norm(c - centroids[inner[j]]) >= SPREAD for j in chosen):
            chosen.append(int(k))
            if len(chosen) == MAX_SPOTS:
                break
    return chosen


@dataclass(frozen=True)
class _Spot:
    """A candidate spot and the inner side around it. point, normal (3,); axes : reading
    directions (3,) to try; centroids (k, 3) of the inner faces of its patch near it, xy (k, 2)
    their coordinates in the spot's plane (basis (2, 3): e1 = axes[0], e2 = normal x e1),
    corners (k, 3, 2) their corners' there; tree : cKDTree of xy."""

    point: np.ndarray
    normal: np.ndarray
    axes: list[np.ndarray]
    basis: np.ndarray
    centroids: np.ndarray
    xy: np.ndarray
    corners: np.ndarray
    tree: cKDTree
    _along: dict = field(default_factory=dict, compare=False, repr=False)

    def plane(self, direction: np.ndarray) -> np.ndarray:
        """(2,) a vector of the spot's plane in its basis."""
        return self.basis @ direction

    def along(self, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Reading along axes[axis]: its direction r2 and the one across u2 (2,) in the plane,
        and the faces' centroids' coordinates along and across it (k,) (kept)."""
        if axis not in self._along:
            r2 = self.plane(self.axes[axis])
            u2 = np.array([-r2[1], r2[0]])
            self._along[axis] = (r2, u2, self.xy @ r2, self.xy @ u2)
        return self._along[axis]


def _spot(point: np.ndarray, edge: np.ndarray, reach: float, inner_tree: cKDTree, inner_c: np.ndarray,
          inner_n: np.ndarray, inner_a: np.ndarray, inner_tri: np.ndarray, same_patch: np.ndarray) -> _Spot:
    """The spot at ``point``: the mean inner normal near it; as reading directions the principal
    axes of the inner region around it (largest extent first), then along and across ``edge``
    (the direction of the inner region's nearest edge); and the inner faces of its patch
    (``same_patch``, (len(inner_c),) bool) within ``reach`` mm."""
    near = inner_tree.query_ball_point(point, NORMAL_RADIUS)
    normal = (inner_n[near] * inner_a[near, None]).sum(0)
    normal /= max(np.linalg.norm(normal), 1e-12)
    around = inner_tree.query_ball_point(point, AXIS_RADIUS)
    d = inner_c[around] - point
    d -= np.outer(d @ normal, normal)
    cov = (d * inner_a[around, None]).T @ d
    vecs = np.linalg.eigh(cov)[1]
    axes: list[np.ndarray] = []
    for e in (vecs[:, 2], vecs[:, 1], edge, np.cross(normal, edge)):
        e = e - (e @ normal) * normal
        if np.linalg.norm(e) > 1e-6 and all(abs(e @ a) < SAME_DIRECTION * np.linalg.norm(e) for a in axes):
            axes.append(e / np.linalg.norm(e))
    if not axes:  # a single face: any direction in its plane
        e = np.cross(normal, [1.0, 0.0, 0.0])
        if np.linalg.norm(e) < 1e-6:
            e = np.cross(normal, [0.0, 1.0, 0.0])
        axes = [e / np.linalg.norm(e)]
    basis = np.stack([axes[0], np.cross(normal, axes[0])])
    idx = np.asarray(inner_tree.query_ball_point(point, reach), dtype=np.int64)
    idx = idx[same_patch[idx]]
    xy = (inner_c[idx] - point) @ basis.T
    corners = (inner_tri[idx] - point) @ basis.T
    return _Spot(point, normal, axes, basis, inner_c[idx], xy, corners, cKDTree(xy))


def _run(values: np.ndarray, size: float) -> float | None:
    """Where a footprint ``size`` mm long goes on the run of ``values`` (mm along a line, no gap
    over GAP) that holds 0: as near 0 as the run allows; None if the run is shorter."""
    s = np.sort(values)
    if len(s) == 0:
        return None
    breaks = np.flatnonzero(np.diff(s) > GAP)
    starts, ends = np.r_[s[0], s[breaks + 1]], np.r_[s[breaks], s[-1]]
    run = int(np.clip(np.searchsorted(starts, 0.0, side="right") - 1, 0, len(starts) - 1))
    lo, hi = starts[run], ends[run]
    return float(np.clip(0.0, lo + size / 2, hi - size / 2)) if hi - lo >= size else None


def _centred(spot: _Spot, axis: int, width: float, height: float) -> np.ndarray | None:
    """(2,) where in the spot's plane the text's centre goes, reading along axes[axis]: the
    middle of the inner region's run along it through the spot (in the strip of the
    footprint's height), then across it (in the strip of the footprint's width there); None
    if a run is too short."""
    r2, u2, along, across = spot.along(axis)
    t = _run(along[np.abs(across) <= height / 2], width)
    if t is None:
        return None
    u = _run(across[np.abs(along - t) <= width / 2], height)
    return None if u is None else t * r2 + u * u2


@functools.lru_cache(maxsize=256)
def _stroke_points(text: str, height: float, line_width: float) -> np.ndarray:
    """(k, 2) points along the text's stroke centre lines, at most STROKE_STEP mm apart (mm, the
    footprint centred at the origin)."""
    segs = text_segments(text, height, line_width)
    return _points_along(segs[:, 0], segs[:, 1], STROKE_STEP)[0]


def _on_inner_side(spot: _Spot, centre: np.ndarray, axis: int, points: np.ndarray) -> bool:
    """Do all the text's stroke points (k, 2), centred at ``centre`` (2,) and reading along
    axes[axis], fall in the spot's patch (inside one of its faces, seen along the normal)? A
    quick necessary test before measuring the surface."""
    if len(spot.xy) == 0:
        return False
    r2, u2 = spot.along(axis)[:2]
    q = centre + points[:, :1] * r2 + points[:, 1:] * u2
    k = min(8, len(spot.xy))
    j = spot.tree.query(q, k=k)[1].reshape(len(q), k)
    a, b, c = (spot.corners[j, m] for m in range(3))  # (len(q), k, 2)
    p = q[:, None, :]

    def side(u, v, w):  # twice the signed area of (u, v, w)
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    s0, s1, s2 = side(a, b, p), side(b, c, p), side(c, a, p)
    tol = 1e-9
    inside = ((s0 >= -tol) & (s1 >= -tol) & (s2 >= -tol)) | ((s0 <= tol) & (s1 <= tol) & (s2 <= tol))
    return bool(inside.any(axis=1).all())


def find_label_spot(vertices: np.ndarray, faces: np.ndarray, label: str, inner: np.ndarray, *,
                    heights: tuple[float, ...] = (4.0, MIN_HEIGHT), line_width: float = DEFAULT_LINE_WIDTH,
                    depth: float = 0.3, min_wall: float = 0.5) -> LabelSpot:
    """The first spot of ``label_spots``; TesseraError (with the nearest miss's reason) if none."""
    return next(iter(label_spots(vertices, faces, label, inner, heights=heights, line_width=line_width,
                                 depth=depth, min_wall=min_wall)))


def label_spots(vertices: np.ndarray, faces: np.ndarray, label: str, inner: np.ndarray, *,
                heights: tuple[float, ...] = (4.0, MIN_HEIGHT), line_width: float = DEFAULT_LINE_WIDTH,
                depth: float = 0.3, min_wall: float = 0.5) -> Iterator[LabelSpot]:
    """The spots on the part's inner faces that carry ``label``, best first (see the module
    docstring); when they run out, TesseraError with the nearest miss's reason.

    vertices : (n, 3) mm; faces : (m, 3) int; inner : (m,) bool, the faces that may carry it;
    heights : text heights to try, mm, largest first; depth, min_wall : the relief's depth and
    the wall to keep under it, mm.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    inner_idx = np.flatnonzero(np.asarray(inner, dtype=bool))
    if len(inner_idx) == 0:
        raise TesseraError("the part has no inner face to carry its label")
    tri = v[f]
    centroids = tri.mean(1)
    unit, area = face_normals(v, f)
    radius = np.linalg.norm(tri - centroids[:, None], axis=2).max(1)  # farthest corner from the centroid
    patch, room, edge = _inner_patches(v, f, inner_idx, centroids)
    layouts = [(height, text, *text_size(text, height, line_width)) for height in heights
               for text in line_layouts(label)]
    reach = max(math.hypot(w, h) for _, _, w, h in layouts) + AXIS_RADIUS  # a text's centre may move along its run
    inner_tree = cKDTree(centroids[inner_idx])
    all_tree = cKDTree(centroids)
    spots: dict[int, _Spot] = {}
    candidates = _spots(centroids, room, inner_idx)
    why, best_cover = "", -1.0
    for height, text, w, h in layouts:
        points = _stroke_points(text, height, line_width)
        for k in candidates:
            if min(w, h) / 2 > room[k] + 0.25:
                continue
            if k not in spots:
                spots[k] = _spot(centroids[inner_idx[k]], edge[k], reach, inner_tree, centroids[inner_idx],
                                 unit[inner_idx], area[inner_idx], tri[inner_idx], patch == patch[k])
            spot = spots[k]
            for axis, right in enumerate(spot.axes):
                centre = _centred(spot, axis, w, h)
                if centre is None or not _on_inner_side(spot, centre, axis, points):
                    continue
                at = spot.point + centre @ spot.basis  # in the spot's plane, then onto the surface near it
                at = at + ((spot.centroids[spot.tree.query(centre)[1]] - at) @ spot.normal) * spot.normal
                near = np.asarray(all_tree.query_ball_point(at, 0.5 * math.hypot(w, h) + depth + min_wall
                                                            + radius.max()), dtype=np.int64)
                near = near[np.linalg.norm(centroids[near] - at, axis=1)
                            <= 0.5 * math.hypot(w, h) + depth + min_wall + radius[near]]
                up = np.cross(spot.normal, right)
                fit = surface_fit(v, f[near], text, at, spot.normal, up, height=height, line_width=line_width,
                                  depth=depth, below=depth + min_wall, follow=True)
                if fit.ok:
                    yield LabelSpot(text, float(height), at, spot.normal, up, fit)
                if fit.covered > best_cover:
                    best_cover, why = fit.covered, fit.reason
    if best_cover < 0:
        w, h = text_size(line_layouts(label)[-1], heights[-1], line_width)
        why = (f"its smallest layout ({w:.1f} x {h:.1f} mm) finds no straight run of the inner side that long and "
               f"that wide (the roomiest spot is {float(room.max()):.1f} mm from the inner side's edge)")
    raise TesseraError(f"no spot on the inner side carries the label {label!r}: {why}")
