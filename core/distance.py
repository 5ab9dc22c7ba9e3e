"""Distances (mm) from points to triangle sets: the exact point-to-triangle measure and the
nearest-triangle query built on it, on numpy (the reference) or on an OpenCL device.

``TriangleDistance`` finds each point's candidate triangles on the host (a KD-tree over the
triangles' centres) and measures them exactly with the engine in use: numpy unless a caller
runs it inside ``measuring_on(backend)`` with the OpenCL backend, whose device then runs
``kernels/nearest_triangle.cl``. Both give the same distances (to rounding).
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import os
from importlib import resources
from typing import Callable, Iterator

import numpy as np

from .errors import BackendError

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


def nearest_of_candidates(points: np.ndarray, triangles: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """(p,) mm: each point's (p, 3) distance to the nearest of its candidate triangles
    (``candidates`` (p, k) indices into ``triangles`` (m, 3, 3), -1 where one does not count;
    inf where none counts). The numpy reference of the OpenCL kernel."""
    rows, cols = np.nonzero(candidates >= 0)                             # rows ascending
    out = np.full(len(points), np.inf)
    if len(rows) == 0:
        return out
    t = triangles[candidates[rows, cols]]                                # (kept, 3, 3)
    d = triangle_distance(points[rows], t[:, 0], t[:, 1], t[:, 2])
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    out[rows[starts]] = np.fmin.reduceat(d, starts)
    return out


class OpenCLNearest:
    """``nearest_of_candidates`` on the OpenCL device of a context (double precision)."""

    def __init__(self, cl, ctx, queue) -> None:
        device = ctx.devices[0]
        if "cl_khr_fp64" not in device.extensions:
            raise BackendError(f"{device.name.strip()} has no double precision (cl_khr_fp64)")
        self._cl, self.ctx, self.queue = cl, ctx, queue
        src = resources.files("core").joinpath("kernels/nearest_triangle.cl").read_text()
        try:
            self._kernel = cl.Kernel(cl.Program(ctx, src).build(), "nearest_triangle")
        except Exception as exc:  # noqa: BLE001
            raise BackendError(f"OpenCL distance kernel build failed on {device.name.strip()}: {exc}") from exc
        per_unit = 4 if device.type & cl.device_type.CPU else 32
        self._work_items = 64 * max(int(device.max_compute_units), 1) * per_unit
        self._triangles: tuple[int, object] | None = None   # (id of the host array, its buffer)

    def __call__(self, points: np.ndarray, triangles: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        cl, mf = self._cl, self._cl.mem_flags
        n, k = candidates.shape
        out = np.full(n, np.inf)
        if n == 0 or k == 0:
            return out
        if self._triangles is None or self._triangles[0] is not triangles:
            host = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 9)
            self._triangles = (triangles, cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=host))
        pts = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(points, dtype=np.float64))
        cand = cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(candidates, dtype=np.int32))
        res = cl.Buffer(self.ctx, mf.WRITE_ONLY, out.nbytes)
        self._kernel.set_args(np.int32(n), np.int32(k), pts, cand, self._triangles[1], res)
        items = min(((n + 63) // 64) * 64, self._work_items)
        cl.enqueue_nd_range_kernel(self.queue, self._kernel, (items,), (64,))
        cl.enqueue_copy(self.queue, out, res)
        return out


_ENGINE: contextvars.ContextVar[Callable | None] = contextvars.ContextVar("tessera_distance_engine", default=None)
_OPENCL_ENGINES: dict[int, OpenCLNearest] = {}


@contextlib.contextmanager
def measuring_on(backend) -> Iterator[None]:
    """Within this block, ``TriangleDistance`` measures on ``backend``'s OpenCL device when it
    has one (an ``OpenCLBackend``), else with numpy. ``TESSERA_DISTANCE=numpy`` keeps numpy."""
    engine = None
    ctx = getattr(backend, "ctx", None)
    if ctx is not None and os.environ.get("TESSERA_DISTANCE", "").lower() != "numpy":
        engine = _OPENCL_ENGINES.get(id(ctx))
        if engine is None:
            try:
                engine = OpenCLNearest(backend._cl, ctx, backend.queue)
                _OPENCL_ENGINES[id(ctx)] = engine
            except BackendError as exc:
                log.warning("distances measured with numpy: %s", exc)
    token = _ENGINE.set(engine)
    try:
        yield
    finally:
        _ENGINE.reset(token)


class TriangleDistance:
    """Euclidean distance (mm) from points to a triangle set (m, 3, 3): the ``k`` triangles whose
    centres are nearest a point are measured exactly (enough where the triangles are no larger
    than a few times the distances that matter; where a cut mesh's slivers crowd the nearest
    centres, ask for more). ``normals`` (m, 3): the triangles' unit normals (from their winding)."""

    def __init__(self, triangles: np.ndarray, k: int = 8) -> None:
        from scipy.spatial import cKDTree

        self.tri = np.asarray(triangles, dtype=np.float64)
        centres = self.tri.mean(axis=1)
        self.radius = np.linalg.norm(self.tri - centres[:, None], axis=2).max(axis=1) if len(self.tri) else np.zeros(0)
        n = np.cross(self.tri[:, 1] - self.tri[:, 0], self.tri[:, 2] - self.tri[:, 0]) if len(self.tri) else np.zeros((0, 3))
        self.normals = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        self.tree = cKDTree(centres) if len(self.tri) else None
        self.k = min(k, len(self.tri))

    def __call__(self, points: np.ndarray, directions: np.ndarray | None = None,
                 facing: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """(p,) distance of each point (p, 3) to the nearest triangle; with ``directions`` (p, 3)
        and ``facing`` (cosines (p, k) -> bool), only the triangles whose normal's cosine with the
        point's direction it accepts count (inf where none does)."""
        points = np.asarray(points, dtype=np.float64)
        if self.tree is None or len(points) == 0:
            return np.full(len(points), np.inf)
        centre, idx = self.tree.query(points, k=self.k, workers=-1)
        centre, idx = np.asarray(centre).reshape(len(points), -1), np.asarray(idx).reshape(len(points), -1)
        if facing is not None:
            unit = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-300)
            centre = np.where(facing(np.einsum("pkj,pj->pk", self.normals[idx], unit)), centre, np.inf)
        # a triangle whose bounding sphere lies beyond another triangle's farthest point cannot be nearest
        r = self.radius[idx]
        keep = np.isfinite(centre) & (centre - r <= (centre + r).min(axis=1, keepdims=True))
        candidates = np.where(keep, idx, -1)
        engine = _ENGINE.get()
        return (engine or nearest_of_candidates)(points, self.tri, candidates)
