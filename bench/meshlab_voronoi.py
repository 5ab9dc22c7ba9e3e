"""MeshLab (pymeshlab) Voronoi baselines, run in a subprocess by ``bench.bench_growth``.

pymeshlab can crash the interpreter and must never share a process with FreeCAD, so the
benchmark runs this module as ``python -m bench.meshlab_voronoi INPUT.npz`` and reads one JSON
object from stdout. Nothing from ``core`` is imported here.

INPUT.npz holds ``vertices (n, 3)``, ``faces (m, 3)``, ``seeds (c,)`` (vertex indices) and
``lloyd_iters``, ``random_seed`` (scalars).

Two filters are timed (the filter call only: no process start-up, no mesh transfer):

* ``generate_sampling_voronoi`` (MeshLab's "Voronoi Sampling"): places ``c`` seeds of its own
  (Poisson-disk sampling), runs ``lloyd_iters`` relaxation iterations and builds the Voronoi
  diagram layers. It has no parameter for given seeds, so its seeds are not ours. The relaxed
  seeds are the first ``c`` vertices of the "voro" layer it adds (they lie on mesh vertices;
  the remaining vertices of that layer are the diagram's corners).
* ``compute_color_by_point_cloud_voronoi_projection`` (MeshLab's "Voronoi Vertex Coloring"):
  the geodesic Voronoi of a given point set, here our seeds. It writes each vertex's distance
  to its nearest seed into the vertex quality.

Through pymeshlab neither filter hands back the per-vertex region (only quality and colour),
so regions are recovered from the distance field MeshLab wrote (see ``source_labels``). That
labelling is post-processing and not part of the timed section. For the relaxed seeds the
distance field comes from running "Voronoi Vertex Coloring" with those seeds on the same mesh.
Reading the relaxed seeds as the first (k + 4) / 3 of the k "voro" vertices assumes a closed
genus-0 surface (a diagram of c cells then has 2c - 4 corners), which holds for the icospheres.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree


def _edge_lengths(V: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """(n, n) csr of edge lengths, both directions, rows sorted."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    w = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    n = len(V)
    a = sp.csr_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))
    a.sort_indices()
    return a


def source_labels(lengths: sp.csr_matrix, dist: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(n,) index into ``seeds`` of each vertex's region, recovered from a seed-distance field.

    Each vertex's predecessor is the neighbour u with a smaller distance that minimises
    dist[u] + |uv| (the neighbour its distance is best explained through, as in Dijkstra);
    following predecessors, which strictly lowers the distance, ends at a seed. Walking to the
    lowest neighbour instead jumps across borders next to close seeds. -1: no seed reached.
    """
    n = len(dist)
    indptr, indices = lengths.indptr, lengths.indices
    rows = np.repeat(np.arange(n), np.diff(indptr))
    cand = dist[indices] + lengths.data
    cand[dist[indices] >= dist[rows]] = np.inf
    order = np.lexsort((cand, rows))  # per row, best candidate first
    first = np.ones(len(order), dtype=bool)
    first[1:] = rows[order][1:] != rows[order][:-1]
    best = order[first]
    parent = np.arange(n)
    ok = np.isfinite(cand[best])
    parent[rows[best][ok]] = indices[best][ok]
    parent[seeds] = seeds
    for _ in range(64):  # pointer jumping: log2(path length) rounds
        nxt = parent[parent]
        if np.array_equal(nxt, parent):
            break
        parent = nxt
    seed_index = np.full(n, -1)
    seed_index[seeds] = np.arange(len(seeds))
    return seed_index[parent]


def _vertex_coloring(ms, V: np.ndarray, seeds: np.ndarray):
    """Run "Voronoi Vertex Coloring" from ``seeds`` on layer 0; returns (seconds, quality)."""
    import pymeshlab

    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(V[seeds])), "seed_points")
    seed_layer = ms.current_mesh_id()
    ms.set_current_mesh(0)
    t0 = time.perf_counter()
    ms.compute_color_by_point_cloud_voronoi_projection(coloredmesh=0, vertexmesh=seed_layer, backward=False)
    seconds = time.perf_counter() - t0
    q = np.array(ms.mesh(0).vertex_scalar_array(), dtype=np.float64)
    return seconds, q


def run(path: str) -> dict:
    import pymeshlab

    data = np.load(path)
    V = np.ascontiguousarray(data["vertices"], dtype=np.float64)
    F = np.ascontiguousarray(data["faces"], dtype=np.int32)
    seeds = np.asarray(data["seeds"], dtype=np.int64)
    iters = int(data["lloyd_iters"])
    rseed = int(data["random_seed"])
    n, c = len(V), len(seeds)
    lengths = _edge_lengths(V, F.astype(np.int64))
    out: dict = {"pymeshlab": getattr(pymeshlab, "__version__", "?"), "n_vertices": n, "n_seeds": c}

    # 1. Voronoi Sampling with Lloyd relaxation (its own seeds).
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F), "mesh")
    t0 = time.perf_counter()
    ms.generate_sampling_voronoi(iternum=iters, samplenum=c, randomseed=rseed, colorstrategy="None",
                                 distancetype="Euclidean", relaxtype="Squared Distance", preprocessflag=False)
    relax_seconds = time.perf_counter() - t0
    if ms.mesh(0).vertex_number() != n:
        raise RuntimeError("generate_sampling_voronoi changed the input mesh's vertices")
    voro = None
    for i in range(1, ms.mesh_number()):
        label = ms.mesh(i).label() if hasattr(ms.mesh(i), "label") else ""
        if label == "voro":
            voro = ms.mesh(i)
    if voro is None:
        raise RuntimeError("generate_sampling_voronoi added no 'voro' layer")
    P = voro.vertex_matrix()
    n_relaxed = (len(P) + 4) // 3  # the layer holds the c seeds then the 2c-4 diagram corners
    dist, idx = cKDTree(V).query(P[:n_relaxed])
    relaxed = idx.astype(np.int64)
    ms2 = pymeshlab.MeshSet()
    ms2.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F), "mesh")
    _, q = _vertex_coloring(ms2, V, relaxed)
    out["relax"] = {
        "filter": "generate_sampling_voronoi",
        "params": {"iternum": iters, "samplenum": c, "randomseed": rseed, "relaxtype": "Squared Distance",
                   "distancetype": "Euclidean"},
        "seconds": relax_seconds,
        "n_seeds": int(len(np.unique(relaxed))),
        "seed_offset_max": float(dist.max()),
        "seeds": relaxed.tolist(),
        "labels": source_labels(lengths, q, relaxed).tolist(),
    }

    # 2. Voronoi Vertex Coloring from our seeds (geodesic Voronoi, no relaxation).
    ms3 = pymeshlab.MeshSet()
    ms3.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F), "mesh")
    seconds, q = _vertex_coloring(ms3, V, seeds)
    out["seeded"] = {
        "filter": "compute_color_by_point_cloud_voronoi_projection",
        "seconds": seconds,
        "seed_distance_max": float(q[seeds].max()),
        "labels": source_labels(lengths, q, seeds).tolist(),
    }
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m bench.meshlab_voronoi INPUT.npz", file=sys.stderr)
        return 2
    json.dump(run(argv[0]), sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
