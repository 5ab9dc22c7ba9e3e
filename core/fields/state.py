"""Field state: a per-vertex fixed-capacity list of (cell, value) slots plus the base layer.

Layout (shared by both backends):
    ids  : (n, K) int32, cell of each slot, -1 for an empty slot
    vals : (n, K) float, field value of each slot, 0 for an empty slot
    base : (n,)  float, base-layer value
Slots are sorted by value, largest first (ties: smaller cell id first), so ``ids[:, 0]`` is the
label. Every column is a partition of unity: ``base + vals.sum(1) == 1``.

Why slots: a cell's field is nonzero only on the cell and its band, so a vertex carries one to
three cells; K fixed slots give coalesced, branch-free access on a GPU, need no sparsity
bookkeeping (the cost that dominates a sparse-matrix formulation on the CPU), and map to the
SPEC's sparse matrix Phi (cells x vertices) without copying (``to_sparse``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Pins:
    """Seed vertices held at value 1 of their cell. vertices, cells : (s,) int."""

    vertices: np.ndarray
    cells: np.ndarray

    @classmethod
    def from_seeds(cls, seed_vertices, seed_cells=None) -> "Pins":
        v = np.asarray(seed_vertices, dtype=np.int64).ravel()
        c = np.arange(len(v)) if seed_cells is None else np.asarray(seed_cells, dtype=np.int64).ravel()
        return cls(v, c)

    @property
    def n_cells(self) -> int:
        return int(self.cells.max()) + 1 if len(self.cells) else 0


@dataclass
class FieldState:
    ids: np.ndarray
    vals: np.ndarray
    base: np.ndarray

    @classmethod
    def empty(cls, n_vertices: int, slots: int, dtype=np.float64) -> "FieldState":
        """All base: no cell anywhere."""
        return cls(
            np.full((n_vertices, slots), -1, dtype=np.int32),
            np.zeros((n_vertices, slots), dtype=dtype),
            np.ones(n_vertices, dtype=dtype),
        )

    @property
    def n_vertices(self) -> int:
        return self.ids.shape[0]

    @property
    def slots(self) -> int:
        return self.ids.shape[1]

    def copy(self) -> "FieldState":
        return FieldState(self.ids.copy(), self.vals.copy(), self.base.copy())

    def astype(self, dtype) -> "FieldState":
        return FieldState(self.ids.copy(), self.vals.astype(dtype), self.base.astype(dtype))

    def pin(self, pins: Pins) -> None:
        """Hold each seed vertex at 1 in its cell (in place)."""
        self.ids[pins.vertices] = -1
        self.ids[pins.vertices, 0] = pins.cells
        self.vals[pins.vertices] = 0
        self.vals[pins.vertices, 0] = 1
        self.base[pins.vertices] = 0

    def labels(self) -> np.ndarray:
        """(n,) int32 cell of the largest field; -1 where the base layer dominates."""
        lab = self.ids[:, 0].copy()
        lab[self.vals[:, 0] <= self.base] = -1
        return lab

    @classmethod
    def from_sparse(cls, phi: sp.spmatrix, slots: int, dtype=np.float64) -> "FieldState":
        """The state of cell fields phi (c, n), the SPEC's Phi without the base row: each vertex
        keeps its ``slots`` largest (ties: smaller cell id first), the base takes the rest of 1."""
        cols = sp.csc_matrix(phi)
        cols.eliminate_zeros()
        n = cols.shape[1]
        ids = np.full((n, slots), -1, dtype=np.int32)
        vals = np.zeros((n, slots), dtype=dtype)
        vertex = np.repeat(np.arange(n), np.diff(cols.indptr))
        order = np.lexsort((cols.indices, -cols.data, vertex))      # per vertex: value down, id up
        vertex, cell, value = vertex[order], cols.indices[order], cols.data[order]
        rank = np.arange(len(vertex)) - cols.indptr[vertex]
        keep = rank < slots
        ids[vertex[keep], rank[keep]] = cell[keep]
        vals[vertex[keep], rank[keep]] = value[keep]
        base = np.clip(1.0 - vals.sum(axis=1), 0.0, 1.0)
        return cls(ids, vals, base.astype(dtype))

    def to_sparse(self, n_cells: int) -> sp.csr_matrix:
        """The SPEC's Phi without the base row: (n_cells, n) csr."""
        mask = self.ids >= 0
        rows = self.ids[mask]
        cols = np.nonzero(mask)[0]
        return sp.csr_matrix((self.vals[mask].astype(np.float64), (rows, cols)), shape=(n_cells, self.n_vertices))
