"""Initial seed placement: random vertices or a voxel grid; every component gets a seed.

A component without a seed would never be reached by any cell, so seeds are first shared out
among connected components (at least one each, the rest in proportion to area).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..errors import ParameterError

PLACEMENTS = ("random", "voxel", "lloyd")


def vertex_components(n_vertices: int, edges: np.ndarray) -> np.ndarray:
    """(n,) int component index of each vertex. edges : (e, 2) int."""
    A = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_vertices, n_vertices))
    return connected_components(A, directed=False)[1]


def seeds_per_component(n_cells: int, component: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """How many seeds each component gets: >= 1 each, the rest by area (largest remainder).

    With fewer cells than components, each component gets one (more cells than asked, said in
    the log; ``tessera decompose`` sets the pieces too small for a cell aside first)."""
    n_comp = int(component.max()) + 1
    if n_cells < n_comp:
        import logging

        logging.getLogger("tessera").warning(
            "--cells %d is fewer than the mesh's %d separate pieces: each piece gets one cell (%d cells)",
            n_cells, n_comp, n_comp)
        n_cells = n_comp
    area = np.bincount(component, weights=mass, minlength=n_comp)
    counts = np.ones(n_comp, dtype=np.int64)
    share = area / area.sum() * (n_cells - n_comp)
    counts += np.floor(share).astype(np.int64)
    rest = n_cells - counts.sum()
    counts[np.argsort(-(share - np.floor(share)), kind="stable")[:rest]] += 1
    verts = np.bincount(component, minlength=n_comp)
    if np.any(counts > verts):
        raise ParameterError(f"--cells {n_cells} is more than a component has vertices; ask for fewer cells")
    return counts


def random_seeds(mass: np.ndarray, component: np.ndarray, n_cells: int, seed: int) -> np.ndarray:
    """Random distinct vertices, drawn with probability proportional to vertex area. (n_cells,) int."""
    rng = np.random.default_rng(seed)
    counts = seeds_per_component(n_cells, component, mass)
    out = []
    for comp, k in enumerate(counts):
        idx = np.flatnonzero(component == comp)
        p = mass[idx] / mass[idx].sum()
        out.append(rng.choice(idx, size=int(k), replace=False, p=p))
    return np.concatenate(out).astype(np.int64)


def _voxel_occupancy(points: np.ndarray, mass: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    keys = np.floor((points - points.min(axis=0)) / h).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    return inverse.ravel(), np.bincount(inverse.ravel(), weights=mass)


def voxel_seeds(vertices: np.ndarray, mass: np.ndarray, component: np.ndarray, n_cells: int) -> np.ndarray:
    """Seeds from a voxel grid of the bounding box: one per chosen occupied voxel.

    In each component the voxel edge is the largest that yields at least four times the
    component's seed count. A grid cuts the surface into voxels of very unequal area (slivers
    at the edges of the shape), so the voxels are then chosen by area-weighted farthest-point sampling: first
    the voxel with the most area, then repeatedly the one that maximises distance to the
    chosen seeds times the square root of its area share. Each voxel's seed is its vertex
    nearest to the area-weighted centroid of its vertices. Deterministic. vertices : (n, 3) mm.
    """
    counts = seeds_per_component(n_cells, component, mass)
    out = []
    for comp, k in enumerate(counts):
        idx = np.flatnonzero(component == comp)
        pts, m = vertices[idx], mass[idx]
        diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) or 1.0
        lo, hi = diag * 1e-4, diag * 2.0
        for _ in range(50):
            mid = np.sqrt(lo * hi)
            if _voxel_occupancy(pts, m, mid)[1].size >= min(4 * k, len(idx)):
                lo = mid
            else:
                hi = mid
        inverse, area = _voxel_occupancy(pts, m, lo)
        centre = np.stack([np.bincount(inverse, weights=m * pts[:, j]) for j in range(3)], axis=1) / area[:, None]
        dist_to_centre = np.linalg.norm(pts - centre[inverse], axis=1)
        order = np.lexsort((dist_to_centre, inverse))
        first = np.unique(inverse[order], return_index=True)[1]
        voxel_seed = order[first]                        # local vertex index per voxel
        weight = np.sqrt(area / area.max())
        chosen = [int(np.argmax(area))]
        d = np.linalg.norm(pts[voxel_seed] - pts[voxel_seed[chosen[0]]], axis=1)
        for _ in range(int(k) - 1):
            score = d * weight
            score[chosen] = -1.0
            nxt = int(np.argmax(score))
            chosen.append(nxt)
            d = np.minimum(d, np.linalg.norm(pts[voxel_seed] - pts[voxel_seed[nxt]], axis=1))
        out.extend(idx[voxel_seed[np.sort(chosen)]])
    return np.asarray(out, dtype=np.int64)


def centroid_seeds(vertices: np.ndarray, mass: np.ndarray, labels: np.ndarray, n_cells: int,
                   previous: np.ndarray, n_candidates: int | None = None) -> np.ndarray:
    """Lloyd update: each cell's vertex nearest to its area-weighted centroid. (n_cells,) int.

    The vertex is taken among the cell's own vertices (and among the first ``n_candidates``
    vertices when given: the input vertices of a refined mesh), so the new seed stays inside
    its cell. A cell that has no candidate vertex keeps its previous seed.
    """
    out = np.asarray(previous, dtype=np.int64).copy()
    valid = labels >= 0
    lab = labels[valid]
    area = np.bincount(lab, weights=mass[valid], minlength=n_cells)
    centre = np.stack([np.bincount(lab, weights=mass[valid] * vertices[valid, k], minlength=n_cells)
                       for k in range(3)], axis=1) / np.maximum(area, 1e-300)[:, None]
    vid = np.flatnonzero(valid)
    if n_candidates is not None:
        vid = vid[vid < n_candidates]
        lab = labels[vid]
    d = np.linalg.norm(vertices[vid] - centre[lab], axis=1)
    order = np.lexsort((d, lab))
    first = np.unique(lab[order], return_index=True)
    out[first[0]] = vid[order[first[1]]]
    return out
