"""Geodesic distance by the heat method (Crane, Weischedel and Wardetzky 2013) on the project's
own cotangent operators (``core.mesh.operators``), with both linear systems factored once and
reused for every source set.

Accuracy (measured, ``tests/test_paths.py`` and ``docs/paths.md``): against exact distances on
a cylinder (from its bottom loop: the height) and a sphere (from a point: the arc length).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..errors import ParameterError
from ..mesh.operators import cotangent_weights, lumped_mass, mean_edge_length, stiffness

#: heat time as a multiple of the squared mean edge length (Crane et al.'s choice m = 1)
TIME_FACTOR = 1.0
#: mean edges around a source curve within which its distance is measured exactly
NEAR = 3.0


def face_gradient_operator(vertices: np.ndarray, faces: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """The per-face gradient of a piecewise linear function.

    Returns ``G : (3m, n) csr`` (rows x, y, z of face 0, then face 1, ...) with ``(G @ f)
    .reshape(m, 3)`` the gradient (1/mm units of f per mm), and the face areas (m,) mm^2.
    """
    p = [vertices[faces[:, k]] for k in range(3)]
    normal = np.cross(p[1] - p[0], p[2] - p[0])
    double_area = np.maximum(np.linalg.norm(normal, axis=1), 1e-30)
    unit = normal / double_area[:, None]
    m = len(faces)
    rows, cols, vals = [], [], []
    for k in range(3):
        opposite = p[(k + 2) % 3] - p[(k + 1) % 3]          # edge opposite corner k
        g = np.cross(unit, opposite) / double_area[:, None]  # grad of the hat function of corner k
        for c in range(3):
            rows.append(3 * np.arange(m) + c)
            cols.append(faces[:, k])
            vals.append(g[:, c])
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * m, len(vertices)))
    return G, 0.5 * double_area


class HeatGeodesics:
    """Approximate geodesic distance (mm) from any vertex set of one mesh.

    vertices : (n, 3) mm; faces : (m, 3) int, every vertex referenced. The heat step has
    Neumann (free) boundaries, right for sources on a boundary loop (a print's base, a rim);
    each query costs two back-substitutions.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, time_factor: float = TIME_FACTOR) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        n = len(self.vertices)
        if n == 0 or len(self.faces) == 0:
            raise ParameterError("the mesh has no faces to measure distances on")
        used = np.zeros(n, dtype=bool)
        used[self.faces.ravel()] = True
        if not used.all():
            raise ParameterError(f"{int((~used).sum())} vertices belong to no face; clean the mesh first")
        W = cotangent_weights(self.vertices, self.faces, clamp=False)
        self.L = stiffness(W).tocsc()
        self.mass = lumped_mass(self.vertices, self.faces)
        self.h = mean_edge_length(self.vertices, self.faces)
        t = time_factor * self.h ** 2
        A = (sp.diags(self.mass) + t * self.L).tocsc()
        self._heat = splu(A)
        # the Poisson step: L is singular (constants); a tiny mass term pins the constant
        eps = 1e-8 * float(self.L.diagonal().mean()) / max(float(self.mass.mean()), 1e-30)
        self._poisson = splu((self.L + eps * sp.diags(self.mass)).tocsc())
        self.G, self.areas = face_gradient_operator(self.vertices, self.faces)
        # divergence: D = -G^T A_f (integrated), so that D @ grad(f) = -L f
        self._div = (self.G.T @ sp.diags(np.repeat(self.areas, 3))).tocsr()

    def distance(self, sources: np.ndarray, curve: np.ndarray | None = None) -> np.ndarray:
        """(n,) geodesic distance in mm from the vertex set ``sources`` (indices or an (n,) bool
        mask), 0 on the sources.

        The heat method smooths over about one edge around its sources, so that the first
        layers next to an irregular source (a cut's crossing points) come out up to a layer
        height wrong. With ``curve`` (s, 2, 3) mm, the segments the sources stand for, the
        distance within NEAR mean edges of them is the exact Euclidean distance to the curve
        (on a smooth surface the geodesic one to second order), blended into the heat
        distance over the next NEAR / 2 edges."""
        src = np.asarray(sources)
        mask = np.zeros(len(self.vertices), dtype=bool)
        if src.dtype == bool:
            mask = src.copy()
        else:
            mask[src.astype(np.int64)] = True
        if not mask.any():
            raise ParameterError("a distance needs at least one source vertex")
        delta = mask * self.mass
        u = self._heat.solve(delta)
        g = (self.G @ u).reshape(-1, 3)
        norm = np.linalg.norm(g, axis=1)
        X = -g / np.where(norm > 0, norm, 1.0)[:, None]
        div = self._div @ X.ravel()
        phi = self._poisson.solve(div)
        phi -= phi[mask].mean()
        if (~mask).any() and phi[~mask].mean() < 0:
            phi = -phi
        phi = np.maximum(phi, 0.0)
        phi[mask] = 0.0
        if curve is not None and len(curve):
            from ..geometry.isolines import SegmentDistance

            reach = NEAR * self.h
            near = np.flatnonzero(phi < 1.5 * reach)
            exact = SegmentDistance(np.asarray(curve, dtype=np.float64))(self.vertices[near])
            w = np.clip((1.5 * reach - phi[near]) / (0.5 * reach), 0.0, 1.0)
            phi[near] = w * exact + (1 - w) * phi[near]
            phi[mask] = 0.0
        return phi

    def gradient(self, f: np.ndarray) -> np.ndarray:
        """(m, 3) the per-face gradient of a per-vertex field f (n,)."""
        return (self.G @ f).reshape(-1, 3)

