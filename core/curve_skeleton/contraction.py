"""Laplacian mesh contraction (after Au et al. 2008): the surface shrinks along its mean-curvature
flow, held back where it has already collapsed, until it is nearly one-dimensional.

Each iteration takes one implicit step ``(W_H M0 + t L) V' = W_H M0 V`` (M0 the input's lumped
vertex areas, t a step in mm^2) with the cotangent stiffness
``L`` of the current, contracted surface (``core.mesh.operators``; weights capped where triangles
degenerate): the stationarity condition of ``|W_L^1/2 L^1/2 V'|^2 + |W_H^1/2 (V' - V)|^2``, a
1-ring sparse system instead of the 2-ring normal equations of Au et al.'s least squares
(``L^T L``), several times cheaper to factor and the same contraction in practice.
``W_L`` grows by ``growth`` each iteration; ``W_H`` of a vertex grows as its one-ring area
shrinks (``(A0 / A) ** HOLD_POWER``), so collapsed parts stay put while the rest keeps contracting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..errors import ParameterError
from ..mesh.operators import cotangent_weights, face_areas, lumped_mass, stiffness

#: Largest cotangent weight kept: near-degenerate triangles of a contracted surface give huge ones.
COT_CAP = 50.0
#: Largest contraction weight, as a multiple of the first (the attraction weights then win).
#: Exponent of the attraction weight on the area ratio A0 / A (Au et al.: 0.5).
HOLD_POWER = 0.5


@dataclass(frozen=True)
class Contraction:
    """The contracted vertex positions (n, 3) mm, in the input's vertex order, and how it went:
    iterations run, surface area left as a share of the input's."""

    positions: np.ndarray
    iterations: int
    area_ratio: float


def _laplacian(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    W = cotangent_weights(vertices, faces, clamp=True)
    W.data = np.minimum(W.data, COT_CAP)
    return stiffness(W)


def contract(vertices: np.ndarray, faces: np.ndarray, iterations: int = 16, growth: float = 3.0,
             area_stop: float = 2e-3, start: float | None = None, most: float | None = None) -> Contraction:
    """Contract a closed surface towards its curve skeleton.

    vertices : (n, 3) float mm; faces : (m, 3) int (closed, manifold, every vertex referenced).
    iterations : at most this many solves; stops earlier when the area falls under ``area_stop``
        of the input's or stops shrinking.
    growth : factor on the step per iteration (Au et al. use 3).
    start, most : the first and the largest step in mm^2 (a step t collapses a tube of radius
        about sqrt(2 t)); default (diagonal / 400)^2 and (diagonal / 8)^2."""
    if iterations < 1:
        raise ParameterError(f"contraction iterations must be >= 1, got {iterations}")
    if growth <= 1.0:
        raise ParameterError(f"contraction growth must be > 1, got {growth:g}")
    V = np.array(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    n = len(V)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    t = (diag / 400.0) ** 2 if start is None else float(start)
    t_max = (diag / 8.0) ** 2 if most is None else float(most)
    area0 = float(face_areas(V, F).sum())
    mass0 = np.maximum(lumped_mass(V, F), 1e-30)
    wh = np.ones(n)
    area, done = area0, 0
    for it in range(iterations):
        L = _laplacian(V, F)
        hold = mass0 * wh
        A = t * L + sp.diags(hold)
        try:
            V_new = splu(A.tocsc(), permc_spec="COLAMD").solve(hold[:, None] * V)
        except RuntimeError:
            break
        if not np.all(np.isfinite(V_new)):
            break
        new_area = float(face_areas(V_new, F).sum())
        V, done = V_new, it + 1
        stalled = t >= t_max and new_area > 0.9 * area
        area = new_area
        if area < area_stop * area0 or stalled:
            break
        t = min(t * growth, t_max)
        ring = np.maximum(lumped_mass(V, F), 1e-30)
        wh = np.minimum((mass0 / ring) ** HOLD_POWER, 1e6)
    return Contraction(V, done, area / area0 if area0 > 0 else 0.0)
