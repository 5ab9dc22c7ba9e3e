"""Repair on intake (core.mesh.repair, core.mesh.intake) and local adaptation of a decomposition (core.decomposition.adapt)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from core.errors import MeshError, Misfit
from core.mesh.intake import from_arrays, load_mesh, rescale
from core.mesh.repair import SPLIT_SHIFT


def edge_uses(faces: np.ndarray) -> np.ndarray:
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


def kinds(mesh) -> dict:
    return {r["kind"]: r["count"] for r in mesh.report.repairs}


BOOK_V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, -10, 0], [0, 0, 10]], dtype=float)
BOOK_F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three faces on edge 0-1


def test_non_manifold_edge_is_repaired_and_listed():
    mesh = from_arrays(BOOK_V, BOOK_F)
    assert kinds(mesh)["non_manifold_edges"] == 1
    assert edge_uses(mesh.faces).max() <= 2 and len(mesh.faces) == 3   # nothing removed: detached
    entry = mesh.report.repairs[0]
    assert entry["where_mm"] and any("non-manifold edges" in w for w in mesh.report.warnings)
    with pytest.raises(MeshError, match="non-manifold edges"):
        from_arrays(BOOK_V, BOOK_F, repair="off")


def test_two_cones_touching_at_a_tip_are_parted():
    tetra = trimesh.creation.box([10, 10, 10])
    a = tetra.vertices - tetra.vertices.min(axis=0)                  # corner at the origin
    b = -a                                                             # the mirror image: meets it there
    v = np.vstack([a, b])
    f = np.vstack([tetra.faces, tetra.faces[:, ::-1] + len(a)])
    merged = from_arrays(v, f)
    assert kinds(merged)["non_manifold_vertices"] == 1
    assert len(merged.vertices) == len(v) - 1 + 1                     # merged at the tip, then split again
    tip = np.flatnonzero(np.linalg.norm(merged.vertices, axis=1) < 1.0)
    assert len(tip) == 2 and np.linalg.norm(merged.vertices[tip[0]] - merged.vertices[tip[1]]) > 0
    # each copy moved into its own box, by SPLIT_SHIFT of the way to its fan's neighbours
    assert 0 < np.abs(merged.vertices[tip]).max() < 10 * SPLIT_SHIFT * 10
    assert merged.report.components == 2 and merged.report.genus is None
    assert trimesh.Trimesh(merged.vertices, merged.faces).split(only_watertight=True).__len__() == 2


def test_bowtie_is_split():
    v = [[0, 0, 0], [10, 10, 0], [10, -10, 0], [-10, 10, 0], [-10, -10, 0]]
    mesh = from_arrays(v, [[0, 2, 1], [0, 3, 4]])
    assert kinds(mesh) == {"non_manifold_vertices": 1} and len(mesh.vertices) == 6
    assert sorted(mesh.source_index.tolist()) == [0, 0, 1, 2, 3, 4]


def test_tiny_pieces_are_removed_and_listed():
    sphere = trimesh.creation.icosphere(3, radius=50.0)
    speck = np.array([[200, 0, 0], [200.1, 0, 0], [200, 0.1, 0]])
    v = np.vstack([sphere.vertices, speck])
    f = np.vstack([sphere.faces, [[len(sphere.vertices), len(sphere.vertices) + 1, len(sphere.vertices) + 2]]])
    mesh = from_arrays(v, f)
    assert kinds(mesh) == {"tiny_pieces": 1}
    assert len(mesh.faces) == len(sphere.faces) and mesh.report.components == 1
    assert mesh.report.repairs[0]["where_mm"][0][0] == pytest.approx(200.03, abs=0.05)
    assert len(from_arrays(v, f, repair="off").faces) == len(f)      # off: kept (a piece is not an error)


def test_repair_mode_is_checked():
    with pytest.raises(Exception, match="repair='fix' is not a repair mode"):
        from_arrays(BOOK_V, BOOK_F, repair="fix")


@pytest.mark.parametrize("suffix, text", [
    (".obj", b"# caf\xe9 mod\xe8le\nv 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"),
    (".stl", b"solid caf\xe9\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 10 0 0\nvertex 0 10 0\nendloop\n"
             b"endfacet\nendsolid caf\xe9\n"),
])
def test_text_files_that_are_not_utf8_are_read(tmp_path, suffix, text):
    path = tmp_path / f"latin1{suffix}"
    path.write_bytes(text)
    assert len(load_mesh(path).faces) in (1, 4)


def test_a_model_in_unit_scale_is_warned_about_and_rescale_keeps_the_report():
    sphere = trimesh.creation.icosphere(2, radius=0.42)
    v = np.vstack([sphere.vertices, BOOK_V / 1000 + 5])
    f = np.vstack([sphere.faces, BOOK_F + len(sphere.vertices)])
    mesh = from_arrays(v, f)
    note = [w for w in mesh.report.warnings if "mm across" in w]
    assert note and "--size" in note[0] and "--units" in note[0]
    big = rescale(mesh, 150.0)
    assert np.ptp(big.vertices, axis=0).max() == pytest.approx(150.0)
    assert not any("mm across" in w for w in big.report.warnings)
    assert big.report.repairs == mesh.report.repairs and big.report.repairs
    assert json.loads(json.dumps(big.report.to_dict()))["extent_mm"] == pytest.approx(150.0)


# --------------------------------------------------------------------------------------------
# adapting locally


@pytest.fixture(scope="module")
def crowded():
    """The built-in vase at 50 mm with 30 random cells: three of them too small for the 4 mm
    border and the steps (the rest fit)."""
    from core.decomposition.decompose import MIN_OPENING, room_in_cells
    from core.fields import get_backend
    from core.mesh.models import default_model
    from core.decomposition.parts import DecomposeParams
    from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

    backend = get_backend("auto")
    mesh = rescale(from_arrays(*default_model()), 50.0)
    tess = tessellate(MeshContext(mesh.vertices, mesh.faces), TessellationOptions(cells=30), backend=backend)
    depth, reach = room_in_cells(tess, DecomposeParams())
    short = np.flatnonzero(2 * (depth - reach - MIN_OPENING) < DecomposeParams().border)
    assert 1 <= len(short) <= 5, "the case needs a few cells without room"
    return tess, backend


def test_strict_refuses_the_crowded_cell(crowded):
    from core.decomposition.decompose import decompose

    tess, backend = crowded
    with pytest.raises(Misfit, match="too small.*--size MM: it is 50 mm across") as err:
        decompose(tess, backend=backend, strict=True)
    assert err.value.kind == "cell_too_small" and err.value.cells


def test_default_adapts_where_the_cell_is_crowded_and_keeps_the_rest(crowded):
    from core.decomposition.decompose import decompose

    tess, backend = crowded
    dec = decompose(tess, backend=backend)
    report = dec.report()
    assert report["adaptations"], "a crowded cell must be adapted, not refused"
    touched = set(report["adapted_cells"])
    assert 0 < len(touched) <= 0.2 * tess.n_cells
    for a in report["adaptations"]:
        assert a["kind"] in ("border_narrowed", "cells_merged", "cell_closed", "shell_thinned", "shell_overhangs") and a["why"] and a["change"]
    assert all(p["watertight"] for p in report["parts"])
    closed = {c for a in report["adaptations"] if a["kind"] == "cell_closed" for c in a["cells"]}
    assert len(dec.shells) + len(closed) == dec.tessellation.n_cells == len(report["source_cells"])
    assert {dec.source_cell(s.cell) for s in dec.shells}.isdisjoint(closed)
    assert report["min_gap_mm"] >= 0.5 * dec.params.clearance


def test_shells_thin_where_the_room_is_short_and_strict_refuses(crowded):
    from dataclasses import replace

    from core.decomposition.decompose import decompose
    from core.decomposition.parts import MIN_SHELL, shell_parts

    tess, backend = crowded
    dec = decompose(tess, backend=backend)
    closed = {dec.source_cells.index(c) for a in dec.adaptations if a.kind == "cell_closed" for c in a.cells}
    room = 0.8   # mm: less than the 1 mm shell, more than MIN_SHELL / 0.95
    layout = replace(dec.layout, limit=np.minimum(dec.layout.limit, room))
    thinned: list[dict] = []
    shells = shell_parts(layout, dec.params, dec.tessellation.n_cells, thinned, closed)
    assert len(thinned) == len(shells) and all(t["thickness_mm"] == pytest.approx(0.95 * room) for t in thinned)
    for part in shells:
        assert part.manifold().status().name == "NoError"
        assert part.volume < next(s.volume for s in dec.shells if s.cell == part.cell)   # thinner than before
    with pytest.raises(Misfit, match="too curved or too thin"):
        shell_parts(layout, dec.params, dec.tessellation.n_cells, None, closed)
    too_thin = replace(dec.layout, limit=np.minimum(dec.layout.limit, 0.5 * MIN_SHELL))
    with pytest.raises(Misfit, match="too curved or too thin") as err:
        shell_parts(too_thin, dec.params, dec.tessellation.n_cells, [], closed)
    assert err.value.kind == "too_curved" and err.value.point is not None


def test_a_closed_cell_keeps_the_border_widths_finite_for_the_cuts():
    """A closed cell (all skeleton, no shell: what local adaptation does where a cell cannot hold
    its shell) on the built-in vase at 35 mm with 8 cells: the border widths the cuts are sized
    from stay those asked for."""
    from core.decomposition.decompose import _decompose_measured
    from core.fabrication.fabricate import FabricateParams, cut_skeleton
    from core.fields import get_backend
    from core.mesh.models import default_model
    from core.decomposition.parts import DecomposeParams
    from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

    backend = get_backend("numpy")
    mesh = rescale(from_arrays(*default_model()), 35.0)
    tess = tessellate(MeshContext(mesh.vertices, mesh.faces), TessellationOptions(cells=8), backend=backend)
    dec = _decompose_measured(tess, DecomposeParams(shell=3.0), backend, None, lambda f, m: None, [], {3})
    assert [p.cell for p in dec.shells] == [0, 1, 2, 4, 5, 6, 7], "cell 3 is closed: no shell"
    assert np.all(np.isfinite(dec.retraction.width)) and dec.retraction.width.max() <= dec.params.border + 0.1
    cut = cut_skeleton(dec, FabricateParams())
    assert cut.cuts and not any("inf mm" in str(rec.connector) for rec in cut.cuts)   # arms sized from finite widths


def test_a_skeleton_piece_spread_over_many_cells_still_borders_one():
    """A piece under each cell by less than 5% of its vertices (a closed cell's skeleton and its
    arms) gets the cell it lies over most: its label must never be 'J0'."""
    from types import SimpleNamespace

    from core.fabrication.fabricate import _cells_touched
    from core.decomposition.parts import Part

    grid = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0), [0.0]), -1).reshape(-1, 3)
    labels = (np.arange(len(grid)) % 30).astype(np.int32)           # 30 cells, 3.3% each
    labels[:20] = 7                                                   # cell 7 the most frequent, still under 5%
    tess = SimpleNamespace(context=SimpleNamespace(vertices=grid), labels=labels)
    piece = Part("skeleton_00", grid + [0, 0, -0.5], np.zeros((0, 3), dtype=np.int64), -1, 1.0)
    assert _cells_touched(tess, piece) == {7}
