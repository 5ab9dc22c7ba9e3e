"""TessellationEditor: active-area edits, their invariants, undo/redo and bad edits.

Meshes are icospheres (ico4: 2562 vertices, ico5: 10242) and the generated CAD part with sharp
edges (tests/shapes.py, in place of fandisk), with 30 cells. One tessellation per (mesh, backend)
comes from the conftest cache; every test builds fresh editors from it with
``TessellationEditor.from_tessellation`` (which copies the fields).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from conftest import backend, opencl_available, requires_opencl, tessellation

from core.tessellation import topology
from core.editing.editor import Cell, EditReport, EditSettings, TessellationEditor
from core.errors import ParameterError

N_CELLS = 30
BACKENDS = ["numpy", pytest.param("opencl", marks=requires_opencl)]
# The 20-insertion comparison with a full regrowth is the one long test: run it on OpenCL
# (pocl) when there is a device, else on the numpy reference.
FAST_BACKEND = "opencl" if opencl_available() else "numpy"


# ---------------------------------------------------------------------------------------------
# helpers


def editor(model: str = "ico4", backend_name: str = "numpy", cells: int = N_CELLS, **settings) -> TessellationEditor:
    tess = tessellation(model, backend_name, cells)
    return TessellationEditor.from_tessellation(tess, backend(backend_name),
                                                EditSettings(**settings) if settings else None)


def snapshot(ed: TessellationEditor) -> dict:
    return {
        "ids": ed.state.ids.copy(),
        "vals": ed.state.vals.copy(),
        "base": ed.state.base.copy(),
        "cells": {c: asdict(cell) for c, cell in ed.cells.items()},
        "history": [dict(op) for op in ed.history],
        "undo": len(ed._undo),
        "redo": len(ed._redo),
        "labels": ed.labels.copy(),
    }


def assert_same_fields(ed: TessellationEditor, snap: dict) -> None:
    for name in ("ids", "vals", "base"):
        now = getattr(ed.state, name)
        assert now.dtype == snap[name].dtype, name
        assert now.shape == snap[name].shape, name
        assert np.array_equal(now, snap[name]), f"{name} changed at {int((now != snap[name]).reshape(len(now), -1).any(1).sum())} rows"


def assert_unchanged(ed: TessellationEditor, snap: dict) -> None:
    """Bit-identical fields, equal bookkeeping, same history and undo stacks."""
    assert_same_fields(ed, snap)
    assert {c: asdict(cell) for c, cell in ed.cells.items()} == snap["cells"]
    assert ed.history == snap["history"]
    assert (len(ed._undo), len(ed._redo)) == (snap["undo"], snap["redo"])
    assert np.array_equal(ed.labels, snap["labels"])


def assert_valid(ed: TessellationEditor) -> None:
    """Every vertex labelled with a live cell; every live cell one piece; dead ids nowhere."""
    lab = ed.labels
    assert (lab >= 0).all(), f"{int((lab < 0).sum())} vertices unlabelled"
    bound = ed.id_bound
    pieces = topology.cell_components(lab, ed.context.edges, bound)
    live = np.zeros(bound, dtype=bool)
    live[ed.cell_ids] = True
    assert (pieces[live] == 1).all(), f"cells in pieces (or empty): {np.flatnonzero(live & (pieces != 1)).tolist()}"
    dead = np.flatnonzero(~live & (pieces != 0)).tolist()
    assert not dead, f"dead ids still label vertices: {dead}"
    for c, cell in ed.cells.items():
        assert (lab[cell.pins] == c).all(), f"cell {c} does not hold its own pins"


def rows(ed: TessellationEditor, bound: int) -> np.ndarray:
    """Dense (bound, n) field matrix, one row per cell id."""
    return ed.state.to_sparse(bound).toarray()


def seed_vertices(ed: TessellationEditor) -> set[int]:
    return {p for cell in ed.cells.values() for p in cell.pins}


def free_vertex_in(ed: TessellationEditor, cell: int, quantile: float = 0.75, avoid=frozenset()) -> int:
    """An input vertex labelled ``cell``, not a seed, at a quantile of distance from its seed."""
    lab = ed.input_labels
    taken = seed_vertices(ed) | set(avoid)
    cand = np.array([v for v in np.flatnonzero(lab == cell) if v not in taken])
    seed = ed.cells[cell].pins[0]
    d = np.linalg.norm(ed.context.vertices[cand] - ed.context.vertices[seed], axis=1)
    return int(cand[np.argsort(d, kind="stable")[int(quantile * (len(d) - 1))]])


def neighbours_of(ed: TessellationEditor, cell: int) -> list[int]:
    adj = ed.adjacency()
    return sorted({int(b) for a, b in adj if a == cell} | {int(a) for a, b in adj if b == cell})


def input_graph(ed: TessellationEditor) -> sp.csr_matrix:
    e = ed.context.input_edges
    n = ed.n_vertices
    w = np.linalg.norm(ed.context.input_vertices[e[:, 0]] - ed.context.input_vertices[e[:, 1]], axis=1)
    return sp.coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()


def induced_components(graph: sp.csr_matrix, vertices) -> int:
    v = np.asarray(sorted(vertices))
    return connected_components(graph[v][:, v], directed=False)[0]


def expected_ring(ed: TessellationEditor) -> int:
    """The editor's documented default: 2 on coarse meshes (< 500 growth vertices per cell), else 1."""
    if ed.settings.ring is not None:
        return ed.settings.ring
    return 2 if len(ed.context.vertices) / len(ed.cells) < 500 else 1


def active_cells_at(ed: TessellationEditor, vertices) -> set[int]:
    """Re-derived from the module doc: cells nonzero at the vertices plus their ring-th
    neighbourhood among cells whose fields overlap, frozen cells excluded."""
    ids = ed.state.ids[np.asarray(vertices)]
    return expand_cells(ed, {int(c) for c in ids[ids >= 0]})


def expand_cells(ed: TessellationEditor, start: set[int]) -> set[int]:
    """``start`` plus its ring-th neighbourhood in the field-overlap graph, frozen cells excluded."""
    phi = ed.state.to_sparse(ed.id_bound)
    b = (phi != 0).astype(np.float64)
    overlap = (b @ b.T).tocsr()
    out, frontier = set(start), set(start)
    for _ in range(expected_ring(ed)):
        nxt = set()
        for c in frontier:
            nxt.update(int(x) for x in overlap.indices[overlap.indptr[c]:overlap.indptr[c + 1]])
        frontier = nxt - out
        out |= nxt
    return {c for c in out if c in ed.cells and not ed.cells[c].frozen}


def support(ed: TessellationEditor, cells: set[int]) -> np.ndarray:
    return np.flatnonzero(np.isin(ed.state.ids, sorted(cells)).any(axis=1))


def cv(ed: TessellationEditor) -> float:
    areas = topology.cell_areas(ed.labels, ed.context.mass, ed.id_bound)[ed.cell_ids]
    return float(areas.std() / areas.mean())


def reference_labels(ed: TessellationEditor) -> np.ndarray:
    """Labels of a full regrowth from the editor's seeds, made connected like editor.labels."""
    st = ed.full_regrowth()
    pins = ed.pins()
    return topology.connected_labels(st.labels(), ed.context.edges, pins.vertices, pins.cells, st.ids, st.vals)


# ---------------------------------------------------------------------------------------------
# cells outside the active area keep exactly their values


@pytest.mark.parametrize("ring", [None, 1])
@pytest.mark.parametrize("backend_name", BACKENDS)
def test_insert_keeps_cells_outside_active_area(backend_name, ring):
    ed = editor("ico5", backend_name, **({} if ring is None else {"ring": ring}))
    rng = np.random.default_rng(7)
    v = int(rng.choice(sorted(set(range(ed.n_vertices)) - seed_vertices(ed))))
    bound = ed.id_bound
    active = active_cells_at(ed, [v])
    outside = [c for c in ed.cell_ids if c not in active]
    assert len(outside) >= 3, "the edit touches nearly every cell; the test would say nothing"
    before = snapshot(ed)
    phi0 = rows(ed, bound + 1)
    allowed = np.union1d(support(ed, active), [v])

    rep = ed.insert_seed(v)

    new = bound
    assert new in ed.cells and ed.cells[new].pins == [v]
    assert rep.active_cells == len(active) + 1
    phi1 = rows(ed, bound + 1)
    for c in outside:
        assert np.array_equal(phi0[c], phi1[c]), f"cell {c} outside the active area changed"
    # rows touched are inside the active vertices
    changed = np.flatnonzero((before["ids"] != ed.state.ids).any(axis=1) | (before["vals"] != ed.state.vals).any(axis=1)
                             | (before["base"] != ed.state.base))
    assert len(changed) > 0
    assert np.isin(changed, allowed).all(), "vertices outside the active cells' supports changed"
    assert rep.active_vertices >= len(changed)
    # vertex view: no active cell in a vertex's slots before or after -> its row is bit-identical
    act_ids = sorted(active | {new})
    quiet = ~np.isin(before["ids"], act_ids).any(axis=1) & ~np.isin(ed.state.ids, act_ids).any(axis=1)
    assert quiet.sum() > 0
    assert np.array_equal(before["ids"][quiet], ed.state.ids[quiet])
    assert np.array_equal(before["vals"][quiet], ed.state.vals[quiet])
    assert np.array_equal(before["base"][quiet], ed.state.base[quiet])
    assert_valid(ed)


@pytest.mark.parametrize("op", ["remove", "move"])
def test_remove_and_move_keep_cells_outside_active_area(op):
    ed = editor("ico5", "numpy", ring=1)
    bound = ed.id_bound
    c = 11
    phi0 = rows(ed, bound)
    if op == "remove":
        active = expand_cells(ed, {c}) - {c}
        ed.remove_cell(c)
    else:
        v = free_vertex_in(ed, c)
        active = active_cells_at(ed, [ed.cells[c].pins[0], v]) | {c}
        ed.move_seed(c, v)
        assert ed.cells[c].pins == [v]
    outside = [k for k in ed.cell_ids if k not in active]
    assert len(outside) >= 5
    phi1 = rows(ed, bound)
    for k in outside:
        assert np.array_equal(phi0[k], phi1[k]), f"cell {k} outside the active area changed"
    if op == "remove":
        assert c not in ed.cells and not phi1[c].any()
    assert_valid(ed)


# ---------------------------------------------------------------------------------------------
# frozen and merged cells


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_frozen_cells_never_change(backend_name):
    ed = editor("ico4", backend_name)
    a = 4
    b = neighbours_of(ed, a)[0]
    ed.freeze([a, b])
    assert ed.cells[a].frozen and ed.cells[b].frozen
    bound = ed.id_bound
    phi0 = rows(ed, bound + 8)
    pins0 = (list(ed.cells[a].pins), list(ed.cells[b].pins))
    around = [c for c in sorted(set(neighbours_of(ed, a)) | set(neighbours_of(ed, b))) if c not in (a, b)]
    assert len(around) >= 5
    band = set(support(ed, {a, b}).tolist())  # new seeds off the frozen fields (see the xfail below)

    ed.relax(1)
    ed.insert_seed(free_vertex_in(ed, around[0], 0.9, avoid=band))
    ed.remove_cell(around[1])
    ed.move_seed(around[2], free_vertex_in(ed, around[2], 0.9, avoid=band))
    ed.insert_seed(free_vertex_in(ed, around[3], 0.5, avoid=band))
    ed.remove_cell(around[4])

    assert len(ed.history) == 7
    phi1 = rows(ed, bound + 8)
    for c in (a, b):
        assert np.array_equal(phi0[c], phi1[c]), f"frozen cell {c} changed"
        assert ed.cells[c].frozen
    assert (list(ed.cells[a].pins), list(ed.cells[b].pins)) == pins0
    assert_valid(ed)


def _seed_into_band(ed, frozen):
    """A non-seed vertex where the frozen cell has a field but another cell is the label."""
    lab = ed.input_labels
    return next(v for v in range(ed.n_vertices)
                if (ed.state.ids[v] == frozen).any() and lab[v] != frozen and v not in seed_vertices(ed))


SEED_ON_FROZEN_BAND = {
    "insert": (6, lambda ed: ed.insert_seed(_seed_into_band(ed, 6))),
    "move": (6, lambda ed: ed.move_seed(int(ed.input_labels[_seed_into_band(ed, 6)]), _seed_into_band(ed, 6))),
    "paint": (6, lambda ed: ed.paint([_seed_into_band(ed, 6)])),
    "relax": (6, lambda ed: ed.relax(1)),  # with cells 5 and 6 frozen, cell 23's centroid lands on 6's band
}


@pytest.mark.parametrize("case", sorted(SEED_ON_FROZEN_BAND))
def test_seed_on_frozen_band_leaves_frozen_cell_alone(case):
    frozen, fn = SEED_ON_FROZEN_BAND[case]
    ed = editor("ico4", "numpy")
    ed.freeze([5, 6] if case == "relax" else [frozen])
    bound = ed.id_bound
    phi0 = rows(ed, bound + 1)
    before = snapshot(ed)
    try:
        fn(ed)
    except ParameterError:
        assert_unchanged(ed, before)  # refusing the edit is a fine answer
        return
    assert np.array_equal(phi0[frozen], rows(ed, bound + 1)[frozen]), "frozen cell changed"


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_merged_cells_stay_one_cell(backend_name):
    ed = editor("ico4", backend_name)
    a = 6
    b = neighbours_of(ed, a)[0]
    keep, gone = min(a, b), max(a, b)
    seeds_ab = {ed.cells[a].pins[0], ed.cells[b].pins[0]}
    area0 = topology.cell_areas(ed.labels, ed.context.mass, ed.id_bound)[[a, b]].sum()
    rep = ed.merge([a, b])
    assert rep.cells_after == N_CELLS - 1
    area1 = topology.cell_areas(ed.labels, ed.context.mass, ed.id_bound)[keep]
    assert area1 == pytest.approx(area0, rel=0.02)

    def check():
        assert keep in ed.cells and gone not in ed.cells
        assert ed.cells[keep].kind == "merged"
        assert set(ed.cells[keep].pins) == seeds_ab
        assert not (ed.state.ids == gone).any(), "the merged-away id is back in the fields"
        assert_valid(ed)

    check()
    around = [c for c in neighbours_of(ed, keep)]
    assert len(around) >= 3
    ed.insert_seed(free_vertex_in(ed, around[0], 0.9))
    check()
    ed.remove_cell(around[1])
    check()
    ed.relax(1)
    check()
    ed.move_seed(around[2], free_vertex_in(ed, around[2], 0.9))
    check()
    with pytest.raises(ParameterError, match="only single-seed cells can move"):
        ed.move_seed(keep, free_vertex_in(ed, keep))


# ---------------------------------------------------------------------------------------------
# every op: valid result, undo bit-identical, redo identical


def _line_points(ed):
    a = 3
    b = neighbours_of(ed, a)[0]
    p = ed.context.input_vertices
    return [p[free_vertex_in(ed, a, 0.5)].tolist(), p[free_vertex_in(ed, b, 0.5)].tolist()]


def _patch(ed, centre_cell=9, rings=2):
    """A connected seed-free patch of input vertices: a k-ring around a vertex of a cell."""
    g = input_graph(ed)
    v = free_vertex_in(ed, centre_cell, 0.5)
    patch = {v}
    for _ in range(rings):
        patch |= {int(x) for u in patch for x in g.indices[g.indptr[u]:g.indptr[u + 1]]}
    patch -= seed_vertices(ed)
    assert induced_components(g, patch) == 1
    return sorted(patch)


OPS = {
    "insert": lambda ed: {"op": "insert", "vertex": free_vertex_in(ed, 2)},
    "remove": lambda ed: {"op": "remove", "cell": 5},
    "move": lambda ed: {"op": "move", "cell": 7, "vertex": free_vertex_in(ed, 7)},
    "merge": lambda ed: {"op": "merge", "cells": [8, neighbours_of(ed, 8)[0]]},
    "freeze": lambda ed: {"op": "freeze", "cells": [1, 2]},
    "unfreeze": lambda ed: (ed.freeze([1]), {"op": "unfreeze", "cells": [1]})[1],
    "seed_line": lambda ed: {"op": "seed_line", "points": _line_points(ed)},
    "seed_ring": lambda ed: {"op": "seed_ring", "center": [0, 0, 0], "axis": [0, 0, 1], "radius": 50.0},
    "paint": lambda ed: {"op": "paint", "vertices": _patch(ed)},
    "relax": lambda ed: {"op": "relax", "iterations": 1},
    "relax_local": lambda ed: {"op": "relax", "iterations": 1, "cells": [12]},
}


@pytest.mark.parametrize("name", sorted(OPS))
@pytest.mark.parametrize("backend_name", BACKENDS)
def test_edit_valid_and_undo_redo_bit_identical(backend_name, name):
    ed = editor("ico4", backend_name)
    op = OPS[name](ed)
    before = snapshot(ed)
    rep = ed.apply(op)
    assert isinstance(rep, EditReport) and rep.op == op["op"]
    assert rep.cells_after == len(ed.cells) and rep.ms >= 0
    assert len(ed.history) == len(before["history"]) + 1 and ed.history[-1]["op"] == op["op"]
    assert_valid(ed)
    after = snapshot(ed)
    if name not in ("freeze", "unfreeze"):
        assert not all(np.array_equal(after[k], before[k]) for k in ("ids", "vals", "base")), "the edit changed nothing"
    else:
        assert after["cells"] != before["cells"]

    ed.undo()
    assert_same_fields(ed, before)
    assert {c: asdict(cell) for c, cell in ed.cells.items()} == before["cells"]
    assert np.array_equal(ed.labels, before["labels"])
    assert_valid(ed)

    ed.redo()
    assert_same_fields(ed, after)
    assert {c: asdict(cell) for c, cell in ed.cells.items()} == after["cells"]
    assert np.array_equal(ed.labels, after["labels"])


def test_undo_redo_chain_and_redo_cleared_by_new_edit():
    ed = editor("ico4", "numpy")
    s0 = snapshot(ed)
    ed.insert_seed(free_vertex_in(ed, 2))
    s1 = snapshot(ed)
    ed.remove_cell(5)
    s2 = snapshot(ed)
    ed.move_seed(7, free_vertex_in(ed, 7))
    for s in (s2, s1, s0):
        ed.undo()
        assert_same_fields(ed, s)
    with pytest.raises(ParameterError, match="nothing to undo"):
        ed.undo()
    ed.redo()
    ed.redo()
    assert_same_fields(ed, s2)
    ed.insert_seed(free_vertex_in(ed, 3))
    with pytest.raises(ParameterError, match="nothing to redo"):
        ed.redo()
    assert_valid(ed)


def test_cell_keeps_its_id_when_it_moves_and_ids_of_others_stay():
    ed = editor("ico4", "numpy")
    seed7 = ed.cells[7].pins[0]
    ed.remove_cell(3)
    ed.insert_seed(free_vertex_in(ed, 2))
    assert 3 not in ed.cells and N_CELLS in ed.cells
    assert sorted(ed.cells) == [k for k in range(N_CELLS + 1) if k != 3]
    v = free_vertex_in(ed, 7)
    ed.move_seed(7, v)
    assert ed.cells[7].pins == [v] and v != seed7
    assert_valid(ed)


@pytest.mark.parametrize("how", ["remove", "merge"])
def test_removed_highest_id_is_not_reused(how):
    ed = editor("ico4", "numpy")
    top = N_CELLS - 1
    if how == "remove":
        ed.remove_cell(top)
    else:
        ed.merge([neighbours_of(ed, top)[0], top])
    assert top not in ed.cells
    ed.insert_seed(free_vertex_in(ed, 2))
    assert top not in ed.cells, f"the new cell took the id {top} of a cell that was {how}d"


def test_apply_matches_direct_calls():
    a, b = editor("ico4", "numpy"), editor("ico4", "numpy")
    v = free_vertex_in(a, 2)
    a.apply({"op": "insert", "vertex": v})
    b.insert_seed(v)
    w = free_vertex_in(a, 7)
    a.apply({"op": "move", "cell": 7, "vertex": w})
    b.move_seed(7, w)
    a.apply({"op": "undo"})
    b.undo()
    assert_same_fields(a, snapshot(b))
    assert a.history == b.history
    assert a.history[0] == {"op": "insert", "vertex": v}


# ---------------------------------------------------------------------------------------------
# local edits agree with a full regrowth


@pytest.mark.parametrize("model", ["ico5", "cad-part"])
def test_random_insertions_agree_with_full_regrowth(model, record_property):
    ed = editor(model, FAST_BACKEND)
    rng = np.random.default_rng(2024)
    inserted = 0
    while inserted < 20:
        v = int(rng.integers(ed.n_vertices))
        if v in seed_vertices(ed):
            continue
        ed.insert_seed(v)
        inserted += 1
        assert (ed.labels >= 0).all()
    assert len(ed.cells) == N_CELLS + 20
    assert_valid(ed)
    state0 = snapshot(ed)
    ref = reference_labels(ed)
    assert_same_fields(ed, state0)  # full_regrowth leaves the editor alone
    agree = float(np.mean(ed.labels == ref))
    record_property("agreement", agree)
    print(f"{model} on {FAST_BACKEND}: labels agree with a full regrowth on {agree:.4%} of vertices")
    assert agree >= 0.97
    pieces = topology.cell_components(ref, ed.context.edges, ed.id_bound)
    assert (pieces[ed.cell_ids] == 1).all()


# ---------------------------------------------------------------------------------------------
# bad edits raise ParameterError and change nothing


def _non_adjacent(ed):
    adj = {tuple(p) for p in ed.adjacency().tolist()}
    for b in ed.cell_ids[1:]:
        if (0, b) not in adj:
            return [0, b]
    raise AssertionError("cell 0 touches every cell")


def _disconnected_paint(ed):
    v = free_vertex_in(ed, 2)
    far = int(np.argmax(np.linalg.norm(ed.context.input_vertices - ed.context.input_vertices[v], axis=1)))
    return [v, far]


FROZEN = 10  # frozen in every bad-edit editor

BAD_EDITS = {
    "vertex out of range": (lambda ed: ed.insert_seed(ed.n_vertices), "out of range"),
    "vertex negative": (lambda ed: ed.insert_seed(-1), "out of range"),
    "vertex float": (lambda ed: ed.insert_seed(3.0), "integer"),
    "vertex string": (lambda ed: ed.insert_seed("3"), "integer"),
    "vertex bool": (lambda ed: ed.insert_seed(True), "integer"),
    "move vertex out of range": (lambda ed: ed.move_seed(3, 10**7), "out of range"),
    "unknown cell remove": (lambda ed: ed.remove_cell(999), "unknown cell 999"),
    "unknown cell move": (lambda ed: ed.move_seed(999, 5), "unknown cell"),
    "unknown cell merge": (lambda ed: ed.merge([0, 999]), "unknown cell"),
    "unknown cell freeze": (lambda ed: ed.freeze([999]), "unknown cell"),
    "unknown cell relax": (lambda ed: ed.relax(1, cells=[999]), "unknown cell"),
    "cell as string": (lambda ed: ed.remove_cell("0"), "unknown cell"),
    "frozen remove": (lambda ed: ed.remove_cell(FROZEN), "frozen"),
    "frozen move": (lambda ed: ed.move_seed(FROZEN, free_vertex_in(ed, FROZEN)), "frozen"),
    "frozen merge": (lambda ed: ed.merge([FROZEN, neighbours_of(ed, FROZEN)[0]]), "frozen"),
    "insert into frozen cell": (lambda ed: ed.insert_seed(free_vertex_in(ed, FROZEN)), "frozen"),
    "move into frozen cell": (lambda ed: ed.move_seed(neighbours_of(ed, FROZEN)[0], free_vertex_in(ed, FROZEN)),
                              "frozen"),
    "merge non-adjacent": (lambda ed: ed.merge(_non_adjacent(ed)), "neighbours"),
    "merge one cell": (lambda ed: ed.merge([3, 3]), "at least two"),
    "seed line off surface": (lambda ed: ed.seed_line([[50.0, 0, 0], [0, 50.0, 0], [1050.0, 0, 0]]),
                              "off the surface"),
    "seed line not points": (lambda ed: ed.seed_line([[1.0, 2.0]]), r"\[x, y, z\]"),
    "seed ring too large": (lambda ed: ed.seed_ring([0, 0, 0], [0, 0, 1], 500.0), "does not meet the surface"),
    "seed ring too small": (lambda ed: ed.seed_ring([0, 0, 0], [0, 0, 1], 1.0), "does not meet the surface"),
    "seed ring zero axis": (lambda ed: ed.seed_ring([0, 0, 0], [0, 0, 0], 50.0), "axis"),
    "seed ring negative radius": (lambda ed: ed.seed_ring([0, 0, 0], [0, 0, 1], -5.0), "radius"),
    "paint disconnected": (lambda ed: ed.paint(_disconnected_paint(ed)), "one connected region"),
    "paint nothing": (lambda ed: ed.paint([]), "at least one vertex"),
    "paint bad vertex": (lambda ed: ed.paint([0, ed.n_vertices]), "out of range"),
    "insert at a seed": (lambda ed: ed.insert_seed(ed.cells[4].pins[0]), "already the seed of cell 4"),
    "move onto another seed": (lambda ed: ed.move_seed(3, ed.cells[4].pins[0]), "already the seed of cell 4"),
    "relax zero iterations": (lambda ed: ed.relax(0), "iterations"),
    "apply unknown op": (lambda ed: ed.apply({"op": "explode", "cell": 1}), "unknown edit op 'explode'"),
    "apply missing field": (lambda ed: ed.apply({"op": "move", "cell": 1}), r"missing \['vertex'\]"),
    "apply extra field": (lambda ed: ed.apply({"op": "insert", "vertex": 5, "cell": 2}), r"unknown \['cell'\]"),
    "apply no op": (lambda ed: ed.apply({"vertex": 5}), "'op' field"),
    "apply not a dict": (lambda ed: ed.apply(["insert", 5]), "'op' field"),
    "nothing to undo": (lambda ed: ed.undo(), "nothing to undo"),
    "nothing to redo": (lambda ed: ed.redo(), "nothing to redo"),
}

_TYPE_BUG = ("BUG: a field of the wrong JSON type escapes as TypeError/ValueError instead of ParameterError "
             "(core/editing/editor.py: merge/freeze/unfreeze/relax/paint iterate the argument unchecked; seed_line/"
             "seed_ring call np.asarray(..., float) unchecked; apply() uses op['op'] as a dict key unchecked)")
BAD_TYPES = {
    "merge cells not a list": lambda ed: ed.apply({"op": "merge", "cells": 5}),
    "freeze cells not a list": lambda ed: ed.apply({"op": "freeze", "cells": 7}),
    "relax cells not a list": lambda ed: ed.apply({"op": "relax", "iterations": 1, "cells": 5}),
    "paint vertices not a list": lambda ed: ed.apply({"op": "paint", "vertices": 5}),
    "seed line points a string": lambda ed: ed.apply({"op": "seed_line", "points": "abc"}),
    "seed ring center a string": lambda ed: ed.apply({"op": "seed_ring", "center": "x", "axis": [0, 0, 1],
                                                      "radius": 50}),
    "op name a list": lambda ed: ed.apply({"op": ["insert"], "vertex": 1}),
}


@pytest.fixture(scope="module")
def frozen_base():
    """A numpy ico4 editor with cell FROZEN frozen and one edit to undo (a fresh copy per test)."""
    ed = editor("ico4", "numpy")
    ed.freeze([FROZEN])
    return ed


def _copy(ed: TessellationEditor) -> TessellationEditor:
    cells = {c: Cell(list(x.pins), x.kind, x.frozen) for c, x in ed.cells.items()}
    out = TessellationEditor(ed.context, ed.state.copy(), cells,
                             ed.backend, EditSettings(**asdict(ed.settings)), list(ed.history))
    out._undo = list(ed._undo)
    return out


@pytest.mark.parametrize("case", sorted(BAD_EDITS))
def test_bad_edit_raises_and_changes_nothing(frozen_base, case):
    ed = _copy(frozen_base)
    if case == "nothing to undo":
        ed._undo = []
    fn, message = BAD_EDITS[case]
    before = snapshot(ed)
    with pytest.raises(ParameterError, match=message):
        fn(ed)
    assert_unchanged(ed, before)


@pytest.mark.parametrize("case", sorted(BAD_TYPES))
def test_bad_field_type_raises_parameter_error(frozen_base, case):
    ed = _copy(frozen_base)
    before = snapshot(ed)
    with pytest.raises(ParameterError):
        BAD_TYPES[case](ed)
    assert_unchanged(ed, before)


def test_remove_last_cell_refused():
    ed = editor("ico3", "numpy", cells=2)
    ed.remove_cell(1)
    assert list(ed.cells) == [0]
    assert_valid(ed)
    before = snapshot(ed)
    with pytest.raises(ParameterError, match="last cell"):
        ed.remove_cell(0)
    assert_unchanged(ed, before)


def test_remove_with_all_neighbours_frozen_refused():
    ed = editor("ico4", "numpy")
    c = 3
    ed.freeze([k for k in ed.cell_ids if k != c])
    before = snapshot(ed)
    with pytest.raises(ParameterError, match="frozen"):
        ed.remove_cell(c)
    assert_unchanged(ed, before)


# ---------------------------------------------------------------------------------------------
# seed line, seed ring, paint


def test_seed_line_cell_holds_the_path():
    ed = editor("ico4", "numpy")
    pts = np.asarray(_line_points(ed) + [ed.context.input_vertices[free_vertex_in(ed, 14, 0.5)].tolist()])
    ends = [int(np.argmin(np.linalg.norm(ed.context.input_vertices - p, axis=1))) for p in pts]
    bound = ed.id_bound
    before = set(ed.cells)
    rep = ed.seed_line(pts.tolist())
    new = bound
    assert set(ed.cells) - before == {new}
    cell = ed.cells[new]
    assert cell.kind == "line" and rep.cells_after == len(ed.cells)
    pins = np.asarray(cell.pins)
    assert set(ends) <= set(pins.tolist())
    g = input_graph(ed)
    assert induced_components(g, pins) == 1
    # the pins contain a shortest surface path between consecutive points
    sub = np.sort(pins)
    local = {int(v): i for i, v in enumerate(sub)}
    dist_sub = dijkstra(g[sub][:, sub], directed=False, indices=[local[e] for e in ends[:-1]])
    dist_all = dijkstra(g, directed=False, indices=ends[:-1])
    for k in range(len(ends) - 1):
        assert dist_sub[k, local[ends[k + 1]]] == pytest.approx(dist_all[k, ends[k + 1]], rel=1e-9)
    assert len(pins) >= 3
    assert (ed.labels[pins] == new).all(), "the line's cell does not cover the line"
    assert_valid(ed)


def test_seed_ring_at_equator_is_one_closed_loop_cell():
    ed = editor("ico4", "numpy")
    bound = ed.id_bound
    before = set(ed.cells)
    ed.seed_ring([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 50.0)
    added = set(ed.cells) - before
    assert added == {bound}, "expected exactly one new cell"
    cell = ed.cells[bound]
    assert cell.kind == "ring"
    pins = np.asarray(sorted(cell.pins))
    x = ed.context.input_vertices
    edge = np.mean(np.linalg.norm(x[ed.context.input_edges[:, 0]] - x[ed.context.input_edges[:, 1]], axis=1))
    assert (np.abs(x[pins, 2]) <= edge).all(), "ring pins far from the equator"
    g = input_graph(ed)
    assert induced_components(g, pins) == 1
    sub = (g[pins][:, pins] > 0).astype(int)
    assert (np.asarray(sub.sum(axis=1)).ravel() >= 2).all(), "an open end in the ring"
    # a closed loop separates the north pole from the south pole
    rest = np.setdiff1d(np.arange(ed.n_vertices), pins)
    _, comp = connected_components(g[rest][:, rest], directed=False)
    north, south = int(np.argmax(x[rest, 2])), int(np.argmin(x[rest, 2]))
    assert comp[north] != comp[south]
    angles = np.sort(np.arctan2(x[pins, 1], x[pins, 0]))
    assert np.max(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) < 0.3
    assert (ed.labels[pins] == bound).all()
    assert_valid(ed)


def test_paint_keeps_its_vertices_through_later_edits():
    ed = editor("ico4", "numpy")
    patch = _patch(ed, 9, 2)
    bound = ed.id_bound
    ed.paint(patch)
    new = bound
    assert ed.cells[new].kind == "painted" and sorted(ed.cells[new].pins) == patch
    assert (ed.labels[patch] == new).all()
    # an insert far away, then one right beside the patch
    x = ed.context.input_vertices
    far = [v for v in np.argsort(-np.linalg.norm(x - x[patch[0]], axis=1)) if v not in seed_vertices(ed)][0]
    ed.insert_seed(int(far))
    assert (ed.labels[patch] == new).all()
    g = input_graph(ed)
    ring1 = {int(u) for p in patch for u in g.indices[g.indptr[p]:g.indptr[p + 1]]}
    rim = sorted(ring1 - set(patch) - seed_vertices(ed))
    ed.insert_seed(rim[0])
    assert (ed.labels[patch] == new).all()
    assert sorted(ed.cells[new].pins) == patch
    assert_valid(ed)


# ---------------------------------------------------------------------------------------------
# relax


def test_global_relax_reduces_area_variation():
    ed = editor("ico5", "numpy")
    cv0 = cv(ed)
    rep = ed.relax(2)
    cv1 = cv(ed)
    print(f"area CV {cv0:.3f} -> {cv1:.3f} after relax(2)")
    assert cv1 < 0.8 * cv0
    assert rep.cells_after == N_CELLS and len(ed.cells) == N_CELLS
    assert_valid(ed)


@pytest.mark.parametrize("ring", [None, 1])
def test_local_relax_changes_only_its_active_area(ring):
    ed = editor("ico5", "numpy", **({} if ring is None else {"ring": ring}))
    c = 13
    bound = ed.id_bound
    pins0 = {k: list(x.pins) for k, x in ed.cells.items()}
    active = expand_cells(ed, {c})  # the moved cell and its neighbourhood
    phi0 = rows(ed, bound)
    ed.relax(1, cells=[c])
    assert ed.cells[c].pins != pins0[c], "the chosen cell did not move; pick another"
    assert {k: x.pins for k, x in ed.cells.items() if k != c} == {k: p for k, p in pins0.items() if k != c}
    phi1 = rows(ed, bound)
    outside = [k for k in ed.cell_ids if k not in active]
    assert len(outside) >= 5
    for k in outside:
        assert np.array_equal(phi0[k], phi1[k]), f"cell {k} outside the local relax changed"
    assert any(not np.array_equal(phi0[k], phi1[k]) for k in active - {c})
    assert ed.history[-1] == {"op": "relax", "iterations": 1, "cells": [c]}
    assert_valid(ed)


# ---------------------------------------------------------------------------------------------
# preview


def test_preview_move_changes_nothing_and_agrees_with_the_move():
    ed = editor("ico5", "numpy")
    c = 4
    v = free_vertex_in(ed, c)
    ed.preview_move(c, v)  # warm the graph caches
    before = snapshot(ed)
    verts, labels = ed.preview_move(c, v)
    assert_unchanged(ed, before)
    assert verts.shape == labels.shape and len(verts) > 0
    assert np.all(np.diff(verts) > 0) and verts.min() >= 0 and verts.max() < len(ed.context.vertices)
    assert set(np.unique(labels).tolist()) <= set(ed.cells)
    assert labels[np.searchsorted(verts, v)] == c
    ed.move_seed(c, v)
    agree = float(np.mean(ed.labels[verts] == labels))
    assert agree >= 0.8, agree
    with pytest.raises(ParameterError):
        ed.preview_move(999, v)


def test_full_regrowth_matches_initial_tessellation():
    tess = tessellation("ico4", "numpy", N_CELLS)
    ed = editor("ico4", "numpy")
    before = snapshot(ed)
    st = ed.full_regrowth()
    assert_unchanged(ed, before)
    assert np.array_equal(st.labels(), tess.state.labels())


# ---------------------------------------------------------------------------------------------
# a local regrowth that never converges


def _deterministic_largest_eigenvalue(L, mass):
    """core.mesh.operators.largest_eigenvalue with this test's own fixed ARPACK start vector."""
    from scipy.sparse.linalg import eigsh

    s = 1.0 / np.sqrt(mass)
    A = sp.diags(s) @ L @ sp.diags(s)
    return float(eigsh(A, k=1, which="LA", tol=1e-3, maxiter=5000, v0=np.ones(A.shape[0]),
                       return_eigenvectors=False)[0])


def test_insert_after_merge_freeze_line_remove_converges(monkeypatch):
    """Regression: at HEAD 51477d8 this insert failed with 'field growth did not converge in 20000
    steps' on both backends. At one vertex whose K=4 slots are all taken, two by held cells (23 and
    24, outside the area), the base flipped between ~6e-4 and 0 every step: max base < stall_base but
    StepStats.change stayed ~6e-4 > change_tol. dt is pinned here by this module's own fixed eigsh
    start (at that HEAD the core one was random), so the case stays the same whatever core picks."""
    import core.mesh.operators
    from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate
    from core.mesh.models import icosphere

    monkeypatch.setattr(core.mesh.operators, "largest_eigenvalue", _deterministic_largest_eigenvalue)
    ctx = MeshContext(*icosphere(4))
    be = backend(FAST_BACKEND)
    tess = tessellate(ctx, TessellationOptions(cells=N_CELLS, seed=0), backend=be)
    ed = TessellationEditor.from_tessellation(tess, be)
    ed.merge([0, 6])
    ed.freeze([9])
    p = ed.context.input_vertices

    def middle(cell):
        taken = seed_vertices(ed)
        cand = [v for v in np.flatnonzero(ed.input_labels == cell) if v not in taken]
        return int(cand[len(cand) // 2])

    ed.seed_line([p[middle(12)].tolist(), p[middle(14)].tolist()])
    ed.remove_cell(17)
    assert 916 not in seed_vertices(ed) and ed.input_labels[916] == 3
    ed.insert_seed(916)
    assert_valid(ed)
