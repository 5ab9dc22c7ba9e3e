"""Cleaning a triangle soup and checking its topology (the middle steps of ``core.mesh.intake``).

Vertex merge by position, degenerate and duplicate faces, and the edge structure (``Topology``)
that the manifold, orientation and winding checks of intake run on. All tolerances in mm.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from core.errors import MeshError

_MESHLAB = "MeshLab: Filters > Cleaning and Repairing > "


def merge_vertices(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident vertices, keeping the lowest input index of each group.

    vertices : (n, 3) float64, mm
    tol : mm; vertices this close are merged (exact duplicates always are)
    returns keep (k,) int64, increasing input indices kept; remap (n,) int64, input index to
    position in ``keep``
    """
    n = len(vertices)
    v = vertices + 0.0  # turns -0.0 into 0.0 so that the comparison is exact
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))  # stable: equal rows keep index order
    sorted_v = v[order]
    starts = np.ones(n, dtype=bool)
    starts[1:] = np.any(sorted_v[1:] != sorted_v[:-1], axis=1)
    group = np.empty(n, dtype=np.int64)
    group[order] = np.cumsum(starts) - 1
    representative = order[starts]  # lowest input index of each exact group

    if tol > 0 and len(representative) > 1:
        pairs = cKDTree(v[representative]).query_pairs(r=tol, output_type="ndarray")
        if len(pairs):
            g = len(representative)
            graph = sparse.coo_matrix(
                (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(g, g))
            _, label = csgraph.connected_components(graph, directed=False)
            lowest = np.full(label.max() + 1, n, dtype=np.int64)
            np.minimum.at(lowest, label, representative)
            representative = lowest[label]
            representative_of = representative[group]
            keep = np.unique(representative_of)
            return keep, np.searchsorted(keep, representative_of)

    representative_of = representative[group]
    keep = np.sort(representative)
    return keep, np.searchsorted(keep, representative_of)


def drop_degenerate(vertices: np.ndarray, faces: np.ndarray, min_area: float
                     ) -> tuple[np.ndarray, int]:
    """Remove faces with a repeated vertex or an area below ``min_area`` (mm^2)."""
    a, b, c = faces.T
    repeated = (a == b) | (b == c) | (a == c)
    area = 0.5 * np.linalg.norm(
        np.cross(vertices[b] - vertices[a], vertices[c] - vertices[a]), axis=1)
    bad = repeated | (area < min_area)
    return faces[~bad], int(bad.sum())


def drop_duplicates(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Remove faces with the same vertex set as an earlier face (any order or winding)."""
    key = np.sort(faces, axis=1)
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))  # stable: equal rows keep face order
    sorted_key = key[order]
    starts = np.ones(len(faces), dtype=bool)
    starts[1:] = np.any(sorted_key[1:] != sorted_key[:-1], axis=1)
    first = np.sort(order[starts])
    return faces[first], int(len(faces) - len(first))


class Topology:
    """Edge structure of a triangle mesh, for the manifold and orientation checks.

    vertices : (n, 3) float64, mm; faces : (m, 3) int64, no degenerate or duplicate faces.
    Half-edge ``h = 3 * face + k`` runs from ``faces[face, k]`` to ``faces[face, (k + 1) % 3]``;
    corner ``3 * face + k`` is vertex ``faces[face, k]`` in that face.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, source: str) -> None:
        self.vertices, self.faces, self.source = vertices, faces, source
        n = len(vertices)
        self.tail = faces.ravel()
        self.head = np.roll(faces, -1, axis=1).ravel()
        lo = np.minimum(self.tail, self.head)
        hi = np.maximum(self.tail, self.head)
        keys = lo * n + hi
        self._by_edge = np.argsort(keys, kind="stable")  # half-edges grouped by edge
        sorted_keys = keys[self._by_edge]
        starts = np.ones(len(keys), dtype=bool)
        starts[1:] = sorted_keys[1:] != sorted_keys[:-1]
        self._start = np.flatnonzero(starts)  # position of each edge's first half-edge
        self.edge_of = np.empty(len(keys), dtype=np.int64)  # edge of each half-edge
        self.edge_of[self._by_edge] = np.cumsum(starts) - 1
        self.uses = np.diff(np.append(self._start, len(keys)))  # faces using each edge
        unique_keys = sorted_keys[self._start]
        self.edge_vertices = np.stack([unique_keys // n, unique_keys % n], axis=1)
        self.n_edges = len(unique_keys)

    def _where(self, vertex: int) -> str:
        x, y, z = self.vertices[vertex]
        return f"({x:.6g}, {y:.6g}, {z:.6g}) mm"

    def check_manifold_edges(self) -> None:
        bad = np.flatnonzero(self.uses > 2)
        if len(bad):
            first = bad[0]
            a, b = self.edge_vertices[first]
            raise MeshError(
                f"{self.source}: {len(bad)} non-manifold edges (shared by more than two faces); "
                f"the first, used by {self.uses[first]} faces, runs from {self._where(a)} to "
                f"{self._where(b)}. Load it with repair on (--repair auto, the default) or repair "
                f"them first (e.g. {_MESHLAB}Repair non Manifold Edges)."
            )

    def _interior_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(h1, h2): the two half-edges of every edge used by exactly two faces."""
        inner = self._start[self.uses == 2]
        return self._by_edge[inner], self._by_edge[inner + 1]

    @staticmethod
    def _head_corner(h: np.ndarray) -> np.ndarray:
        """Corner at the head of half-edges ``h``: the next corner of the same face."""
        return h - h % 3 + (h % 3 + 1) % 3

    def check_manifold_vertices(self) -> None:
        """Each vertex's faces must form one fan: corners joined across shared edges."""
        h1, h2 = self._interior_pairs()
        same = self.tail[h1] == self.tail[h2]  # same direction: faces wound against each other
        at_tail = np.where(same, h2, self._head_corner(h2))
        at_head = np.where(same, self._head_corner(h2), h2)
        rows = np.concatenate([h1, self._head_corner(h1)])
        cols = np.concatenate([at_tail, at_head])
        corners = len(self.tail)
        graph = sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)),
                                  shape=(corners, corners))
        _, fan = csgraph.connected_components(graph, directed=False)
        n = len(self.vertices)
        fans = np.bincount(np.unique(self.tail * corners + fan) // corners, minlength=n)
        bad = np.flatnonzero(fans > 1)
        if len(bad):
            raise MeshError(
                f"{self.source}: {len(bad)} non-manifold vertices (where separate parts of the "
                f"surface touch at a single point); the first is at {self._where(bad[0])}, "
                f"joining {fans[bad[0]]} separate fans of faces. Load it with repair on (--repair auto, "
                f"the default) or repair them first (e.g. {_MESHLAB}Repair non Manifold Vertices)."
            )

    def orient(self) -> tuple[np.ndarray, int, np.ndarray, int]:
        """Wind all faces consistently; closed pieces outwards, open ones as most faces were.

        returns faces (m, 3) int64, number flipped, component label per face (m,), components
        """
        m = len(self.faces)
        h1, h2 = self._interior_pairs()
        f1, f2 = h1 // 3, h2 // 3
        against = (self.tail[h1] == self.tail[h2]).astype(np.int8)  # 1: must differ in flip
        graph = sparse.coo_matrix((np.ones(len(f1), dtype=np.int8), (f1, f2)), shape=(m, m))
        n_components, label = csgraph.connected_components(graph, directed=False)

        # BFS forest from a virtual root m joined to the lowest face of each piece
        roots = np.full(n_components, m, dtype=np.int64)
        np.minimum.at(roots, label, np.arange(m))
        rows = np.concatenate([f1, np.full(n_components, m)])
        cols = np.concatenate([f2, roots])
        forest = sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)),
                                   shape=(m + 1, m + 1)).tocsr()
        _, parent = csgraph.breadth_first_order(forest, m, directed=False,
                                                return_predecessors=True)
        parent[m] = m
        # parity of the tree edge to the parent, looked up by face-pair key
        lo, hi = np.minimum(f1, f2), np.maximum(f1, f2)
        pair_keys = lo * (m + 1) + hi
        order = np.argsort(pair_keys)
        child = np.arange(m)
        up = parent[:m]
        wanted = np.minimum(child, up) * (m + 1) + np.maximum(child, up)
        flip = np.zeros(m + 1, dtype=np.int8)
        if len(order):
            found = np.searchsorted(pair_keys, wanted, sorter=order)
            found = order[np.minimum(found, len(order) - 1)]
            flip[:m] = np.where(up == m, 0, against[found])
        # pointer jumping: flip[f] becomes the parity of the whole path from f to the root
        step = parent.copy()
        while np.any(step != m):
            flip = flip ^ flip[step]
            step = step[step]
        flip = flip[:m]

        clash = np.flatnonzero((flip[f1] ^ flip[f2]) != against)
        if len(clash):
            a, b = self.edge_vertices[self.edge_of[h1[clash[0]]]]
            raise MeshError(
                f"{self.source}: the surface is non-orientable (like a Moebius strip): its faces "
                f"cannot all be wound the same way; {len(clash)} edges disagree, the first runs "
                f"from {self._where(a)} to {self._where(b)}. Cut the surface open there or "
                f"rebuild it as a two-sided (closed) surface."
            )

        faces = self.faces.copy()
        faces[flip == 1] = faces[flip == 1][:, [0, 2, 1]]
        # choose the overall winding of each piece
        open_piece = np.zeros(n_components, dtype=bool)
        open_piece[label[np.flatnonzero(self.uses[self.edge_of] == 1) // 3]] = True
        v = self.vertices
        volume = np.einsum("ij,ij->i", v[faces[:, 0]],
                           np.cross(v[faces[:, 1]], v[faces[:, 2]])) / 6.0
        volume = np.bincount(label, weights=volume, minlength=n_components)
        flipped_share = np.bincount(label, weights=flip, minlength=n_components)
        size = np.bincount(label, minlength=n_components)
        turn = np.where(open_piece, flipped_share > size / 2, volume < 0)
        turn_face = turn[label]
        faces[turn_face] = faces[turn_face][:, [0, 2, 1]]
        flipped = int(np.count_nonzero(flip.astype(bool) ^ turn_face))
        return faces, flipped, label, int(n_components)

    def boundary(self) -> tuple[int, int]:
        """(number of boundary loops, number of boundary edges)."""
        edges = self.edge_vertices[self.uses == 1]
        if len(edges) == 0:
            return 0, 0
        ids, local = np.unique(edges, return_inverse=True)
        local = local.reshape(-1, 2)
        k = len(ids)
        graph = sparse.coo_matrix((np.ones(len(local), dtype=np.int8),
                                   (local[:, 0], local[:, 1])), shape=(k, k))
        loops, _ = csgraph.connected_components(graph, directed=False)
        return int(loops), int(len(edges))
