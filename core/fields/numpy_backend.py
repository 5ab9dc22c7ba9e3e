"""Reference backend: the layered-field step in numpy/scipy.

The per-cell update (only (cell, base) pairs move, so the SPEC's double sum collapses):

    d phi_i / dt = mu / n_v * ( w (phi_i - phi_b) - a^2/2 (Lp phi_i - Lp phi_b) + e sqrt(phi_i phi_b) )
    d phi_b / dt = - sum_i d phi_i / dt

with ``Lp f = (degree * f - weights @ f) / mass`` (minus the surface Laplacian) and n_v the
number of phases present at vertex v (its cells plus the base).

Time stepping is explicit Euler, except on the stiffest vertices (sliver triangles), where
the part of the vertex's own Laplacian term beyond what the step can take explicitly
(``implicit_degree``, see GrowthProblem) is taken at the new time together with the partition
of unity. With ``k = mu/n_v * a^2/2 / mass``, ``d_i`` the implicit degree, ``d_e = degree - d_i``
and ``c = dt * k * d_i`` the new values solve, per vertex,

    phi_i' (1 + c) = E_i + c phi_b',   phi_b' = 1 - sum_i phi_i'
    E_i = phi_i + dt * ( mu/n_v (w (phi_i - phi_b) + e sqrt(phi_i phi_b))
                         + k (s_i - s_b - d_e (phi_i - phi_b)) )

(``s = weights @ f``, the neighbours' share), in closed form. With c = 0 (every vertex below
the stiffness quantile) this is exactly explicit Euler; on stiff vertices the update stays a
convex combination and cannot blow up. The step is set by the 99th percentile of the vertices'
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
        self._cache: tuple[GrowthProblem, sp.csr_matrix, sp.csr_matrix] | None = None

    def _operators(self, problem: GrowthProblem) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        if self._cache is None or self._cache[0] is not problem:
            n = problem.n_vertices
            eye = sp.identity(n, format="csr")
            w_self = (problem.weights + eye).tocsr()
            w_self.sort_indices()
            stencil = w_self.copy()
            stencil.data[:] = 1.0
            self._cache = (problem, w_self, stencil)
        return self._cache[1], self._cache[2]

    def to_native(self, state: FieldState) -> FieldState:
        return state.astype(np.float64)

    def step(self, problem: GrowthProblem, st: FieldState, n_cells: int, movable: np.ndarray | None,
             frozen_cells: np.ndarray | None = None, measure: bool = True) -> StepStats:
        """One step, in place. Returns how many vertices moved and the largest change
        (measured only when ``measure``, else reported as inf: the loop needs it at checks only).

        frozen_cells : (n_cells,) bool or None; those cells' values never change (active-area
            editing holds the cells outside the area this way), base and the other cells share
            what is left at each vertex.
        """
        p = problem.params
        w_self, stencil = self._operators(problem)
        n, K = st.ids.shape
        base = st.base
        # only vertices whose stencil changed in the last step can move (the OpenCL work list)
        moved = getattr(st, "_moved", None)
        if moved is None:
            cand = np.arange(n) if movable is None else np.flatnonzero(movable)
        else:
            cand = np.unique(stencil[moved].indices)
            if movable is not None:
                cand = cand[movable[cand]]
        sub = stencil[cand]
        act = (sub @ (base > 0).astype(np.float64) > 0) & (sub @ (base < 1).astype(np.float64) > 0)
        A = cand[act]
        if len(A) == 0:
            st._moved = A
            return StepStats(0, 0.0)
        a = len(A)

        cols = np.where(st.ids >= 0, st.ids, n_cells).ravel()
        F = sp.csr_matrix((st.vals.ravel(), cols, np.arange(0, n * K + 1, K)), shape=(n, n_cells + 1))
        G = (w_self[A] @ F).tocoo()
        keep = G.col < n_cells
        r, c, g = G.row[keep].astype(np.int64), G.col[keep].astype(np.int64), G.data[keep]
        v = A[r]
        phi = (st.vals[v] * (st.ids[v] == c[:, None])).sum(axis=1)
        fr = np.zeros(len(c), dtype=bool) if frozen_cells is None else frozen_cells[c]
        if fr.any():  # a frozen cell absent at the vertex cannot enter it
            live = ~fr | (phi > 0)
            r, c, g, v, phi, fr = r[live], c[live], g[live], v[live], phi[live], fr[live]
        sigma = g - phi
        free = ~fr

        bA = base[A]
        sigma_b = problem.weights[A] @ base
        n_local = np.bincount(r, minlength=a).astype(np.float64)
        n_free = np.bincount(r, weights=free, minlength=a)
        frozen_share = np.bincount(r, weights=np.where(fr, phi, 0.0), minlength=a)
        rate_scale = p.mu / (n_local + 1.0)
        kappa = rate_scale * 0.5 * p.gradient**2 / problem.mass[A]
        stiff = problem.implicit_degree[A]
        coupling = problem.dt * kappa * stiff
        b = bA[r]
        explicit = phi + problem.dt * (
            rate_scale[r] * (p.penalty * (phi - b) + p.contact * np.sqrt(phi * b))
            + kappa[r] * (sigma - sigma_b[r] - (problem.degree[A] - stiff)[r] * (phi - b))
        )
        room = 1.0 - frozen_share
        total_free = (np.bincount(r, weights=np.where(free, explicit, 0.0), minlength=a) + n_free * coupling * room) / (
            1.0 + coupling * (1.0 + n_free))
        new_b = room - total_free
        new_phi = np.where(free, (explicit + coupling[r] * new_b[r]) / (1.0 + coupling[r]), phi)
        new_phi = np.where(free, np.clip(new_phi, 0.0, 1.0), phi)
        new_phi[free & (new_phi < p.drop_below)] = 0.0
        new_b = np.clip(new_b, 0.0, 1.0)
        new_b[new_b < p.drop_below] = 0.0

        # keep frozen cells, then the largest others, K in all; slots sorted by value
        order = np.lexsort((c, -new_phi, free, r))
        r_s = r[order]
        row_start = np.searchsorted(r_s, np.arange(a))
        rank = np.arange(len(r_s)) - row_start[r_s]
        sel = order[(rank < K) & (new_phi[order] > 0)]
        sel = sel[np.lexsort((c[sel], -new_phi[sel], r[sel]))]
        r_k = r[sel]
        slot = np.arange(len(sel)) - np.searchsorted(r_k, np.arange(a))[r_k]
        ids_A = np.full((a, K), -1, dtype=np.int32)
        vals_A = np.zeros((a, K), dtype=np.float64)
        ids_A[r_k, slot] = c[sel]
        vals_A[r_k, slot] = new_phi[sel]
        fixed = np.bincount(r_k, weights=np.where(fr[sel], new_phi[sel], 0.0), minlength=a)
        movable_total = new_b + np.bincount(r_k, weights=np.where(fr[sel], 0.0, new_phi[sel]), minlength=a)
        target = 1.0 - fixed
        empty = movable_total <= 0
        new_b[empty], movable_total[empty] = target[empty], 1.0
        scale = np.where(empty, 1.0, target / np.where(empty, 1.0, movable_total))
        is_free_slot = np.ones((a, K), dtype=bool)
        is_free_slot[r_k, slot] = ~fr[sel]
        vals_A = np.where(is_free_slot, vals_A * scale[:, None], vals_A)
        new_b = new_b * scale
        change = (max(float(np.abs(new_b - bA).max()), _slot_change(st.ids[A], st.vals[A], ids_A, vals_A))
                  if measure else float("inf"))
        differs = (ids_A != st.ids[A]).any(axis=1) | (vals_A != st.vals[A]).any(axis=1) | (new_b != bA)
        st._moved = A[differs]
        st.ids[A] = ids_A
        st.vals[A] = vals_A
        st.base[A] = new_b
        return StepStats(a, change)


def _slot_change(old_ids, old_vals, new_ids, new_vals) -> float:
    """Largest change of any cell's value between two slot arrays (a cell missing counts as 0)."""
    match = (new_ids[:, :, None] == old_ids[:, None, :]) & (new_ids[:, :, None] >= 0)
    old_at_new = (match * old_vals[:, None, :]).sum(axis=2)
    gone = ~match.any(axis=1) & (old_ids >= 0)
    return max(float(np.abs(new_vals - old_at_new).max(initial=0.0)),
               float(np.where(gone, old_vals, 0.0).max(initial=0.0)))

