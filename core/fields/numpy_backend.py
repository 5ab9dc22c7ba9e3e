"""Reference backend: the layered-field step in numpy/scipy.

The per-cell update (only (cell, base) pairs move, so the SPEC's double sum collapses):

    d phi_i / dt = mu / n_v * ( w (phi_i - phi_b) - a^2/2 (Lp phi_i - Lp phi_b) + e sqrt(phi_i phi_b) )
    d phi_b / dt = - sum_i d phi_i / dt

with ``Lp f = (degree * f - weights @ f) / mass`` (minus the surface Laplacian) and n_v the
number of phases present at vertex v (its cells plus the base).

Time stepping is explicit except for each vertex's own term of the Laplacian
(``degree * f / mass``), which is taken at the new time together with the partition of unity.
With ``k = mu/n_v * a^2/2 / mass`` and ``c = dt * k * degree`` the new values solve, per vertex,

    phi_i' (1 + c) = E_i + c phi_b',   phi_b' = 1 - sum_i phi_i'
    E_i = phi_i + dt * ( mu/n_v (w (phi_i - phi_b) + e sqrt(phi_i phi_b)) + k (s_i - s_b) )

(``s = weights @ f``, the neighbours' share), in closed form. Where c is small (almost every
vertex at the chosen step) this is explicit Euler; on the few vertices of sliver triangles,
whose stiffness would otherwise set the step for the whole mesh, the update stays a convex
combination and cannot blow up. The step is set by the 99th percentile of the vertices'
stiffness, not by the single worst vertex (see GrowthProblem). A cell is *present* at v when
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
        sigma_b = problem.weights[A] @ base
        n_local = np.bincount(r, minlength=a).astype(np.float64)
        kappa = (p.mu / (n_local + 1.0)) * 0.5 * p.gradient**2 / problem.mass[A]
        coupling = problem.dt * kappa * problem.degree[A]
        b = bA[r]
        explicit = phi + problem.dt * (
            (p.mu / (n_local[r] + 1.0)) * (p.penalty * (phi - b) + p.contact * np.sqrt(phi * b))
            + kappa[r] * (sigma - sigma_b[r])
        )
        total_new = (np.bincount(r, weights=explicit, minlength=a) + n_local * coupling) / (
            1.0 + coupling * (1.0 + n_local))
        new_b = 1.0 - total_new
        new_phi = (explicit + coupling[r] * new_b[r]) / (1.0 + coupling[r])
        new_phi = np.clip(new_phi, 0.0, 1.0)
        new_phi[new_phi < p.drop_below] = 0.0
        new_b = np.clip(new_b, 0.0, 1.0)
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
