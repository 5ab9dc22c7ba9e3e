"""Packing parts into the build volumes of a powder-bed printer (MJF, SLS).

Powder holds the parts up, so they need no supports and may sit anywhere in the volume; only a
minimum spacing between them is required. Parts are packed by *dropping them from above onto
height fields*, which follows their shapes (bowls nest into bowls) rather than their boxes:

- Each part is laid flat (its convex hull's smallest width along z, either side up) and turned
  ``rotations`` ways about z. Its surface is cut into small triangles (edges <= cell / 2).
- An oriented part is rasterised on an XY grid of columns into a *bottom map*: in every column
  the box of a small triangle touches, at most that triangle's lowest z.
- A build keeps a *top map*: per column, the lowest z that a part dropped later may reach.
  A placed part raises it with the boxes of its upward triangles grown by a ball of radius
  ``spacing`` (a box at horizontal distance d from a column lifts it to the box's top +
  sqrt(spacing^2 - d^2)), so whatever lands on the map keeps at least ``spacing`` away.
- The landing height of a part at grid offset p is max over its columns q of
  ``top[p + q] - bottom[q]``. The search runs on ``cell`` mm columns for every orientation:
  on every third offset at once (one shifted slice per column), then exactly around the best
  few. The winner is then landed again on a map of columns four times finer, within one
  column of where it was found. A part goes where its top ends lowest (ties: nearest the
  corner) in the first build where it fits; otherwise a new build opens.

Parts are placed largest first. The result is conservative: every part lies in the volume and
at least ``spacing`` from every other (``check_packing`` measures it on the real meshes), and
the parts come out in reverse order by lifting each one straight up, so nothing interlocks.
Steep walls cost the most: a column holds the highest point over its whole square, so walls
at angle a to the floor keep about cell * sin(a) more than ``spacing`` (``cell`` trades this
against time).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..errors import ParameterError, TesseraError

HP5200 = (380.0, 284.0, 380.0)
"""Build volume of an HP Jet Fusion 5200 (MJF), x y z mm."""
FINE = 4
"""Fine map cells per coarse column, along x and along y."""
STRIDE = 3
"""The coarse search tries every STRIDE-th offset along x and y, then refines around the best."""

Progress = Callable[[float, str], None]


# -- results -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Build:
    """One build volume's parts.

    placements : (part index, (4, 4) rigid transform) pairs in placing order; the transform
        maps the part's own vertices (mm) into the build's frame, whose corner is the origin
        (the build is 0 <= x, y, z <= volume).
    volume : the build volume, x y z mm.
    parts_volume : sum of the placed parts' volumes, mm^3.
    height : highest point of any placed part, mm.
    """

    placements: list[tuple[int, np.ndarray]]
    volume: tuple[float, float, float]
    parts_volume: float
    height: float

    @property
    def density(self) -> float:
        """Parts' volume / the whole build volume."""
        return self.parts_volume / float(np.prod(self.volume))

    @property
    def packed_density(self) -> float:
        """Parts' volume / the volume up to the highest part (x * y * height): the density of a
        build filled to that height."""
        x, y, _ = self.volume
        return self.parts_volume / (x * y * self.height) if self.height > 0 else 0.0


@dataclass(frozen=True)
class Packing:
    """All builds. build_of : (n,) the build index of each part; seconds : time ``pack`` took;
    names : the parts' labels."""

    builds: list[Build]
    build_of: np.ndarray
    volume: tuple[float, float, float]
    spacing: float
    seconds: float = 0.0
    names: list[str] = field(default_factory=list)

    def transform_of(self, part: int) -> np.ndarray:
        """(4, 4) transform of a part in its build."""
        for index, transform in self.builds[int(self.build_of[part])].placements:
            if index == part:
                return transform
        raise KeyError(part)


# -- geometry helpers --------------------------------------------------------------------------

def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (mm^3) of a closed, outward-oriented mesh. vertices : (k, 3); faces : (f, 3)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def apply_transform(vertices: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """(k, 3) vertices moved by a (4, 4) transform."""
    return vertices @ transform[:3, :3].T + transform[:3, 3]


def closed_and_oriented(faces: np.ndarray) -> bool:
    """Does every edge of faces (f, 3) border exactly two faces that run it in opposite directions?"""
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    n = int(faces.max()) + 1
    key = np.sort(e[:, 0] * n + e[:, 1])
    if len(key) > 1 and np.any(key[1:] == key[:-1]):
        return False
    rev = e[:, 1] * n + e[:, 0]
    pos = np.clip(np.searchsorted(key, rev), 0, len(key) - 1)
    return bool(np.all(key[pos] == rev))


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _frame(vertices: np.ndarray) -> np.ndarray:
    """Rows x, y, z of a frame in which the part lies flat: z across its convex hull's smallest
    width (the normal of a hull facet), x and y along the smallest rectangle around its
    outline seen along z. Falls back to principal axes for degenerate (flat) point sets."""
    from scipy.spatial import ConvexHull, QhullError

    p = vertices - vertices.mean(axis=0)
    try:
        hull = ConvexHull(p)
    except (QhullError, ValueError):
        _, _, vt = np.linalg.svd(p, full_matrices=False)
        return vt if np.linalg.det(vt) > 0 else vt * np.array([[1.0], [1.0], [-1.0]])
    h = p[hull.vertices]
    # facet normals, one per direction to 0.02 rad (a smooth hull has many nearly alike)
    q = np.round(hull.equations[:, :3] / 0.02).astype(np.int64) + 64
    _, first = np.unique((q[:, 0] * 129 + q[:, 1]) * 129 + q[:, 2], return_index=True)
    planes = hull.equations[first]
    widths = -planes[:, 3] - (h @ planes[:, :3].T).min(axis=0)  # facet planes: n.x + d <= 0
    up = planes[int(np.argmin(widths)), :3]
    u = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(up, u)
    flat = np.stack([h @ u, h @ w], axis=1)
    try:
        ring = flat[ConvexHull(flat).vertices]
        edges = np.roll(ring, -1, axis=0) - ring
        theta = np.arctan2(edges[:, 1], edges[:, 0])
    except (QhullError, ValueError):
        theta = np.zeros(1)
    c, s = np.cos(theta), np.sin(theta)
    along, across = flat @ np.stack([c, s]), flat @ np.stack([-s, c])       # (k, edges)
    t = theta[int(np.argmin(np.ptp(along, axis=0) * np.ptp(across, axis=0)))]
    x = math.cos(t) * u + math.sin(t) * w
    return np.stack([x, np.cross(up, x), up])


def _poses(vertices: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Rotations (3, 3) that lay the part in its ``_frame``: the first two with its smallest
    width along z (either side up), the other four standing it on its other two axes; also
    the frame's extents, sorted small to large."""
    frame = _frame(vertices)
    extents = np.ptp(vertices @ frame.T, axis=0)
    if extents[0] < extents[1]:          # x along the longer side of the outline
        frame = np.stack([frame[1], -frame[0], frame[2]])
        extents = extents[[1, 0, 2]]
    flip = np.diag([1.0, -1.0, -1.0])   # upside down, turned about x
    stand_x = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])   # x up
    stand_y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # y up
    poses = []
    for r in (frame, stand_y @ frame, stand_x @ frame):
        poses += [r, flip @ r]
    return poses, np.sort(extents)


def surface_elements(vertices: np.ndarray, faces: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    """The surface cut into small triangles, no edge longer than ``max_edge`` mm. Returns
    corners (m, 3, 3) mm and each small triangle's outward normal (m, 3), unnormalised (that of
    its face)."""
    tri = vertices[faces]
    return bisect(tri, np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), max_edge)


def bisect(tri: np.ndarray, normals: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Halve triangles (m, 3, 3) across their longest edge until no edge is longer than
    ``max_edge`` (the pieces need not share vertices); normals (m, 3) go with them."""
    done_tri, done_nrm = [], []
    limit = max_edge * max_edge
    while len(tri):
        d = tri - tri[:, [1, 2, 0]]                      # p0 - p1, p1 - p2, p2 - p0
        sq = np.einsum("mkd,mkd->mk", d, d)
        longest = sq.argmax(axis=1)
        short = sq.max(axis=1) <= limit
        if short.any():
            done_tri.append(tri[short])
            done_nrm.append(normals[short])
            tri, normals, longest = tri[~short], normals[~short], longest[~short]
        # turn the corners (keeping their cyclic order) so that the longest edge runs p0 -> p1
        tri = np.take_along_axis(tri, ((longest[:, None] + np.arange(3)[None, :]) % 3)[:, :, None], axis=1)
        mid = 0.5 * (tri[:, 0] + tri[:, 1])
        tri = np.concatenate([np.stack([tri[:, 0], mid, tri[:, 2]], axis=1),
                              np.stack([mid, tri[:, 1], tri[:, 2]], axis=1)])
        normals = np.concatenate([normals, normals])
    if not done_tri:
        return np.zeros((0, 3, 3)), np.zeros((0, 3))
    return np.concatenate(done_tri), np.concatenate(done_nrm)


# -- rasterising --------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Shape:
    """A part in one orientation, rasterised. rotation (3, 3) = turn about z (angle) @ pose;
    lo (3,) min corner of the rotated part; size (3,) its extents mm; cols (n, 2) the columns
    its footprint touches; bottom (n,) a lower bound of the part's z above lo in each, mm."""

    rotation: np.ndarray
    lo: np.ndarray
    size: np.ndarray
    cols: np.ndarray
    bottom: np.ndarray
    pose: int
    angle: float


def _boxes(corners: Sequence[np.ndarray], rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes (lo (m, 3), hi (m, 3)) of small triangles (three (m, 3) corner
    arrays) once rotated."""
    a, b, c = (x @ rotation.T for x in corners)
    return np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)


def _span(first: np.ndarray, last: np.ndarray) -> list[np.ndarray]:
    """Cell indices first + k, capped at last, for k = 0 .. max(last - first): every cell from
    first to last of each box appears at least once (some more than once)."""
    return [np.minimum(first + k, last) for k in range(int((last - first).max()) + 1 if len(first) else 1)]


def _shapes(vertices: np.ndarray, corners: Sequence[np.ndarray], normals: np.ndarray, poses: Sequence[np.ndarray],
            pose: int, angles: Sequence[float], cell: float) -> list[_Shape]:
    """Rasterise a part's small triangles (three (m, 3) corner arrays, normals (m, 3)) in pose
    ``poses[pose]`` turned about z by each angle, on columns of ``cell`` mm.

    Only triangles that do not face up can be lowest in a column (below any other point of the
    part there is a point of its surface that does not face up): each sets, in every column
    its box touches, the bottom to at most its lowest z.
    """
    rot0 = poses[pose]
    down = normals @ rot0[2] <= 1e-12 * np.linalg.norm(normals, axis=1)
    posed = [x[down] @ rot0.T for x in corners]
    z = np.minimum(np.minimum(posed[0][:, 2], posed[1][:, 2]), posed[2][:, 2])
    out = []
    for angle in angles:
        rot = _rot_z(angle) @ rot0
        v = vertices @ rot.T
        lo = v.min(axis=0)
        size = v.max(axis=0) - lo
        turn = _rot_z(angle)[:2, :2]
        xy = [p[:, :2] @ turn.T for p in posed]
        blo = np.minimum(np.minimum(xy[0], xy[1]), xy[2]) - lo[:2]
        bhi = np.maximum(np.maximum(xy[0], xy[1]), xy[2]) - lo[:2]
        kx, ky = int(math.floor(size[0] / cell)) + 1, int(math.floor(size[1] / cell)) + 1
        i0, j0 = np.floor(blo / cell).astype(np.int64).T
        i1, j1 = np.floor(bhi / cell).astype(np.int64).T
        for a, k in ((i0, kx), (j0, ky), (i1, kx), (j1, ky)):
            np.clip(a, 0, k - 1, out=a)
        bottom = np.full(kx * ky, np.inf)
        zb = z - lo[2]
        for i in _span(i0, i1):
            for j in _span(j0, j1):
                np.minimum.at(bottom, i * ky + j, zb)
        used = np.flatnonzero(np.isfinite(bottom))
        out.append(_Shape(rot, lo, size, np.stack([used // ky, used % ky], axis=1), bottom[used], pose, angle))
    return out


@dataclass
class _Part:
    index: int
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    volume: float
    poses: list[np.ndarray]
    extents: np.ndarray            # extents laid flat, small to large
    closed: bool


class _BuildState:
    """A build being filled: its fine top map (FINE * nx, FINE * ny) and the coarse one
    (nx, ny) pooled from it, mm above the floor, and what was placed."""

    def __init__(self, grid: tuple[int, int]):
        self.top = np.zeros(grid)
        self.fine_top = np.zeros((grid[0] * FINE, grid[1] * FINE))
        self.placements: list[tuple[int, np.ndarray]] = []
        self.parts_volume = 0.0
        self.height = 0.0
        self._phases: list[list[np.ndarray]] | None = None

    def phases(self) -> list[list[np.ndarray]]:
        """top[a::STRIDE, b::STRIDE] as contiguous float32 arrays, [a][b] (kept until the top
        map changes). float32 only ranks the offsets; landings are recomputed in float64."""
        if self._phases is None:
            self._phases = [[np.ascontiguousarray(self.top[a::STRIDE, b::STRIDE], dtype=np.float32)
                             for b in range(STRIDE)] for a in range(STRIDE)]
        return self._phases

    def raise_fine(self, corner: tuple[int, int], raised: np.ndarray) -> None:
        """Raise the fine map to ``raised`` (a block whose first cell is ``corner``) where that is
        higher, and the coarse map over the columns the block touches (max of their fine cells)."""
        i, j = corner
        block = self.fine_top[i: i + raised.shape[0], j: j + raised.shape[1]]
        np.maximum(block, raised[: block.shape[0], : block.shape[1]], out=block)
        ci0, cj0 = i // FINE, j // FINE
        ci1, cj1 = -(-(i + block.shape[0]) // FINE), -(-(j + block.shape[1]) // FINE)
        pooled = self.fine_top[ci0 * FINE: ci1 * FINE, cj0 * FINE: cj1 * FINE]
        self.top[ci0:ci1, cj0:cj1] = pooled.reshape(ci1 - ci0, FINE, cj1 - cj0, FINE).max(axis=(1, 3))
        self._phases = None


# -- the packer ----------------------------------------------------------------------------------

class _Packer:
    """Grid, orientations, search and placement for one call of ``pack``."""

    def __init__(self, volume: tuple[float, float, float], spacing: float, cell: float, rotations: int):
        self.volume = volume
        self.spacing, self.cell, self.fine = float(spacing), float(cell), float(cell) / FINE
        self.angles = [2 * math.pi * k / rotations for k in range(rotations)]
        x, y, _ = self.volume
        self.grid = (int(math.floor(x / cell)) + 1, int(math.floor(y / cell)) + 1)
        self._corner: dict = {}
        self.ball = self._ball()

    def _ball(self) -> tuple[np.ndarray, np.ndarray]:
        """(footprint, lift) of the spacing ball between fine cells: a cell whose square lies at
        distance d from another's lifts it by sqrt(spacing^2 - d^2) (footprint: d <= spacing)."""
        m = int(math.ceil(self.spacing / self.fine)) + 1
        gap = np.maximum(np.abs(np.arange(-m, m + 1)) - 1, 0) * self.fine
        d2 = gap[:, None] ** 2 + gap[None, :] ** 2
        foot = d2 <= self.spacing ** 2
        return foot, np.where(foot, np.sqrt(np.maximum(self.spacing ** 2 - d2, 0.0)), 0.0)

    def fitting(self, part: _Part, poses: Sequence[int]) -> list[tuple[int, list[float]]]:
        """(pose, angles) of a part whose extents fit an empty build, per pose with any."""
        size = np.asarray(self.volume)
        out = []
        for k in poses:
            angles = [a for a in self.angles
                      if np.all(np.ptp(part.vertices @ (_rot_z(a) @ part.poses[k]).T, axis=0) <= size)]
            if angles:
                out.append((k, angles))
        return out

    def best_spot(self, state: _BuildState, shape: _Shape) -> tuple[float, int, int, float] | None:
        """(score, i, j, z) of the best landing of ``shape`` on the coarse map, or None.

        The landing height at offset (i, j) is max over the part's columns q of
        top[(i, j) + q] - bottom[q]; it is computed on every STRIDE-th offset with one shifted
        slice per column, then exactly at the offsets around the best few."""
        x, y, zmax = self.volume
        c, st = self.cell, STRIDE
        mx = int(math.floor((x - shape.size[0]) / c))
        my = int(math.floor((y - shape.size[1]) / c))
        if mx < 0 or my < 0 or shape.size[2] > zmax:
            return None
        nx, ny = mx // st + 1, my // st + 1
        phases = state.phases()
        land = np.full((nx, ny), -np.inf, dtype=np.float32)
        tmp = np.empty((nx, ny), dtype=np.float32)
        for (qi, qj), b in zip(shape.cols.tolist(), shape.bottom.tolist()):
            a, d = qi // st, qj // st
            np.subtract(phases[qi - a * st][qj - d * st][a: a + nx, d: d + ny], b, out=tmp)
            np.maximum(land, tmp, out=land)
        score = land + self._tie(nx, ny)
        score[land > zmax - shape.size[2]] = np.inf
        k = min(4, score.size)
        best = np.argpartition(score.ravel(), k - 1)[:k]
        best = best[np.isfinite(score.ravel()[best])]
        if len(best) == 0:
            return None
        off = np.arange(-(st - 1), st)
        ci = np.clip((best // ny * st)[:, None, None] + off[None, :, None], 0, mx)
        cj = np.clip((best % ny * st)[:, None, None] + off[None, None, :], 0, my)
        return self._land(state.top, shape, c, (ci, cj), zmax)

    @staticmethod
    def _land(top: np.ndarray, shape: _Shape, cell: float, offsets, zmax: float):
        """The best of some offsets (two int arrays that broadcast), landed exactly on ``top``:
        (score = where the part's top ends + tie-break, i, j, z), or None if none fits."""
        ci, cj = (a.ravel() for a in np.broadcast_arrays(*offsets))
        ny = top.shape[1]
        z = (np.take(top, (ci * ny + cj)[:, None] + (shape.cols[:, 0] * ny + shape.cols[:, 1])[None, :])
             - shape.bottom[None, :]).max(axis=1)
        score = z + 1e-4 * cell * (ci + cj)
        score[z > zmax - shape.size[2]] = np.inf
        m = int(np.argmin(score))
        if not np.isfinite(score[m]):
            return None
        return float(score[m] + shape.size[2]), int(ci[m]), int(cj[m]), float(max(z[m], 0.0))

    def _tie(self, nx: int, ny: int) -> np.ndarray:
        """(nx, ny) tie-break of the coarse offsets: a little higher away from the corner."""
        if (nx, ny) not in self._corner:
            step = 1e-4 * self.cell * STRIDE
            self._corner[nx, ny] = (step * (np.arange(nx)[:, None] + np.arange(ny)[None, :])).astype(np.float32)
        return self._corner[nx, ny]

    def place(self, state: _BuildState, part: _Part, corners: Sequence[np.ndarray], normals: np.ndarray,
              shape: _Shape, i: int, j: int) -> np.ndarray:
        """Put a part found at coarse column (i, j): land it on the fine map within one column of
        there, then raise the maps. corners, normals : its small triangles. Returns its (4, 4)
        transform."""
        f = self.fine
        x, y, zmax = self.volume
        (fine,) = _shapes(part.vertices, corners, normals, part.poses, shape.pose, [shape.angle], f)
        mx, my = int(math.floor((x - fine.size[0]) / f)), int(math.floor((y - fine.size[1]) / f))
        around = np.arange(-FINE, FINE + 1)
        pi = np.clip(FINE * i + around, 0, mx)[:, None]
        pj = np.clip(FINE * j + around, 0, my)[None, :]
        landed = self._land(state.fine_top, fine, f, (pi, pj), zmax)
        if landed is None:  # cannot happen: the coarse map is the fine one pooled
            raise TesseraError(f"internal error: part {part.name} does not land on the fine map")
        _, fi, fj, z = landed
        transform = np.eye(4)
        transform[:3, :3] = fine.rotation
        transform[:3, 3] = np.array([fi * f, fj * f, z]) - fine.lo
        up = normals @ fine.rotation[2] >= -1e-12 * np.linalg.norm(normals, axis=1)
        lo, hi = _boxes([c[up] for c in corners], fine.rotation)
        state.raise_fine(*self.dilated(lo + transform[:3, 3], hi + transform[:3, 3], state.fine_top.shape))
        state.placements.append((part.index, transform))
        state.parts_volume += part.volume
        state.height = max(state.height, z + float(fine.size[2]))
        return transform

    def dilated(self, lo: np.ndarray, hi: np.ndarray, grid: tuple[int, int]) -> tuple[tuple[int, int], np.ndarray]:
        """The fine top map that boxes (lo, hi (m, 3), build frame) make, grown by the spacing
        ball: (first cell, block), the block covering the boxes and the ball around them."""
        from scipy.ndimage import grey_dilation

        f = self.fine
        foot, lift = self.ball
        m = foot.shape[0] // 2
        i0, j0 = np.floor(lo[:, 0] / f).astype(np.int64), np.floor(lo[:, 1] / f).astype(np.int64)
        i1, j1 = np.floor(hi[:, 0] / f).astype(np.int64), np.floor(hi[:, 1] / f).astype(np.int64)
        wi, wj = max(int(i0.min()) - m, 0), max(int(j0.min()) - m, 0)
        h = min(int(i1.max()) + m + 1, grid[0]) - wi
        w = min(int(j1.max()) + m + 1, grid[1]) - wj
        block = np.full((h, w), -1e9)
        for a in _span(i0 - wi, np.clip(i1 - wi, 0, h - 1)):
            for b in _span(j0 - wj, np.clip(j1 - wj, 0, w - 1)):
                np.maximum.at(block, (a, b), hi[:, 2])
        return (wi, wj), grey_dilation(block, footprint=foot, structure=lift, mode="constant", cval=-1e9)


def part_mesh(part) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(part, "vertices") and hasattr(part, "faces"):
        v, f = part.vertices, part.faces
    else:
        v, f = part
    v = np.asarray(v, dtype=np.float64)
    f = np.asarray(f, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(v) == 0 or len(f) == 0:
        raise ParameterError("each part must be (vertices (k, 3), faces (f, 3)) of a non-empty mesh")
    if not np.all(np.isfinite(v)) or f.min() < 0 or f.max() >= len(v):
        raise ParameterError("a part has non-finite vertices or faces that refer to missing vertices")
    return v, f


def _names(parts: Sequence, names: Sequence[str] | None) -> list[str]:
    if names is not None:
        names = [str(n) for n in names]
        if len(names) != len(parts):
            raise ParameterError(f"got {len(names)} names for {len(parts)} parts; give one name per part")
        return names
    return [str(getattr(p, "name", f"part_{i:03d}")) for i, p in enumerate(parts)]


def pack(parts: Sequence, volume: Sequence[float] = HP5200, spacing: float = 3.0, *, cell: float = 2.0,
         rotations: int = 8, names: Sequence[str] | None = None, progress: Progress | None = None) -> Packing:
    """Pack closed parts into as few build volumes as this greedy drop-from-above finds.

    parts : (vertices (k, 3) mm, faces (f, 3)) pairs of closed, outward-oriented meshes, or
        objects with ``vertices`` and ``faces`` (and ``name``) such as ``core.geometry.part.Part``.
        Open or inconsistently oriented meshes are packed as surfaces (more loosely).
    volume : build volume x y z, mm (default HP 5200: 380 x 284 x 380).
    spacing : smallest distance between two parts, mm.
    cell : column size of the coarse height maps, mm (the fine ones are cell / 4); smaller is
        tighter on steep walls and slower (about 1 / cell^4).
    rotations : turns about z tried per side (8: every 45 degrees).
    names : a label per part (default: their ``name``, else part_000, ...), used in messages.
    progress : called as progress(fraction done, message) after each part is placed.

    Returns a ``Packing``. Raises ParameterError for bad parameters and for a part that fits
    the volume in none of the orientations tried (named, with its extents).
    """
    t0 = time.perf_counter()
    volume = tuple(float(v) for v in volume)
    if len(volume) != 3 or not all(v > 0 for v in volume):
        raise ParameterError(f"build volume must be three sizes > 0 mm, got {volume}")
    if not spacing >= 0:
        raise ParameterError(f"spacing must be >= 0 mm, got {spacing}")
    if not cell > 0 or cell > min(volume[:2]):
        raise ParameterError(f"cell must be > 0 mm and smaller than the build's footprint, got {cell}")
    if not isinstance(rotations, (int, np.integer)) or rotations < 1:
        raise ParameterError(f"rotations must be an integer >= 1, got {rotations}")
    label = _names(parts, names)
    packer = _Packer(volume, spacing, cell, int(rotations))

    items, allowed = [], {}
    for i, p in enumerate(parts):
        v, f = part_mesh(p)
        vol = mesh_volume(v, f)
        if vol < 0:  # inward-oriented: the same solid, faces turned
            f, vol = f[:, ::-1], -vol
        poses, extents = _poses(v)
        part = _Part(i, label[i], v, f, vol, poses, extents, closed_and_oriented(f))
        # flat (smallest width up, either side) if that fits, else any pose that fits
        for pose_set in ((0, 1), (0, 1, 2, 3, 4, 5)):
            if packer.fitting(part, pose_set):
                allowed[i] = pose_set
                break
        else:
            x, y, z = volume
            a, b, c = extents
            raise ParameterError(
                f"part {i} ({label[i]}) does not fit the build volume {x:g} x {y:g} x {z:g} mm in any of "
                f"the {6 * len(packer.angles)} orientations tried: laid flat it measures "
                f"{a:.1f} x {b:.1f} x {c:.1f} mm; "
                "cut it into smaller parts or use a larger build volume")
        items.append(part)

    order = sorted(items, key=lambda p: -p.volume)  # largest first
    states: list[_BuildState] = []
    build_of = np.full(len(items), -1, dtype=np.int64)
    for done, part in enumerate(order):
        tri, normals = surface_elements(part.vertices, part.faces, cell / 2.0)
        if not part.closed:  # no inside and outside: any triangle may be lowest or highest
            normals = np.zeros_like(normals)
        corners = tuple(np.ascontiguousarray(tri[:, k]) for k in range(3))
        shapes = [s for pose, angles in packer.fitting(part, allowed[part.index])
                  for s in _shapes(part.vertices, corners, normals, part.poses, pose, angles, cell)]
        chosen = None
        for b, state in enumerate(states + [_BuildState(packer.grid)]):
            best = None
            for s in shapes:
                spot = packer.best_spot(state, s)
                if spot is not None and (best is None or spot[0] < best[0]):
                    best = (*spot, s)
            if best is not None:
                chosen = (b, state, best)
                break
        if chosen is None:  # an empty build takes every part whose extents fit the volume
            raise TesseraError(f"internal error: part {part.name} found no place in an empty build")
        b, state, (_, i, j, _, s) = chosen
        if b == len(states):
            states.append(state)
        packer.place(state, part, corners, normals, s, i, j)
        build_of[part.index] = b
        if progress:
            progress((done + 1) / len(order), f"placed {part.name} in build {b + 1}")

    builds = [Build(st.placements, volume, st.parts_volume, st.height) for st in states]
    return Packing(builds, build_of, volume, float(spacing), time.perf_counter() - t0, label)
