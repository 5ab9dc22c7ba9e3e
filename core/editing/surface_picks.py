"""Points picked on the surface become vertices and paths: what seed lines and rings are made of."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..errors import ParameterError


def nearest_vertices(tree, points, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Nearest vertex (k,) int of each point (k, 3) mm in a cKDTree of the vertices, and the distance
    (k,) mm; ParameterError naming ``what`` if the points are not a non-empty list of finite xyz."""
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a non-empty list of [x, y, z] points in mm") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.isfinite(pts).all():
        raise ParameterError(f"{what} must be a non-empty list of [x, y, z] points in mm")
    dist, idx = tree.query(pts)
    return idx.astype(np.int64), dist


def surface_path(graph: sp.csr_matrix, vertices: np.ndarray, path_vertices: np.ndarray, closed: bool,
                 tolerance: float) -> np.ndarray:
    """Consecutive ``path_vertices`` joined by shortest paths in ``graph`` (edge lengths, mm) over
    ``vertices`` (n, 3) mm, each search bounded near the straight distance (plus ``tolerance``
    mm); a closed path returns to its start. (k,) int, no vertex twice."""
    seq = list(path_vertices) + ([path_vertices[0]] if closed and len(path_vertices) > 2 else [])
    out = [int(seq[0])]
    for a, b in zip(seq[:-1], seq[1:]):
        if a == b:
            continue
        limit = 4.0 * float(np.linalg.norm(vertices[a] - vertices[b])) + 1e-9
        dist, pred = dijkstra(graph, directed=False, indices=int(a), limit=limit * 2 + tolerance,
                              return_predecessors=True)
        if not np.isfinite(dist[b]):
            raise ParameterError(f"points near vertices {a} and {b} are not connected along the surface")
        step, back = int(b), []
        while step != a:
            back.append(step)
            step = int(pred[step])
        out.extend(reversed(back))
    _, first = np.unique(out, return_index=True)
    return np.asarray(out, dtype=np.int64)[np.sort(first)]
