"""``tessera tessellate --save`` then ``tessera edit``: reports, outputs, one-line errors.

Everything runs in-process through ``core.cli.main`` (captured with capsys) on the numpy
backend, on an icosphere (642 vertices) written to a temporary OBJ.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import backend, read_ply_vertices

from core.cli import main
from core.mesh.models import icosphere
from core.editing.tessfile import load_tess

N_CELLS = 16
REPORT_FIELDS = {"op", "ms", "active_vertices", "active_cells", "cells_after"}

def ply_cells(path: Path) -> np.ndarray:
    """The per-vertex 'cell' property of a binary little-endian PLY."""
    return read_ply_vertices(path)["cell"].astype(np.int64)


def run(capsys, *argv) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(rc: int, err: str) -> str:
    assert rc == 2, f"exit {rc}: {err!r}"
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("tessera: error: "), lines[0]
    return lines[0]


def write_ops(folder: Path, ops, name: str = "ops.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(ops))
    return path


@pytest.fixture(scope="module")
def start(tmp_path_factory):
    """(folder, a.tess, a.ply) from ``tessera tessellate`` on an icosphere, and its editor."""
    folder = tmp_path_factory.mktemp("cli-edit")
    v, f = icosphere(3)
    obj = folder / "sphere.obj"
    obj.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist())
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist()))
    a_ply, a_tess = folder / "a.ply", folder / "a.tess"
    rc = main(["tessellate", str(obj), "--cells", str(N_CELLS), "--backend", "numpy", "-q", "-o", str(a_ply),
               "--save", str(a_tess)])
    assert rc == 0
    assert a_ply.is_file() and a_tess.is_file()
    ed = load_tess(a_tess, backend("numpy"))
    assert len(ed.cells) == N_CELLS and ed.history == []
    assert len(np.unique(ply_cells(a_ply))) == N_CELLS
    assert np.array_equal(ply_cells(a_ply), ed.input_labels)
    return folder, a_tess, a_ply, ed


def free_vertex(ed, cell: int) -> int:
    taken = {p for c in ed.cells.values() for p in c.pins}
    cand = [v for v in np.flatnonzero(ed.input_labels == cell) if v not in taken]
    return int(cand[len(cand) // 2])


# ---------------------------------------------------------------------------------------------
# edits that work


def test_one_insert(start, tmp_path, capsys):
    _, a_tess, _, ed = start
    a_bytes = a_tess.read_bytes()
    v = free_vertex(ed, 3)
    ops = write_ops(tmp_path, [{"op": "insert", "vertex": v}])
    b_ply, b_tess = tmp_path / "b.ply", tmp_path / "b.tess"
    rc, out, err = run(capsys, "edit", a_tess, "--ops", ops, "-o", b_ply, "--save", b_tess, "--json",
                       "--backend", "numpy")
    assert rc == 0, err
    report = json.loads(out)
    assert len(report["ops"]) == 1
    r = report["ops"][0]
    assert set(r) >= REPORT_FIELDS
    assert r["op"] == "insert" and r["cells_after"] == N_CELLS + 1
    assert isinstance(r["ms"], float) and r["ms"] >= 0
    assert isinstance(r["active_vertices"], int) and r["active_vertices"] > 0
    assert isinstance(r["active_cells"], int) and 2 <= r["active_cells"] <= N_CELLS + 1
    assert report["cells"] == N_CELLS + 1 and report["cell_ids"] == list(range(N_CELLS + 1))
    cells = ply_cells(b_ply)
    assert len(np.unique(cells)) == N_CELLS + 1
    assert cells[v] == N_CELLS  # the new cell, last in id order
    edited = load_tess(b_tess, backend("numpy"))
    assert len(edited.cells) == N_CELLS + 1 and edited.cells[N_CELLS].pins == [v]
    assert edited.history == [{"op": "insert", "vertex": v}]
    assert np.array_equal(edited.input_labels, cells)
    assert a_tess.read_bytes() == a_bytes, "the input .tess was changed"


def test_many_ops_and_renumbered_output(start, tmp_path, capsys):
    _, a_tess, _, ed = start
    adj = ed.adjacency()
    merge = [int(x) for x in adj[adj[:, 0] != 3][0]]
    assert 3 not in merge
    ops_list = [
        {"op": "insert", "vertex": free_vertex(ed, 2)},
        {"op": "remove", "cell": 3},
        {"op": "move", "cell": 5, "vertex": free_vertex(ed, 5)},
        {"op": "merge", "cells": merge},
        {"op": "freeze", "cells": [1]},
        {"op": "relax", "iterations": 1},
        {"op": "undo"},
    ]
    ops = write_ops(tmp_path, {"ops": ops_list})  # the {"ops": [...]} form is accepted too
    b_ply, b_tess = tmp_path / "b.ply", tmp_path / "b.tess"
    rc, out, err = run(capsys, "edit", a_tess, "--ops", ops, "-o", b_ply, "--save", b_tess, "--json",
                       "--backend", "numpy")
    assert rc == 0, err
    report = json.loads(out)
    assert [r["op"] for r in report["ops"]] == [o["op"] for o in ops_list]
    assert all(set(r) >= REPORT_FIELDS for r in report["ops"])
    n = N_CELLS
    assert [r["cells_after"] for r in report["ops"]] == [n + 1, n, n, n - 1, n - 1, n - 1, n - 1]
    expected_ids = sorted(set(range(n + 1)) - {3, max(merge)})
    assert report["cells"] == n - 1 and report["cell_ids"] == expected_ids
    cells = ply_cells(b_ply)
    assert sorted(np.unique(cells).tolist()) == list(range(n - 1)), "PLY cells are not renumbered 0..c-1"
    edited = load_tess(b_tess, backend("numpy"))
    assert edited.cell_ids == expected_ids and edited.cells[1].frozen
    assert edited.cells[min(merge)].kind == "merged"
    assert [o["op"] for o in edited.history] == [o["op"] for o in ops_list]
    remap = {c: k for k, c in enumerate(expected_ids)}
    assert np.array_equal(cells, np.array([remap[c] for c in edited.input_labels]))


def test_edit_without_outputs_prints_json_only(start, tmp_path, capsys):
    _, a_tess, _, ed = start
    ops = write_ops(tmp_path, [{"op": "freeze", "cells": [2, 4]}, {"op": "unfreeze", "cells": [4]}])
    rc, out, err = run(capsys, "edit", a_tess, "--ops", ops, "--json", "--backend", "numpy")
    assert rc == 0, err
    report = json.loads(out)
    assert [r["op"] for r in report["ops"]] == ["freeze", "unfreeze"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ops.json"]


# ---------------------------------------------------------------------------------------------
# errors: exit 2, one line, nothing written


def test_failing_op_names_its_index_and_writes_nothing(start, tmp_path, capsys):
    _, a_tess, _, ed = start
    ops = write_ops(tmp_path, [{"op": "insert", "vertex": free_vertex(ed, 2)}, {"op": "remove", "cell": 999}])
    b_ply, b_tess = tmp_path / "b.ply", tmp_path / "b.tess"
    rc, out, err = run(capsys, "edit", a_tess, "--ops", ops, "-o", b_ply, "--save", b_tess, "--json",
                       "--backend", "numpy")
    line = one_error_line(rc, err)
    assert "edit 1" in line and "999" in line and "unknown cell" in line
    assert out == ""
    assert not b_tess.exists() and not b_ply.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ops.json"]


def test_failing_op_keeps_an_existing_save(start, tmp_path, capsys):
    _, a_tess, _, _ = start
    b_tess = tmp_path / "b.tess"
    b_tess.write_bytes(b"old state")
    ops = write_ops(tmp_path, [{"op": "merge", "cells": [0, 0]}])
    rc, _, err = run(capsys, "edit", a_tess, "--ops", ops, "--save", b_tess, "--backend", "numpy")
    line = one_error_line(rc, err)
    assert "edit 0" in line and "merge" in line
    assert b_tess.read_bytes() == b"old state"


@pytest.mark.parametrize("case", ["missing", "invalid json", "not a list", "op not an object", "unknown op",
                                  "missing field"])
def test_bad_ops_file(start, tmp_path, capsys, case):
    _, a_tess, _, _ = start
    path = tmp_path / "ops.json"
    expect = {
        "missing": "no such ops file",
        "invalid json": "not valid JSON",
        "not a list": "expected a JSON list",
        "op not an object": "edit 0",
        "unknown op": "unknown edit op",
        "missing field": "missing",
    }[case]
    if case == "invalid json":
        path.write_text('[{"op": "insert", "vertex": 3')
    elif case == "not a list":
        path.write_text('{"op": "insert", "vertex": 3}')
    elif case == "op not an object":
        path.write_text("[5]")
    elif case == "unknown op":
        path.write_text('[{"op": "explode"}]')
    elif case == "missing field":
        path.write_text('[{"op": "insert", "vertex": 3}, {"op": "move", "cell": 1}]')
    b_tess = tmp_path / "b.tess"
    rc, out, err = run(capsys, "edit", a_tess, "--ops", path, "--save", b_tess, "--backend", "numpy")
    line = one_error_line(rc, err)
    assert expect in line
    assert out == "" and not b_tess.exists()


def test_missing_tess_file(tmp_path, capsys):
    ops = write_ops(tmp_path, [])
    line = one_error_line(*run(capsys, "edit", tmp_path / "nope.tess", "--ops", ops, "--backend", "numpy")[::2])
    assert "nope.tess" in line


def test_not_a_tess_file(tmp_path, capsys):
    ops = write_ops(tmp_path, [])
    fake = tmp_path / "fake.tess"
    fake.write_bytes(b"definitely not a zip file" * 10)
    line = one_error_line(*run(capsys, "edit", fake, "--ops", ops, "--backend", "numpy")[::2])
    assert "fake.tess" in line


_CLI_BUG = ("BUG: cmd_edit/main (core/cli.py) turn only TesseraError/OSError into the one-line exit 2; {} escapes as "
            "a traceback")


@pytest.mark.parametrize("op", [{"op": "merge", "cells": 5}, {"op": "seed_line", "points": "abc"},
                                {"op": ["insert"], "vertex": 1}], ids=["cells-int", "points-string", "op-list"])
def test_op_with_wrong_field_type_is_one_line(start, tmp_path, capsys, op, request):
    _, a_tess, _, _ = start
    ops = write_ops(tmp_path, [op])
    line = one_error_line(*run(capsys, "edit", a_tess, "--ops", ops, "--backend", "numpy")[::2])
    assert "edit 0" in line


def test_empty_tess_file_is_one_line(tmp_path, capsys):
    ops = write_ops(tmp_path, [])
    empty = tmp_path / "empty.tess"
    empty.write_bytes(b"")
    line = one_error_line(*run(capsys, "edit", empty, "--ops", ops, "--backend", "numpy")[::2])
    assert "empty.tess" in line
