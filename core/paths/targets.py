"""Where the paths start and end: the base target and the upper targets (mm, vertex sets).

The base is a boundary loop (``auto``: the boundary with the lowest mean z, with the loops
within BASE_LOOPS of the height above it; on a closed mesh the vertices near z-min), the vertices near z-min (``zmin``), or a file. Upper targets come
from a file or are suggested from the base distance: each boundary loop (other than the base)
that holds a local maximum of it, and each interior maximum that is the highest point within a
radius (the heuristic of targets near the maxima).

A targets file is JSON: a list (or ``{"targets": [...]}``) of sources, each one of
``[x, y, z]`` (a point, mm), ``[[x, y, z], ...]`` (a polyline, mm), ``{"points": [...]}``,
``{"vertices": [i, ...]}`` (vertex ids; the edges between them stand for the curve); a dict may add ``"value"`` in (0, 1], the fraction of
the interpolation at which the source is reached (default: its mean base distance over the
largest one).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import ParameterError


@dataclass(frozen=True)
class Source:
    """One source of a target: vertices (k,) int; segments (s, 2, 3) mm, the curve it stands
    for (boundary edges, a polyline, or empty for points); value: given source value or None."""

    name: str
    vertices: np.ndarray
    segments: np.ndarray
    value: float | None = None
    kind: str = "points"   # "loop", "polyline", "points", "zmin"


#: boundary loops whose mean z lies within this fraction of the model's height of the lowest
#: loop's make up the automatic base (a scan's bottom with several holes)
BASE_LOOPS = 0.05


def edge_adjacency(faces: np.ndarray, n: int) -> sp.csr_matrix:
    """(n, n) symmetric 0/1 csr: the mesh's edge graph."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    return A


def boundary_edges(faces: np.ndarray, n: int) -> np.ndarray:
    """(b, 2) the directed boundary edges (as wound in their one face)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    key = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    return e[counts[inv] == 1]


def boundary_loops(vertices: np.ndarray, faces: np.ndarray) -> list[Source]:
    """Each boundary loop as a Source (vertices, segments), sorted by mean z (lowest first)."""
    n = len(vertices)
    be = boundary_edges(faces, n)
    if len(be) == 0:
        return []
    G = sp.coo_matrix((np.ones(len(be)), (be[:, 0], be[:, 1])), shape=(n, n))
    _, lab = connected_components(G, directed=False)
    elab = lab[be[:, 0]]
    loops = []
    for c in np.unique(elab):
        e = be[elab == c]
        verts = np.unique(e)
        loops.append(Source(f"loop {len(loops)}", verts, vertices[e], kind="loop"))
    loops.sort(key=lambda s: float(vertices[s.vertices, 2].mean()))
    return [Source(f"boundary loop {i}", s.vertices, s.segments, kind="loop") for i, s in enumerate(loops)]


def _set_segments(vertices: np.ndarray, faces: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(s, 2, 3) the mesh edges between two vertices of ``ids`` (a loop's edges for a loop), or
    the points themselves (zero-length segments) where no edge joins two of them."""
    mask = np.zeros(len(vertices), dtype=bool)
    mask[ids] = True
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    e = e[mask[e[:, 0]] & mask[e[:, 1]]]
    if len(e) == 0:
        return np.repeat(vertices[ids][:, None], 2, axis=1)
    e = np.unique(e, axis=0)
    lone = np.setdiff1d(ids, e.ravel())
    return np.concatenate([vertices[e], np.repeat(vertices[lone][:, None], 2, axis=1)])


def zmin_band(vertices: np.ndarray, faces: np.ndarray, band: float) -> Source:
    """The vertices within ``band`` mm of the lowest z (at least the lowest vertex), as a Source
    whose segments are the edges among them."""
    z = vertices[:, 2]
    sel = np.flatnonzero(z <= z.min() + band)
    return Source(f"z-min band ({band:g} mm)", sel, _set_segments(vertices, faces, sel), kind="zmin")


def read_sources(path: str | Path, vertices: np.ndarray, faces: np.ndarray, what: str = "--targets") -> list[Source]:
    """Parse a targets (or base) file into Sources snapped to the mesh. Raises ParameterError
    that says what is wrong and what the file should hold."""
    path = Path(path)
    form = ("a JSON list of sources: [x, y, z] points, [[x, y, z], ...] polylines (mm), "
            "{\"points\": [...]} or {\"vertices\": [ids]}")
    if not path.is_file():
        raise ParameterError(f"{what} {path}: no such file; give {form}")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"{what} {path}: not valid JSON ({exc}); give {form}") from None
    if isinstance(data, dict) and "targets" in data:
        data = data["targets"]
    if not isinstance(data, list) or not data:
        raise ParameterError(f"{what} {path}: expected a non-empty list; give {form}")
    n = len(vertices)
    tree = cKDTree(vertices)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    edge = float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    tol = max(3 * edge, 0.02 * diag)
    out = []
    for i, item in enumerate(data):
        where = f"{what} {path}: source {i}"
        value = None
        if isinstance(item, dict):
            value = item.get("value")
            if value is not None and not (isinstance(value, (int, float)) and 0 < value <= 1):
                raise ParameterError(f"{where}: \"value\" must be a number in (0, 1], got {value!r}")
            if "vertices" in item:
                ids = item["vertices"]
                if (not isinstance(ids, list) or not ids
                        or not all(isinstance(k, int) and not isinstance(k, bool) for k in ids)):
                    raise ParameterError(f"{where}: \"vertices\" must be a non-empty list of vertex ids")
                ids = np.asarray(ids, dtype=np.int64)
                if ids.min() < 0 or ids.max() >= n:
                    raise ParameterError(f"{where}: vertex id {int(ids.max() if ids.max() >= n else ids.min())} "
                                         f"is out of range (the mesh has {n} vertices: 0..{n - 1})")
                out.append(Source(f"source {i}", np.unique(ids), _set_segments(vertices, faces, np.unique(ids)),
                                  None if value is None else float(value), "vertices"))
                continue
            if "points" not in item:
                raise ParameterError(f"{where}: a dict needs \"points\" or \"vertices\"; give {form}")
            item = item["points"]
        try:
            pts = np.asarray(item, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(f"{where}: not a point or a list of points; give {form}") from None
        if pts.ndim == 1:
            pts = pts[None]
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.isfinite(pts).all():
            raise ParameterError(f"{where}: points must be [x, y, z] triples of finite numbers (mm); give {form}")
        if len(pts) > 1:  # a polyline: sample it at half an edge
            seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            k = np.maximum(np.ceil(seg_len / (0.5 * edge)).astype(int), 1)
            samples = [pts[j] + np.linspace(0, 1, k[j], endpoint=False)[:, None] * (pts[j + 1] - pts[j])
                       for j in range(len(pts) - 1)] + [pts[-1:]]
            sample = np.concatenate(samples)
        else:
            sample = pts
        dist, idx = tree.query(sample)
        far = int(np.argmax(dist))
        if dist[far] > tol:
            p = sample[far]
            raise ParameterError(f"{where}: the point ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) mm is {dist[far]:.3g} mm "
                                 f"from the surface (allowed {tol:.3g} mm); targets must lie on the mesh (mm, "
                                 f"the mesh's own coordinates)")
        segs = np.stack([pts[:-1], pts[1:]], 1) if len(pts) > 1 else np.repeat(pts[:, None], 2, 1)
        out.append(Source(f"source {i}", np.unique(idx), segs, None if value is None else float(value),
                          "polyline" if len(pts) > 1 else "points"))
    return out


def choose_base(vertices: np.ndarray, faces: np.ndarray, base: str, band: float) -> tuple[Source, list[str]]:
    """The base Source for ``--base`` (auto, zmin or a file) and notes for the report."""
    notes: list[str] = []
    if base == "auto":
        loops = boundary_loops(vertices, faces)
        if loops:
            z = vertices[:, 2]
            reach = BASE_LOOPS * float(np.ptp(z))
            low = [s for s in loops if z[s.vertices].mean() <= z[loops[0].vertices].mean() + reach]
            if len(low) == 1:
                return low[0], notes
            notes.append(f"the base is {len(low)} boundary loops (mean z within {reach:.3g} mm of the lowest)")
            return Source(f"{len(low)} lowest boundary loops", np.unique(np.concatenate([s.vertices for s in low])),
                          np.concatenate([s.segments for s in low]), kind="loop"), notes
        notes.append(f"the mesh is closed (no boundary loop): the base is the vertices within {band:g} mm "
                     f"of z-min; pass --base FILE to choose another")
        return zmin_band(vertices, faces, band), notes
    if base == "zmin":
        return zmin_band(vertices, faces, band), notes
    sources = read_sources(base, vertices, faces, what="--base")
    verts = np.unique(np.concatenate([s.vertices for s in sources]))
    segs = np.concatenate([s.segments for s in sources])
    return Source(f"base from {base}", verts, segs, kind="file"), notes


def ring_max(f: np.ndarray, A: sp.csr_matrix, rings: int) -> np.ndarray:
    """(n,) the largest value of f within ``rings`` edge steps of each vertex."""
    out = f.copy()
    indptr, indices = A.indptr, A.indices
    has = np.diff(indptr) > 0
    for _ in range(rings):
        nb = np.full(len(f), -np.inf)
        vals = out[indices]
        nb[has] = np.maximum.reduceat(vals, indptr[:-1][has])
        out = np.maximum(out, nb)
    return out


def suggest_targets(vertices: np.ndarray, faces: np.ndarray, d_base: np.ndarray, base: Source,
                    radius: float) -> list[Source]:
    """Upper targets near the maxima of the base distance ``d_base`` (n,) mm.

    A boundary loop other than the base is a target when one of its vertices is the highest
    within ``radius`` mm (counted in edge rings: a rim, not a hole in a wall, which has higher
    surface beyond it); an interior vertex is one when it is, and no loop target lies within
    that radius and it lies at least twice that radius from the base (a bump between holes
    next to the base is no target). Sorted by distance, farthest first.
    """
    n = len(vertices)
    A = edge_adjacency(faces, n)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    edge = float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())
    rings = max(1, int(round(radius / edge)))
    far = ring_max(d_base, A, rings)
    local_max = d_base >= far
    out: list[Source] = []
    base_set = set(base.vertices.tolist())
    loop_vertices = np.zeros(n, dtype=bool)
    for loop in boundary_loops(vertices, faces):
        if base_set.intersection(loop.vertices.tolist()):
            continue
        loop_vertices[loop.vertices] = True
        if local_max[loop.vertices].any():
            out.append(Source(loop.name, loop.vertices, loop.segments, kind="loop"))
    cand = np.flatnonzero((d_base >= far) & ~loop_vertices & (d_base >= 2 * radius))
    if out:
        near_loop = ring_max(np.isin(np.arange(n), np.concatenate([s.vertices for s in out])).astype(float), A, rings)
        cand = cand[near_loop[cand] == 0]
    # flat tops: keep one vertex of each group of equal maxima
    keep: list[int] = []
    for c in cand[np.argsort(-d_base[cand])]:
        if all(np.linalg.norm(vertices[c] - vertices[k]) > radius for k in keep):
            keep.append(int(c))
    for k in keep:
        out.append(Source(f"maximum at vertex {k}", np.array([k]), np.repeat(vertices[[k]][:, None], 2, 1), kind="points"))
    out.sort(key=lambda s: -float(d_base[s.vertices].mean()))
    return out
