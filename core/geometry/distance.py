"""Distances (mm) from points to triangle sets: the exact point-to-triangle measure and the
nearest-triangle query built on it, on numpy (the reference) or on an OpenCL device.

``TriangleDistance`` finds each point's candidate triangles on the host (a KD-tree over the
triangles' centres, and whatever the caller knows lies near) and measures them exactly with the
engine in use: numpy unless a caller runs it inside ``measuring_on(backend)`` (a decomposition
does), where an OpenCL device runs ``kernels/nearest_triangle.cl``. Both give the same
distances (to rounding).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import logging
import os
from importlib import resources
from typing import Callable, Iterator

import numpy as np

from ..errors import BackendError

log = logging.getLogger("tessera")


def triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance (mm) from each point p to the triangle (a, b, c): all (..., 3), broadcast
    together; returns (...).

    The nearest point is found by the Voronoi region of the triangle that p projects into
    (a vertex, an edge, or the face), from dot products alone: with ab = b - a, ac = c - a,
    d1..d6 the products of ab and ac with p - a, p - b, p - c, the regions are sign tests and
    the nearest point is a + v ab + w ac."""
    def dot(u, w):
        return np.einsum("...i,...i->...", u, w)

    ab, ac = b - a, c - a
    d1, d2 = dot(ab, p - a), dot(ac, p - a)
    d3, d4 = dot(ab, p - b), dot(ac, p - b)
    d5, d6 = dot(ab, p - c), dot(ac, p - c)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc
        v_face, w_face = vb / total, vc / total
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [(d1 <= 0) & (d2 <= 0),                        # vertex a
               (d3 >= 0) & (d4 <= d3),                       # vertex b
               (d6 >= 0) & (d5 <= d6),                       # vertex c
               (vc <= 0) & (d1 >= 0) & (d3 <= 0),            # edge ab
               (vb <= 0) & (d2 >= 0) & (d6 <= 0),            # edge ac
               (va <= 0) & (d4 >= d3) & (d5 >= d6)]          # edge bc
    v = np.select(regions, [0.0, 1.0, 0.0, t_ab, 0.0, 1 - t_bc], v_face)
    w = np.select(regions, [0.0, 0.0, 1.0, 0.0, t_ac, t_bc], w_face)
    nearest = a + v[..., None] * ab + w[..., None] * ac
    return np.linalg.norm(p - nearest, axis=-1)


def closest_points(points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each triangle (a, b, c) to each point, as barycentric weights.

    points, a, b, c : (k, 3) mm. Returns squared distances (k,) mm^2 and weights (k, 3), >= 0
    and summing to 1 (the regions of a triangle's plane: inside, an edge, a corner).
    """
    ab, ac, ap = b - a, c - a, points - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = points - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = points - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    tiny = 1e-300
    w = np.empty((len(points), 3))
    denom = np.maximum(va + vb + vc, tiny)
    w[:, 1], w[:, 2] = vb / denom, vc / denom                       # inside the face
    w[:, 0] = 1.0 - w[:, 1] - w[:, 2]

    def put(mask: np.ndarray, wa, wb, wc) -> None:
        w[mask, 0], w[mask, 1], w[mask, 2] = wa[mask], wb[mask], wc[mask]

    zero, one = np.zeros(len(points)), np.ones(len(points))
    t_bc = (d4 - d3) / np.maximum((d4 - d3) + (d5 - d6), tiny)
    # the regions in reverse order of precedence (a later one wins): corner a, corner b, edge ab,
    # corner c, edge ac, edge bc, inside
    put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1 - t_bc, t_bc)      # edge bc
    t_ac = d2 / np.maximum(d2 - d6, tiny)
    put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t_ac, zero, t_ac)                # edge ac
    put((d6 >= 0) & (d5 <= d6), zero, zero, one)                                # corner c
    t_ab = d1 / np.maximum(d1 - d3, tiny)
    put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t_ab, t_ab, zero)                # edge ab
    put((d3 >= 0) & (d4 <= d3), zero, one, zero)                                # corner b
    put((d1 <= 0) & (d2 <= 0), one, zero, zero)                                 # corner a
    np.clip(w, 0.0, 1.0, out=w)
    w /= w.sum(axis=1, keepdims=True)
    q = w[:, :1] * a + w[:, 1:2] * b + w[:, 2:] * c
    return np.einsum("ij,ij->i", points - q, points - q), w


def nearest_of_candidates(points: np.ndarray, triangles: np.ndarray, candidates: np.ndarray,
                          rows: np.ndarray | None = None) -> np.ndarray:
    """(p,) mm: each point's (p, 3) distance to the nearest of its candidate triangles
    (``candidates`` (r, k) indices into ``triangles`` (m, 3, 3), -1 where one does not count; the
    row of point i is ``rows[i]``, i itself by default; inf where none counts). The numpy
    reference of the OpenCL kernel."""
    table = candidates if rows is None else candidates[rows]
    point, cols = np.nonzero(table >= 0)                                 # points ascending
    out = np.full(len(points), np.inf)
    if len(point) == 0:
        return out
    t = triangles[table[point, cols]]                                    # (kept, 3, 3)
    d = triangle_distance(points[point], t[:, 0], t[:, 1], t[:, 2])
    starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
    out[point[starts]] = np.fmin.reduceat(d, starts)
    return out


class OpenCLNearest:
    """``nearest_of_candidates`` on the OpenCL device of a context (double precision)."""

    def __init__(self, cl, ctx, queue) -> None:
        device = ctx.devices[0]
        if "cl_khr_fp64" not in device.extensions:
            raise BackendError(f"{device.name.strip()} has no double precision (cl_khr_fp64)")
        self._cl, self.ctx, self.queue = cl, ctx, queue
        src = resources.files("core.geometry").joinpath("kernels/nearest_triangle.cl").read_text()
        try:
            self._kernel = cl.Kernel(cl.Program(ctx, src).build(), "nearest_triangle")
        except Exception as exc:  # noqa: BLE001
            raise BackendError(f"OpenCL distance kernel build failed on {device.name.strip()}: {exc}") from exc
        per_unit = 4 if device.type & cl.device_type.CPU else 32
        self._work_items = 64 * max(int(device.max_compute_units), 1) * per_unit
        self._cache: dict[int, tuple[np.ndarray, object]] = {}   # id -> (host array, its buffer), newest last

    def _buffer(self, array: np.ndarray, dtype, shape) -> object:
        """The device copy of a host array, reused while the caller passes the same array (the
        same triangles or candidates round after round); the last CACHED arrays are kept."""
        hit = self._cache.pop(id(array), None)
        if hit is None or hit[0] is not array:
            host = np.ascontiguousarray(array, dtype=dtype).reshape(shape)
            hit = (array, self._cl.Buffer(self.ctx, self._cl.mem_flags.READ_ONLY | self._cl.mem_flags.COPY_HOST_PTR,
                                          hostbuf=host))
        self._cache[id(array)] = hit
        while len(self._cache) > CACHED:
            self._cache.pop(next(iter(self._cache)))
        return hit[1]

    def __call__(self, points: np.ndarray, triangles: np.ndarray, candidates: np.ndarray,
                 rows: np.ndarray | None = None) -> np.ndarray:
        cl, mf = self._cl, self._cl.mem_flags
        n, k = len(points), candidates.shape[1]
        out = np.full(n, np.inf)
        if n == 0 or k == 0:
            return out
        tri = self._buffer(triangles, np.float64, (-1, 9))
        cand = self._buffer(candidates, np.int32, candidates.shape)
        row = np.arange(n, dtype=np.int32) if rows is None else np.ascontiguousarray(rows, dtype=np.int32)
        pts = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(points, dtype=np.float64))
        row_buf = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=row)
        res = cl.Buffer(self.ctx, mf.WRITE_ONLY, out.nbytes)
        self._kernel.set_args(np.int32(n), np.int32(k), pts, cand, row_buf, tri, res)
        items = min(((n + 63) // 64) * 64, self._work_items)
        cl.enqueue_nd_range_kernel(self.queue, self._kernel, (items,), (64,))
        cl.enqueue_copy(self.queue, out, res)
        return out


CACHED = 6  # device copies of host arrays kept by OpenCLNearest

_ENGINE: contextvars.ContextVar[Callable | None] = contextvars.ContextVar("tessera_distance_engine", default=None)
_OPENCL_ENGINES: dict[int | None, OpenCLNearest | None] = {}


@contextlib.contextmanager
def measuring_on(backend) -> Iterator[None]:
    """Within this block, ``TriangleDistance`` measures on an OpenCL device: ``backend``'s when it
    is the OpenCL backend, else the one ``auto`` would pick (the growth backend and the distance
    engine are separate choices: the numpy growth reference still measures quickly); numpy where
    no device works or ``TESSERA_DISTANCE=numpy`` asks for it."""
    token = _ENGINE.set(None if os.environ.get("TESSERA_DISTANCE", "").lower() == "numpy" else _opencl_engine(backend))
    try:
        yield
    finally:
        _ENGINE.reset(token)


def _opencl_engine(backend) -> OpenCLNearest | None:
    """The OpenCL engine on ``backend``'s context, or on a context of its own; None (numpy) if no
    device works, said once in the log."""
    ctx = getattr(backend, "ctx", None)
    key = id(ctx) if ctx is not None else None
    if key in _OPENCL_ENGINES:
        return _OPENCL_ENGINES[key]
    engine = None
    try:
        if ctx is not None:
            engine = OpenCLNearest(backend._cl, ctx, backend.queue)
        else:
            from ..opencl import import_cl, pick_device

            cl = import_cl()
            own = cl.Context([pick_device(cl)])
            engine = OpenCLNearest(cl, own, cl.CommandQueue(own))
    except BackendError as exc:
        log.warning("distances measured with numpy: %s", exc)
    _OPENCL_ENGINES[key] = engine
    return engine


class TriangleDistance:
    """Euclidean distance (mm) from points to a triangle set (m, 3, 3): the ``k`` triangles whose
    centres are nearest a point are measured exactly (enough where the triangles are no larger
    than a few times the distances that matter; where a cut mesh's slivers crowd the nearest
    centres, ask for more). ``normals`` (m, 3): the triangles' unit normals (from their winding)."""

    def __init__(self, triangles: np.ndarray, k: int = 8) -> None:
        from scipy.spatial import cKDTree

        self._place(triangles)
        self.tree = cKDTree(self.centres) if len(self.tri) else None
        self.k = min(k, len(self.tri))

    def _place(self, triangles: np.ndarray) -> None:
        self.tri = np.asarray(triangles, dtype=np.float64)
        self.centres = self.tri.mean(axis=1)

    @functools.cached_property
    def radius(self) -> np.ndarray:
        """(m,) mm: each triangle's bounding sphere about its centre (numpy's pruning bound)."""
        return np.linalg.norm(self.tri - self.centres[:, None], axis=2).max(axis=1) if len(self.tri) else np.zeros(0)

    @functools.cached_property
    def normals(self) -> np.ndarray:
        """(m, 3) unit normals from the triangles' winding."""
        n = np.cross(self.tri[:, 1] - self.tri[:, 0], self.tri[:, 2] - self.tri[:, 0]) if len(self.tri) else np.zeros((0, 3))
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    def moved(self, triangles: np.ndarray) -> "TriangleDistance":
        """The same triangles (m, 3, 3) moved a little: measured where they are, candidates still
        found among their first centres (a sheet offset again between rounds)."""
        out = TriangleDistance.__new__(TriangleDistance)
        out.tree, out.k = self.tree, self.k
        out._place(triangles)
        return out

    def __call__(self, points: np.ndarray, directions: np.ndarray | None = None,
                 facing: Callable[[np.ndarray], np.ndarray] | None = None,
                 extra: np.ndarray | None = None) -> np.ndarray:
        """(p,) distance of each point (p, 3) to the nearest triangle; with ``directions`` (p, 3)
        and ``facing`` (cosines (p, k) -> bool), only the triangles whose normal's cosine with the
        point's direction it accepts count (inf where none does). ``extra`` (p, j): more candidate
        rows per point (-1: none), measured too: the triangles a caller knows lie near (a large
        triangle's centre can be farther than k others' while the triangle itself is nearest)."""
        points = np.asarray(points, dtype=np.float64)
        if self.tree is None or len(points) == 0:
            return np.full(len(points), np.inf)
        candidates = self.candidates(points, directions, facing)
        return self.among(points, candidates if extra is None else np.concatenate([candidates, extra], axis=1))

    def candidates(self, points: np.ndarray, directions: np.ndarray | None = None,
                   facing: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """(p, k) the triangles whose centres lie nearest each point (p, 3), -1 where ``facing``
        (as in ``__call__``) refuses one: rows for ``among`` while the points move little."""
        points = np.asarray(points, dtype=np.float64)
        if self.tree is None or len(points) == 0:
            return np.full((len(points), 0), -1, dtype=np.int64)
        centre, idx = self._query(points)
        if facing is None:
            return idx
        unit = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-300)
        return np.where(facing(np.einsum("pkj,pj->pk", self.normals[idx], unit)), idx, -1)

    def _query(self, points: np.ndarray, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        centre, idx = self.tree.query(points, k=min(k or self.k, len(self.tri)), workers=-1)
        return np.asarray(centre).reshape(len(points), -1), np.asarray(idx).reshape(len(points), -1)

    def nearest_rows(self, points: np.ndarray, k: int | None = None) -> np.ndarray:
        """(p, k) the ``k`` (default: this set's k) triangles whose centres lie nearest each point
        (p, 3): candidates for ``among`` while the points move little."""
        points = np.asarray(points, dtype=np.float64)
        if self.tree is None or len(points) == 0:
            return np.full((len(points), 0), -1, dtype=np.int64)
        return self._query(points, k)[1]

    def among(self, points: np.ndarray, candidates: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(p,) distance of each point (p, 3) to the nearest of its candidates: row ``rows[i]`` (by
        default i) of ``candidates`` (r, k), rows of this triangle set (-1: none; inf where none
        is given). Passing the same ``candidates`` array again reuses its device copy."""
        points = np.asarray(points, dtype=np.float64)
        engine = _ENGINE.get()
        if engine is not None:
            return engine(points, self.tri, candidates, rows)
        # numpy measures only what may be nearer than the nearest found so far: candidates in the
        # order of a lower bound on their distance (the point's distance to the triangle's
        # bounding sphere, or to its plane), a column at a time, each row until the bound passes
        # its nearest
        table = candidates if rows is None else candidates[rows]
        valid = table >= 0
        pick = np.where(valid, table, 0)
        offset = points[:, None] - self.centres[pick]                                  # (p, k, 3)
        bound = np.maximum(np.linalg.norm(offset, axis=2) - self.radius[pick],
                           np.abs(np.einsum("pkj,pkj->pk", offset, self.normals[pick])))
        bound = np.where(valid, bound, np.inf)
        order = np.argsort(bound, axis=1)
        bound, pick = np.take_along_axis(bound, order, axis=1), np.take_along_axis(pick, order, axis=1)
        best = np.full(len(points), np.inf)
        for j in range(table.shape[1]):
            live = np.flatnonzero(bound[:, j] < best)
            if len(live) == 0:
                break
            t = self.tri[pick[live, j]]
            best[live] = np.fmin(best[live], triangle_distance(points[live], t[:, 0], t[:, 1], t[:, 2]))
        return best
