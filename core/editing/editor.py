"""Interactive editing of a tessellation: every edit regrows only its active area.

An edit picks vertices (a new seed, a seed's old and new place, a painted region, ...). Its
*active cells* are the cells with a nonzero field there plus their ``ring``-th neighbourhood
in the dual mesh (cells whose fields overlap), frozen cells excluded. Its *active vertices* are
the supports of the active cells. Inside them the active cells' values go back to the base
layer and the active cells regrow from their seeds, on the sub-problem of the active vertices
and a one-ring halo, while every other cell keeps exactly its values (its share of a band
vertex is held; the active cells and the base share the rest). Nothing outside the active
vertices is touched, so an edit's undo record is just the old rows of those vertices.

Cell ids are stable: a removed cell's id is not reused, and a cell keeps its id when it moves.
"""

from __future__ import annotations

import copy
import time
from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from ..tessellation import seeds as seeding
from ..tessellation import topology
from ..errors import ParameterError, TesseraError
from ..fields import FieldState, Pins, grow_fields
from ..tessellation.tessellate import MeshContext, Tessellation
from .slots import absorb_trapped_base, compact_slots, merge_duplicate_slots
from .surface_picks import nearest_vertices, surface_path

CELL_KINDS = ("seed", "merged", "line", "ring", "painted")


@dataclass
class Cell:
    """One cell's bookkeeping. pins : seed vertices held at 1 (input-mesh indices)."""

    pins: list[int]
    kind: str = "seed"
    frozen: bool = False


class EditError(ParameterError):
    """Edit number ``index`` of a list failed (``cause`` says why); no edit of the list was kept."""

    def __init__(self, index: int, op, cause: Exception) -> None:
        import json

        shown = json.dumps(op, default=str)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        super().__init__(f"edit {index} ({shown}): {cause}")
        self.index, self.op, self.cause = index, op, cause


@dataclass(frozen=True)
class EditReport:
    """What an edit did: the fields of ``tessera edit --json``. ms : compute time."""

    op: str
    ms: float
    active_vertices: int
    active_cells: int
    cells_after: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class _Record:
    op: dict
    rows: np.ndarray
    before: tuple[np.ndarray, np.ndarray, np.ndarray]
    after: tuple[np.ndarray, np.ndarray, np.ndarray]
    cells_before: dict[int, Cell]
    cells_after: dict[int, Cell]


@dataclass
class EditSettings:
    """ring : dual-mesh neighbourhood of an edit (None: 1 on dense meshes, 2 on coarse ones,
    coarse meaning fewer than ``coarse_vertices_per_cell`` growth vertices per cell);
    max_steps : step budget of one edit's regrowth. On very coarse meshes (a few dozen vertices
    per cell) a vertex shared by several held cells can flicker forever; the edit is then kept
    when no base is left (counted in ``TessellationEditor.unsettled``), else refused."""

    ring: int | None = None
    coarse_vertices_per_cell: int = 500
    max_steps: int = 5000


class TessellationEditor:
    """Owns the mesh operators, the fields and the cell bookkeeping; applies undoable edits."""

    def __init__(self, context: MeshContext, state: FieldState, cells: dict[int, Cell], backend,
                 settings: EditSettings | None = None, history: list[dict] | None = None,
                 next_id: int | None = None) -> None:
        self.context = context
        self.state = state
        self.cells = cells
        self.backend = backend
        self.settings = settings or EditSettings()
        self.history: list[dict] = list(history or [])
        self._undo: list[_Record] = []
        self._redo: list[_Record] = []
        self._labels: np.ndarray | None = None
        self._version = 0
        self.unsettled = 0
        self.next_id = max(cells, default=-1) + 1 if next_id is None else int(next_id)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_tessellation(cls, tess: Tessellation, backend, settings: EditSettings | None = None) -> "TessellationEditor":
        cells = {i: Cell([int(v)]) for i, v in enumerate(tess.seeds)}
        return cls(tess.context, tess.state.astype(np.float64), cells, backend, settings)

    def _touch(self) -> None:
        """The fields or cells changed: drop cached labels and overlap graph."""
        self._labels = None
        self._version = getattr(self, "_version", 0) + 1

    # ------------------------------------------------------------------ views
    @property
    def n_vertices(self) -> int:
        return self.context.n_input

    @property
    def cell_ids(self) -> list[int]:
        return sorted(self.cells)

    @property
    def id_bound(self) -> int:
        """One more than the largest cell id ever used (ids are never reused)."""
        return max(max(self.cells, default=-1) + 1, int(self.state.ids.max()) + 1, self.next_id)

    def pins(self, cells=None) -> Pins:
        chosen = self.cell_ids if cells is None else sorted(cells)
        v = [p for c in chosen for p in self.cells[c].pins]
        c = [c for c in chosen for _ in self.cells[c].pins]
        return Pins(np.asarray(v, dtype=np.int64), np.asarray(c, dtype=np.int64))

    @property
    def labels(self) -> np.ndarray:
        """(n',) int32 growth-mesh labels, each cell one connected piece (cached)."""
        if self._labels is None:
            pins = self.pins()
            self._labels = topology.connected_labels(self.state.labels(), self.context.edges, pins.vertices,
                                                     pins.cells, self.state.ids, self.state.vals)
        return self._labels

    @property
    def input_labels(self) -> np.ndarray:
        return self.labels[: self.context.n_input]

    def adjacency(self) -> np.ndarray:
        """(k, 2) adjacent cell pairs from the current fields."""
        phi = self.state.to_sparse(self.id_bound)
        return topology.cell_adjacency(phi, self.labels, self.context.faces, self.context.edges)

    def to_tessellation(self, steps: int = 0, seconds: float = 0.0) -> Tessellation:
        """A Tessellation view of the current state (cells renumbered 0..c-1 in id order)."""
        ids = self.cell_ids
        remap = np.full(self.id_bound + 1, -1, dtype=np.int32)
        remap[ids] = np.arange(len(ids), dtype=np.int32)
        st = self.state.copy()
        st.ids = np.where(st.ids >= 0, remap[st.ids], -1).astype(np.int32)
        seeds = np.asarray([self.cells[c].pins[0] for c in ids], dtype=np.int64)
        tess = Tessellation(self.context, seeds, st, steps, seconds, self.backend.name, self.backend.device)
        tess.__dict__["labels"] = np.where(self.labels >= 0, remap[np.maximum(self.labels, 0)], -1).astype(np.int32)
        return tess

    # ------------------------------------------------------------------ checks
    def _check_vertex(self, vertex, what: str = "vertex") -> int:
        if isinstance(vertex, bool) or not isinstance(vertex, (int, np.integer)):
            raise ParameterError(f"{what} must be an integer vertex index, got {vertex!r}")
        if not 0 <= int(vertex) < self.n_vertices:
            raise ParameterError(f"{what} {vertex} is out of range: the mesh has vertices 0..{self.n_vertices - 1}")
        return int(vertex)

    def _cell_list_arg(self, cells, what: str) -> list[int]:
        if isinstance(cells, (str, bytes, dict)) or not hasattr(cells, "__iter__"):
            raise ParameterError(f"{what} must be a list of cell ids, got {cells!r}")
        return list(cells)

    def _check_cell(self, cell, allow_frozen: bool = False) -> int:
        if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or int(cell) not in self.cells:
            raise ParameterError(f"unknown cell {cell!r}; cells are {self._cell_list()}")
        if self.cells[int(cell)].frozen and not allow_frozen:
            raise ParameterError(f"cell {cell} is frozen; unfreeze it first")
        return int(cell)

    def _cell_list(self) -> str:
        ids = self.cell_ids
        return f"{ids[0]}..{ids[-1]} ({len(ids)} cells)" if len(ids) > 8 else str(ids)

    def _covered_cells(self, vertices: np.ndarray, what: str, allow_cover: bool) -> set[int]:
        """Cells whose seeds lie on these vertices (error unless allowed); no frozen cell there."""
        owner = {p: c for c, cell in self.cells.items() for p in cell.pins}
        taken = [int(v) for v in vertices if int(v) in owner]
        if taken and not allow_cover:
            raise ParameterError(f"{what}: vertex {taken[0]} is already the seed of cell {owner[taken[0]]}")
        frozen = self._frozen_at(vertices)
        if frozen:
            raise ParameterError(f"{what} touches frozen cell {frozen[0]}; unfreeze it first or pick other vertices")
        return {owner[v] for v in taken}

    def _frozen_at(self, vertices) -> list[int]:
        """Frozen cells with a nonzero field at any of these vertices (growth-mesh indices)."""
        ids = self.state.ids[np.asarray(vertices, dtype=np.int64)]
        return sorted({int(c) for c in np.unique(ids[ids >= 0]) if int(c) in self.cells and self.cells[int(c)].frozen})

    # ------------------------------------------------------------------ active areas
    def _ring(self) -> int:
        if self.settings.ring is not None:
            return int(self.settings.ring)
        per_cell = len(self.context.vertices) / max(len(self.cells), 1)
        return 2 if per_cell < self.settings.coarse_vertices_per_cell else 1

    def _cells_at(self, vertices: np.ndarray) -> set[int]:
        ids = self.state.ids[vertices]
        return {int(c) for c in np.unique(ids[ids >= 0])}

    def _overlap_graph(self) -> sp.csr_matrix:
        """Cells whose fields overlap at some vertex: (id_bound, id_bound) boolean csr (cached
        until the fields change; every change of the state goes through _touch)."""
        cached = getattr(self, "_overlap", None)
        if cached is not None and cached[0] == self._version:
            return cached[1]
        phi = self.state.to_sparse(self.id_bound)
        phi.data[:] = 1.0
        graph = (phi @ phi.T).tocsr()
        self._overlap = (self._version, graph)
        return graph

    def _expand(self, cells: set[int], ring: int | None = None) -> set[int]:
        ring = self._ring() if ring is None else ring
        graph = self._overlap_graph()
        out = set(cells)
        frontier = set(cells)
        for _ in range(ring):
            nxt = set()
            for c in frontier:
                if c < graph.shape[0]:
                    nxt.update(int(x) for x in graph.indices[graph.indptr[c]:graph.indptr[c + 1]])
            frontier = nxt - out
            out |= nxt
        return {c for c in out if c in self.cells and not self.cells[c].frozen}

    def _support(self, cells: set[int]) -> np.ndarray:
        """(k,) sorted growth-mesh vertices where any of ``cells`` is nonzero."""
        if not cells:
            return np.zeros(0, dtype=np.int64)
        mask = np.isin(self.state.ids, np.fromiter(cells, dtype=np.int64)).any(axis=1)
        return np.flatnonzero(mask)

    def _regrow(self, active_cells: set[int], extra_vertices: np.ndarray, cleared_cells: set[int] = frozenset()) -> np.ndarray:
        """Regrow ``active_cells`` from their pins on their supports (plus extra vertices).

        cleared_cells : cells whose values are handed to the base without regrowing (removed).
        Returns the active vertices (sorted growth-mesh indices) and updates self.state.
        """
        reset = set(active_cells) | set(cleared_cells)
        active = np.union1d(self._support(reset), extra_vertices).astype(np.int64)
        if len(active) == 0:
            return active
        adj = self._adjacency_matrix()
        halo_mask = np.zeros(len(self.context.vertices), dtype=bool)
        halo_mask[active] = True
        halo_mask[adj[active].indices] = True
        sub = np.flatnonzero(halo_mask)
        local = np.full(len(self.context.vertices), -1, dtype=np.int64)
        local[sub] = np.arange(len(sub))
        st = FieldState(self.state.ids[sub].copy(), self.state.vals[sub].copy(), self.state.base[sub].copy())
        inside = np.zeros(len(sub), dtype=bool)
        inside[local[active]] = True
        reset_ids = np.fromiter(reset, dtype=np.int64)
        hit = np.isin(st.ids, reset_ids) & inside[:, None]
        st.base += np.where(hit, st.vals, 0.0).sum(axis=1)
        st.vals[hit] = 0.0
        st.ids[hit] = -1
        compact_slots(st)
        pins = self.pins(active_cells)
        pins = Pins(local[pins.vertices], pins.cells)
        if (pins.vertices < 0).any():
            raise TesseraError("internal: a seed of an active cell lies outside its active area")
        frozen = np.ones(max(self.id_bound, 1), dtype=bool)
        frozen[list(active_cells)] = False
        run = grow_fields(self.backend, self.context.problem.restrict(sub), st, pins, movable=inside,
                          frozen_cells=frozen, steps=self.settings.max_steps)
        res = run.state
        if not run.converged:
            left = float(res.base[inside].max(initial=0.0))
            if left > self.context.params.stall_base:
                per_cell = len(self.context.vertices) / max(len(self.cells), 1)
                raise TesseraError(f"the edit's regrowth did not settle in {self.settings.max_steps} steps "
                                   f"(about {per_cell:.0f} vertices per cell); use fewer cells or a finer mesh")
            self.unsettled += 1  # a few vertices shared by many held cells still flicker
        absorb_trapped_base(res, inside, frozen)
        self.state.ids[active] = res.ids[local[active]]
        self.state.vals[active] = res.vals[local[active]].astype(np.float64)
        self.state.base[active] = res.base[local[active]].astype(np.float64)
        return active

    def _adjacency_matrix(self) -> sp.csr_matrix:
        if not hasattr(self, "_adj"):
            e = self.context.edges
            n = len(self.context.vertices)
            self._adj = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                                      shape=(n, n)).tocsr()
        return self._adj

    # ------------------------------------------------------------------ recording
    def _edit(self, op: dict, action) -> EditReport:
        """Run ``action`` (which changes state rows and cells) as one undoable edit."""
        cells_before = copy.deepcopy(self.cells)
        snapshot = self.state.copy()
        next_id = self.next_id
        t0 = time.perf_counter()
        try:
            active_vertices, active_cells = action()
        except Exception:
            self.state, self.cells, self.next_id = snapshot, cells_before, next_id
            self._touch()
            raise
        ms = (time.perf_counter() - t0) * 1000.0
        rows = np.flatnonzero((snapshot.ids != self.state.ids).any(axis=1) | (snapshot.vals != self.state.vals).any(axis=1)
                              | (snapshot.base != self.state.base))
        rec = _Record(op, rows, (snapshot.ids[rows], snapshot.vals[rows], snapshot.base[rows]),
                      (self.state.ids[rows].copy(), self.state.vals[rows].copy(), self.state.base[rows].copy()),
                      cells_before, copy.deepcopy(self.cells))
        self._undo.append(rec)
        self._redo.clear()
        self.history.append(op)
        self._touch()
        return EditReport(op["op"], round(ms, 3), int(active_vertices), int(active_cells), len(self.cells))

    def _apply_rows(self, rows: np.ndarray, values: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        self.state.ids[rows], self.state.vals[rows], self.state.base[rows] = values
        self._touch()

    def undo(self) -> EditReport:
        if not self._undo:
            raise ParameterError("nothing to undo")
        rec = self._undo.pop()
        self._apply_rows(rec.rows, rec.before)
        self.cells = copy.deepcopy(rec.cells_before)
        self._redo.append(rec)
        self.history.append({"op": "undo"})
        return EditReport("undo", 0.0, len(rec.rows), 0, len(self.cells))

    def redo(self) -> EditReport:
        if not self._redo:
            raise ParameterError("nothing to redo")
        rec = self._redo.pop()
        self._apply_rows(rec.rows, rec.after)
        self.cells = copy.deepcopy(rec.cells_after)
        self._undo.append(rec)
        self.history.append({"op": "redo"})
        return EditReport("redo", 0.0, len(rec.rows), 0, len(self.cells))

    # ------------------------------------------------------------------ primitives
    def _new_id(self) -> int:
        new = self.id_bound
        self.next_id = new + 1
        return new

    def _add_cell_from_pins(self, op: dict, pins: np.ndarray, kind: str) -> EditReport:
        """A new cell held at ``pins``; cells whose seeds it covers (lines, rings, paint) go."""
        pins = np.unique(np.asarray(pins, dtype=np.int64))
        covered = self._covered_cells(pins, op["op"], allow_cover=kind != "seed")
        if covered and len(covered) == len(self.cells):
            raise ParameterError(f"{op['op']} covers the seeds of every cell; nothing would be left but the new cell")

        def action():
            new = self._new_id()
            touched = self._cells_at(pins) | covered
            active = self._expand(touched) - covered
            for c in covered:
                del self.cells[c]
            self.cells[new] = Cell([int(p) for p in pins], kind)
            verts = self._regrow(active | {new}, pins, cleared_cells=covered)
            return len(verts), len(active) + 1

        return self._edit(op, action)

    def insert_seed(self, vertex: int) -> EditReport:
        """A new cell seeded at ``vertex``."""
        v = self._check_vertex(vertex)
        return self._add_cell_from_pins({"op": "insert", "vertex": v}, np.array([v]), "seed")

    def remove_cell(self, cell: int) -> EditReport:
        """Remove a cell; its neighbours grow into the gap."""
        c = self._check_cell(cell)
        if len(self.cells) == 1:
            raise ParameterError("cannot remove the last cell")
        neighbours = self._expand({c}) - {c}
        if not neighbours:
            raise ParameterError(f"every neighbour of cell {c} is frozen, so none could fill its place; unfreeze one")

        def action():
            del self.cells[c]
            verts = self._regrow(neighbours, np.zeros(0, np.int64), cleared_cells={c})
            return len(verts), len(neighbours)

        return self._edit({"op": "remove", "cell": c}, action)

    def move_seed(self, cell: int, vertex: int) -> EditReport:
        """Move a single-seed cell's seed to ``vertex`` (the cell keeps its id)."""
        c = self._check_cell(cell)
        v = self._check_vertex(vertex)
        if self.cells[c].kind != "seed":
            raise ParameterError(f"cell {c} is a {self.cells[c].kind} cell with {len(self.cells[c].pins)} seeds; "
                                 "only single-seed cells can move")
        if v != self.cells[c].pins[0]:
            owner = {p: k for k, cl in self.cells.items() for p in cl.pins if k != c}
            if v in owner:
                raise ParameterError(f"vertex {v} is already the seed of cell {owner[v]}")
            frozen = self._frozen_at([v])
            if frozen:
                raise ParameterError(f"vertex {v} touches frozen cell {frozen[0]}; unfreeze it first")

        def action():
            old = self.cells[c].pins[0]
            touched = self._cells_at(np.array([old, v])) | {c}
            active = self._expand(touched)
            self.cells[c].pins = [v]
            verts = self._regrow(active, np.array([v]))
            return len(verts), len(active)

        return self._edit({"op": "move", "cell": c, "vertex": v}, action)

    def preview_move(self, cell: int, vertex: int) -> tuple[np.ndarray, np.ndarray]:
        """Cheap drag feedback: graph-Voronoi labels of the move's active area, fields untouched.

        Returns (vertices (k,) growth-mesh indices, labels (k,) cell ids) for the area.
        """
        c = self._check_cell(cell)
        v = self._check_vertex(vertex)
        old = self.cells[c].pins[0]
        active = self._expand(self._cells_at(np.array([old, v])) | {c})
        verts = np.union1d(self._support(active), [v])
        pins = self.pins(active)
        if not hasattr(self, "_length_csr"):
            self._length_csr = self._length_graph().tocsr()
        pv = np.where(pins.cells == c, v, pins.vertices) if self.cells[c].kind == "seed" else pins.vertices
        local = np.full(len(self.context.vertices), -1, dtype=np.int64)
        local[verts] = np.arange(len(verts))
        graph = self._length_csr[verts][:, verts]
        keep = local[pv] >= 0
        _, _, src = dijkstra(graph, directed=False, indices=local[pv[keep]], min_only=True, return_predecessors=True)
        owner = np.full(len(verts), -1, dtype=np.int64)
        ok = src >= 0
        lookup = np.full(len(verts), -1, dtype=np.int64)
        lookup[local[pv[keep]]] = pins.cells[keep]
        owner[ok] = lookup[src[ok]]
        return verts, owner

    def _length_graph(self) -> sp.csr_matrix:
        if not hasattr(self, "_lengths"):
            e = self.context.edges
            n = len(self.context.vertices)
            w = np.linalg.norm(self.context.vertices[e[:, 0]] - self.context.vertices[e[:, 1]], axis=1)
            self._lengths = sp.coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                                          shape=(n, n)).tocsr()
        return self._lengths

    def merge(self, cells) -> EditReport:
        """Merge adjacent cells into one (the smallest id); their seeds stay one cell."""
        ids = sorted({self._check_cell(c) for c in self._cell_list_arg(cells, "merge cells")})
        if len(ids) < 2:
            raise ParameterError("merge needs at least two different cells")
        pairs = self.adjacency()
        sub = {(int(a), int(b)) for a, b in pairs if a in ids and b in ids}
        g = sp.coo_matrix((np.ones(len(sub)), ([ids.index(a) for a, _ in sub], [ids.index(b) for _, b in sub])),
                          shape=(len(ids), len(ids)))
        if connected_components(g, directed=False)[0] != 1:
            raise ParameterError(f"cells {ids} do not form one connected group of neighbours; a merged cell must be "
                                 "one piece")
        keep = ids[0]

        def action():
            rows = np.flatnonzero(np.isin(self.state.ids, ids).any(axis=1))
            st = FieldState(self.state.ids[rows].copy(), self.state.vals[rows].copy(), self.state.base[rows].copy())
            st.ids[np.isin(st.ids, ids)] = keep
            merge_duplicate_slots(st)
            self.state.ids[rows], self.state.vals[rows], self.state.base[rows] = st.ids, st.vals, st.base
            pins = [p for c in ids for p in self.cells[c].pins]
            for c in ids[1:]:
                del self.cells[c]
            self.cells[keep] = Cell(pins, "merged")
            return len(rows), len(ids)

        return self._edit({"op": "merge", "cells": ids}, action)

    def freeze(self, cells) -> EditReport:
        """Exclude cells from every active area until unfrozen."""
        return self._set_frozen(cells, True)

    def unfreeze(self, cells) -> EditReport:
        return self._set_frozen(cells, False)

    def _set_frozen(self, cells, frozen: bool) -> EditReport:
        name = "freeze" if frozen else "unfreeze"
        ids = sorted({self._check_cell(c, allow_frozen=True) for c in self._cell_list_arg(cells, f"{name} cells")})

        def action():
            for c in ids:
                self.cells[c].frozen = frozen
            return 0, len(ids)

        return self._edit({"op": name, "cells": ids}, action)

    def _project(self, points, what: str) -> tuple[np.ndarray, np.ndarray]:
        """Nearest input vertex of each point (k, 3) mm, and the distance; error if off surface."""
        if not hasattr(self, "_tree"):
            from scipy.spatial import cKDTree

            self._tree = cKDTree(self.context.input_vertices)
        return nearest_vertices(self._tree, points, what)

    def _tolerance(self) -> float:
        """How far (mm) a picked point may lie off the surface: three mean edge lengths."""
        return 3.0 * self.context.params.target_edge / self.context.scale

    def _path(self, vertices: np.ndarray, closed: bool = False) -> np.ndarray:
        """Connect consecutive vertices by shortest paths on the input mesh. (k,) int."""
        graph = self._length_graph()[: self.n_vertices][:, : self.n_vertices]
        return surface_path(graph, self.context.input_vertices, vertices, closed, self._tolerance())

    def seed_line(self, points) -> EditReport:
        """One cell seeded along a polyline of surface points (k, 3) mm."""
        idx, dist = self._project(points, "seed_line points")
        tol = self._tolerance()
        off = np.flatnonzero(dist > tol)
        if len(off):
            raise ParameterError(f"seed_line point {int(off[0])} is {dist[off[0]]:.2f} mm off the surface "
                                 f"(at most {tol:.2f} mm allowed)")
        path = self._path(idx)
        op = {"op": "seed_line", "points": np.asarray(points, dtype=float).tolist()}
        return self._add_cell_from_pins(op, path, "line")

    def seed_ring(self, center, axis, radius: float) -> EditReport:
        """One cell seeded where the circle (center, axis, radius in mm) meets the surface."""
        try:
            c = np.asarray(center, dtype=np.float64)
            a = np.asarray(axis, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError("seed_ring needs center [x, y, z] and axis [x, y, z] as numbers") from None
        if c.shape != (3,) or a.shape != (3,) or not np.isfinite(np.r_[c, a]).all() or np.linalg.norm(a) == 0:
            raise ParameterError("seed_ring needs center [x, y, z], a non-zero axis [x, y, z] and a radius in mm")
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not np.isfinite(radius) or radius <= 0:
            raise ParameterError(f"seed_ring radius must be > 0 mm, got {radius!r}")
        a = a / np.linalg.norm(a)
        u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(a, u)
        edge = self.context.params.target_edge / self.context.scale
        k = int(np.clip(2 * np.pi * radius / (0.5 * edge), 32, 20000))
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        pts = c + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * w)
        idx, dist = self._project(pts, "seed_ring")
        on = dist <= self._tolerance()
        if not on.any():
            raise ParameterError(f"the ring (radius {radius} mm) does not meet the surface; check center, axis and radius")
        if not on.all():
            breaks = int(np.count_nonzero(on & ~np.roll(on, 1)))
            if breaks > 1:
                raise ParameterError(f"the ring meets the surface in {breaks} separate arcs, which would make a cell in "
                                     "pieces; adjust it or use seed_line for one arc")
            start = int(np.flatnonzero(on & ~np.roll(on, 1))[0])
            order = np.roll(np.arange(k), -start)
            path = self._path(idx[order][on[order]])
        else:
            path = self._path(idx, closed=True)
        op = {"op": "seed_ring", "center": c.tolist(), "axis": np.asarray(axis, float).tolist(), "radius": float(radius)}
        return self._add_cell_from_pins(op, path, "ring")

    def paint(self, vertices) -> EditReport:
        """Painted vertices become one cell, kept as painted (they stay its seeds)."""
        if isinstance(vertices, (str, bytes, dict)) or not hasattr(vertices, "__iter__"):
            raise ParameterError(f"paint vertices must be a list of vertex indices, got {vertices!r}")
        v = np.unique([self._check_vertex(x, "painted vertex") for x in vertices])
        if len(v) == 0:
            raise ParameterError("paint needs at least one vertex")
        graph = self._adjacency_matrix()[v][:, v]
        if connected_components(graph, directed=False)[0] != 1:
            raise ParameterError("painted vertices must form one connected region (a cell is one piece)")
        return self._add_cell_from_pins({"op": "paint", "vertices": v.tolist()}, v, "painted")

    def relax(self, iterations: int = 1, cells=None) -> EditReport:
        """Lloyd relaxation: move seeds to their cells' centroids and regrow (local or global)."""
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
            raise ParameterError(f"relax iterations must be an integer >= 1, got {iterations!r}")
        chosen = self.cell_ids if cells is None else sorted(
            {self._check_cell(c) for c in self._cell_list_arg(cells, "relax cells")})
        movable_cells = [c for c in chosen if self.cells[c].kind == "seed" and not self.cells[c].frozen]
        op = {"op": "relax", "iterations": int(iterations)} | ({} if cells is None else {"cells": chosen})

        def action():
            total_vertices, total_cells = 0, 0
            for _ in range(int(iterations)):
                labels = self.labels
                bound = self.id_bound
                prev = np.zeros(bound, dtype=np.int64)
                for c in self.cells:
                    prev[c] = self.cells[c].pins[0]
                centre = seeding.centroid_seeds(self.context.vertices, self.context.mass, labels, bound, prev,
                                                self.context.n_input)
                owner = {p for c, cl in self.cells.items() for p in cl.pins}
                moved = []
                for c in movable_cells:
                    nv = int(centre[c])
                    if nv != self.cells[c].pins[0] and nv not in owner and not self._frozen_at([nv]):
                        owner.discard(self.cells[c].pins[0])
                        self.cells[c].pins = [nv]
                        owner.add(nv)
                        moved.append(c)
                if not moved:
                    break
                active = self._expand(set(moved)) if cells is not None else {c for c in self.cells if not self.cells[c].frozen}
                verts = self._regrow(active, np.zeros(0, np.int64))
                self._touch()
                total_vertices, total_cells = max(total_vertices, len(verts)), max(total_cells, len(active))
            return total_vertices, total_cells

        return self._edit(op, action)

    # ------------------------------------------------------------------ whole-state operations
    def full_regrowth(self) -> FieldState:
        """The fields grown from scratch from the current seeds (frozen cells included)."""
        st = FieldState.empty(len(self.context.vertices), self.state.slots)
        run = grow_fields(self.backend, self.context.problem, st, self.pins())
        return run.state

    def apply_all(self, ops: list[dict]) -> list[EditReport]:
        """Apply a list of edits as one transaction: if one fails, none is kept.

        The error is an ``EditError`` naming the failing edit's index (``.index``)."""
        if not isinstance(ops, (list, tuple)):
            raise ParameterError(f"edits must be a list of objects, got {type(ops).__name__}")
        saved = (self.state.copy(), copy.deepcopy(self.cells), list(self.history), list(self._undo),
                 list(self._redo), self.next_id, self.unsettled)
        reports = []
        for k, op in enumerate(ops):
            try:
                reports.append(self.apply(op))
            except TesseraError as exc:
                (self.state, self.cells, self.history, self._undo, self._redo, self.next_id,
                 self.unsettled) = saved
                self._touch()
                raise EditError(k, op, exc) from exc
        return reports

    def apply(self, op: dict) -> EditReport:
        """Apply one JSON edit, e.g. {"op": "insert", "vertex": 123} (see ``OPS``)."""
        if not isinstance(op, dict) or "op" not in op:
            raise ParameterError(f"an edit must be an object with an 'op' field, got {op!r}")
        name = op["op"]
        if not isinstance(name, str) or name not in OPS:
            raise ParameterError(f"unknown edit op {name!r}; known: {', '.join(OPS)}")
        fn, fields = OPS[name]
        missing = [f for f in fields if f not in op]
        extra = [f for f in op if f != "op" and f not in fields and f not in OPTIONAL.get(name, ())]
        if missing or extra:
            raise ParameterError(f"edit {name!r} needs fields {list(fields)}"
                                 + (f"; missing {missing}" if missing else "") + (f"; unknown {extra}" if extra else ""))
        kwargs = {f: op[f] for f in op if f != "op"}
        try:
            return fn(self, **kwargs)
        except (TypeError, ValueError, IndexError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(f"edit {name!r}: a field has the wrong type or shape ({exc})") from exc


OPS = {
    "insert": (TessellationEditor.insert_seed, ("vertex",)),
    "remove": (TessellationEditor.remove_cell, ("cell",)),
    "move": (TessellationEditor.move_seed, ("cell", "vertex")),
    "merge": (TessellationEditor.merge, ("cells",)),
    "freeze": (TessellationEditor.freeze, ("cells",)),
    "unfreeze": (TessellationEditor.unfreeze, ("cells",)),
    "seed_line": (TessellationEditor.seed_line, ("points",)),
    "seed_ring": (TessellationEditor.seed_ring, ("center", "axis", "radius")),
    "paint": (TessellationEditor.paint, ("vertices",)),
    "relax": (TessellationEditor.relax, ("iterations",)),
    "undo": (TessellationEditor.undo, ()),
    "redo": (TessellationEditor.redo, ()),
}
OPTIONAL = {"relax": ("cells",)}
