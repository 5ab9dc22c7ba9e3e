"""A uniform growth mesh: an isotropic remesh of the input for the field growth, and the
barycentric matrix that carries per-vertex values from it back to the input's own mesh.

The growth's explicit time step follows the stiffest vertices (the smallest triangles) and its
step count the edges a front crosses, so on a scan whose edges run from a tenth to three times
their mean the count explodes. On an isotropic remesh (Botsch-Kobbelt, ``gpytoolbox``'s
``remesh_botsch``, vertices projected back onto the input) with an edge length chosen from the
cell count, both are bounded by the model's size and the cell count, not by its worst triangle.

gpytoolbox is optional (``pip install gpytoolbox``); without it, or where the remesh does not keep
the surface (its area, its pieces), the growth runs on the input mesh as before and the reason
is reported. Lengths in mm, areas in mm^2.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..geometry.distance import closest_points
from . import operators as ops
from .refine import refine_long_edges

#: Growth-mesh vertices per cell, about: a cell then spans about sqrt(K) edges, some three band
#: widths (the band is about four edges wide), and the fields cannot tell G from a finer mesh.
VERTICES_PER_CELL = 150
#: Largest growth mesh the edge length is chosen for (vertices), whatever the cell count.
MAX_VERTICES = 250_000
#: An input whose edge lengths vary more than this (std / mean) grows on a uniform mesh in
#: ``auto`` mode: icospheres 0.07, the built-in vase 0.20, the Stanford bunny 0.25, scans and
#: game models 0.4-0.9 (see BENCHMARKS.md).
IRREGULAR_EDGES = 0.35
#: A remesh is kept only if its area is within this fraction of the input's, it has as many
#: connected pieces and no edge longer than LONGEST_EDGE; otherwise the growth runs on the input.
AREA_TOLERANCE = 0.05
#: ... and if no edge is longer than this many target edge lengths (a remesh of a mesh with
#: slivers and tiny pieces can leave folded strips of long thin triangles).
LONGEST_EDGE = 6.0
GROWTH_MESHES = ("auto", "uniform", "input")


@dataclass(frozen=True)
class UniformMesh:
    """The growth mesh G and the way back to the input's mesh R.

    vertices : (g, 3) mm; faces : (h, 3) int64; edge_mm : the remesh's target edge length;
    transfer : (r, g) csr, barycentric weights of each R vertex's closest point on G (rows sum
    to 1); seconds : time to remesh and build the transfer.
    """

    vertices: np.ndarray
    faces: np.ndarray
    edge_mm: float
    transfer: sp.csr_matrix
    seconds: float


def edge_irregularity(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray | None = None) -> float:
    """Coefficient of variation (std / mean) of the mesh's edge lengths (edges: its unique edges,
    computed when not given)."""
    e = ops.edges_unique(np.asarray(faces, dtype=np.int64)) if edges is None else edges
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    return float(length.std() / max(length.mean(), 1e-300))


def boundary_vertices(n: int, faces: np.ndarray) -> np.ndarray:
    """(n,) bool: the vertices on the mesh's boundary (on an edge used by one face)."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    edges, uses = ops.unique_pairs(e, return_counts=True)
    out = np.zeros(n, dtype=bool)
    out[edges[uses == 1].ravel()] = True
    return out


def surface_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Total area, mm^2. vertices : (n, 3) mm; faces : (m, 3) int."""
    return float(ops.face_areas(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)).sum())


def growth_edge_length(vertices: np.ndarray, faces: np.ndarray, cells: int) -> float:
    """The growth mesh's edge length (mm) for ``cells`` cells: sqrt(area / (cells K)) with K =
    VERTICES_PER_CELL, raised to keep G under MAX_VERTICES (an equilateral vertex owns
    sqrt(3)/2 h^2)."""
    area = surface_area(vertices, faces)
    h = np.sqrt(area / (max(int(cells), 1) * VERTICES_PER_CELL))
    return float(max(h, np.sqrt(area / (MAX_VERTICES * np.sqrt(3.0) / 2.0))))


def _pieces(n: int, faces: np.ndarray) -> int:
    from scipy.sparse.csgraph import connected_components

    e = ops.edges_unique(faces)
    graph = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    used = np.zeros(n, dtype=bool)
    used[faces.ravel()] = True
    _, label = connected_components(graph, directed=False)
    return len(np.unique(label[used]))


def remesh(vertices: np.ndarray, faces: np.ndarray, edge_mm: float, iterations: int = 5
           ) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic remesh to edges of about ``edge_mm``, vertices on the input surface.

    vertices : (n, 3) mm; faces : (m, 3) int, manifold (intake's repair makes it so).
    Boundary vertices stay where they are (gpytoolbox keeps them); long boundary edges are split
    first so a coarse rim follows ``edge_mm`` too. Faces of no area and unused vertices are
    dropped. Returns (g, 3) float64 mm and (h, 3) int64. ImportError without gpytoolbox.
    """
    from gpytoolbox import remesh_botsch

    v, f = refine_long_edges(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64),
                             1.5 * edge_mm, boundary_only=True)
    U, G = remesh_botsch(np.array(v, dtype=np.float64, order="C"), np.array(f, dtype=np.int32, order="C"),
                         i=int(iterations), h=float(edge_mm), project=True)
    U = np.asarray(U, dtype=np.float64)
    G = np.asarray(G, dtype=np.int64)
    G = G[ops.face_areas(U, G) > 1e-8 * edge_mm**2]
    used = np.unique(G)
    remap = np.full(len(U), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return np.ascontiguousarray(U[used]), remap[G]


def barycentric_transfer(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray,
                         candidates: int = 8) -> sp.csr_matrix:
    """(p, n) csr: each point's closest point on the mesh (vertices (n, 3) mm, faces (m, 3)),
    as barycentric weights on its triangle's vertices, so ``B @ values`` interpolates per-vertex
    values at the points (p, 3) mm. The closest of the ``candidates`` triangles whose centres
    are nearest each point (the meshes are two samplings of one surface, so it is among them)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    pts = np.asarray(points, dtype=np.float64)
    k = min(candidates, len(f))
    _, near = cKDTree(v[f].mean(axis=1)).query(pts, k=k)
    near = near.reshape(len(pts), k)
    rep = np.repeat(pts, k, axis=0)
    tri = f[near.ravel()]
    dist, w = closest_points(rep, v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]])
    best = np.argmin(dist.reshape(len(pts), k), axis=1)
    pick = np.arange(len(pts)) * k + best
    B = sp.csr_matrix((w[pick].ravel(), (np.repeat(np.arange(len(pts)), 3), tri[pick].ravel())),
                      shape=(len(pts), len(v)))
    B.sum_duplicates()
    return B


def uniform_mesh(vertices: np.ndarray, faces: np.ndarray, cells: int, targets: np.ndarray
                 ) -> tuple[UniformMesh | None, str]:
    """The uniform growth mesh for ``cells`` cells and its transfer to ``targets`` (r, 3) mm
    (the vertices the rest of the pipeline works on), or None and why not (gpytoolbox missing,
    the remesh changed the area or the pieces)."""
    t0 = time.perf_counter()
    edge = growth_edge_length(vertices, faces, cells)
    try:
        gv, gf = remesh(vertices, faces, edge)
    except ImportError:
        return None, "gpytoolbox is not installed (pip install gpytoolbox)"
    except (ValueError, RuntimeError) as exc:
        return None, f"the remesh failed ({exc})"
    area_in, area_out = surface_area(vertices, faces), surface_area(gv, gf) if len(gf) else 0.0
    if abs(area_out - area_in) > AREA_TOLERANCE * area_in:
        return None, f"the remesh changed the area by {100 * (area_out / area_in - 1):+.1f}%"
    e = ops.edges_unique(gf)
    longest = float(np.linalg.norm(gv[e[:, 0]] - gv[e[:, 1]], axis=1).max()) / edge
    if longest > LONGEST_EDGE:
        return None, f"the remesh left edges {longest:.0f} times the target length (folds)"
    pieces_in, pieces_out = _pieces(len(vertices), np.asarray(faces)), _pieces(len(gv), gf)
    if pieces_in != pieces_out:
        return None, f"the remesh has {pieces_out} pieces where the input has {pieces_in}"
    transfer = barycentric_transfer(gv, gf, targets)
    return UniformMesh(gv, gf, edge, transfer, time.perf_counter() - t0), ""
