"""Reference backend: the layered-field step in numpy/scipy.

The per-cell update (only (cell, base) pairs move, so the SPEC's double sum collapses):

    d phi_i / dt = mu / n_v * ( w (phi_i - phi_b) - a^2/2 (Lp phi_i - Lp phi_b) + e sqrt(phi_i phi_b) )
    d phi_b / dt = - sum_i d phi_i / dt

with ``Lp f = (degree * f - weights @ f) / mass`` (minus the surface Laplacian) and n_v the
number of phases present at vertex v (its cells plus the base). A cell is *present* at v when
it is nonzero at v or at a neighbour (it is in v's stencil); the pair (i, base) acts only where
both are present, so finished borders (no base nearby) freeze. After each explicit step values
are clipped to [0, 1] (the obstacle), values below ``drop_below`` trimmed, the K largest kept,
and each vertex renormalised to a partition of unity.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .problem import GrowthProblem
from .state import FieldState, Pins
from .stepping import StepStats


class NumpyBackend:
    """numpy/scipy reference implementation (float64)."""

    name = "numpy"

    def __init__(self) -> None:
        self.device = "numpy/scipy reference (CPU, float64)"
        self._cache: tuple[int, sp.csr_matrix, sp.csr_matrix] | None = None

    def _operators(self, problem: GrowthProblem) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        if self._cache is None or self._cache[0] != id(problem):
            n = problem.n_vertices
            eye = sp.identity(n, format="csr")
            w_self = (problem.weights + eye).tocsr()
            w_self.sort_indices()
            stencil = w_self.copy()
            stencil.data[:] = 1.0
            self._cache = (id(problem), w_self, stencil)
        return self._cache[1], self._cache[2]

    def to_native(self, state: FieldState) -> FieldState:
        return state.astype(np.float64)

    def step(self, problem: GrowthProblem, st: FieldState, n_cells: int, movable: np.ndarray | None) -> StepStats:
        """One explicit step, in place. Returns how many vertices moved and the largest change."""
        p = problem.params
        w_self, stencil = self._operators(problem)
        n, K = st.ids.shape
        base = st.base
        base_near = stencil @ (base > 0).astype(np.float64) > 0
        cell_near = stencil @ (base < 1).astype(np.float64) > 0
        act = base_near & cell_near
        if movable is not None:
            act &= movable
        A = np.flatnonzero(act)
        if len(A) == 0:
            return StepStats(0, 0.0)
        a = len(A)

        cols = np.where(st.ids >= 0, st.ids, n_cells).ravel()
        F = sp.csr_matrix((st.vals.ravel(), cols, np.arange(0, n * K + 1, K)), shape=(n, n_cells + 1))
        G = (w_self[A] @ F).tocoo()
        keep = G.col < n_cells
        r, c, g = G.row[keep].astype(np.int64), G.col[keep].astype(np.int64), G.data[keep]
        v = A[r]
        phi = (st.vals[v] * (st.ids[v] == c[:, None])).sum(axis=1)
        sigma = g - phi
        lap_phi = (problem.degree[v] * phi - sigma) / problem.mass[v]

        bA = base[A]
        lap_b = (problem.degree[A] * bA - problem.weights[A] @ base) / problem.mass[A]
        n_local = np.bincount(r, minlength=a) + 1.0
        b = bA[r]
        rate = (p.mu / n_local[r]) * (
            p.penalty * (phi - b)
            - 0.5 * p.gradient**2 * (lap_phi - lap_b[r])
            + p.contact * np.sqrt(phi * b)
        )
        new_phi = np.clip(phi + problem.dt * rate, 0.0, 1.0)
        new_phi[new_phi < p.drop_below] = 0.0
        new_b = np.clip(bA - problem.dt * np.bincount(r, weights=rate, minlength=a), 0.0, 1.0)
        new_b[new_b < p.drop_below] = 0.0
        change = max(float(np.abs(new_phi - phi).max(initial=0.0)), float(np.abs(new_b - bA).max()))

        order = np.lexsort((c, -new_phi, r))
        r_s, c_s, phi_s = r[order], c[order], new_phi[order]
        row_start = np.searchsorted(r_s, np.arange(a))
        rank = np.arange(len(r_s)) - row_start[r_s]
        sel = (rank < K) & (phi_s > 0)
        ids_A = np.full((a, K), -1, dtype=np.int32)
        vals_A = np.zeros((a, K), dtype=np.float64)
        ids_A[r_s[sel], rank[sel]] = c_s[sel]
        vals_A[r_s[sel], rank[sel]] = phi_s[sel]
        total = new_b + vals_A.sum(axis=1)
        empty = total <= 0
        new_b[empty], total[empty] = 1.0, 1.0
        st.ids[A] = ids_A
        st.vals[A] = vals_A / total[:, None]
        st.base[A] = new_b / total
        return StepStats(a, change)
