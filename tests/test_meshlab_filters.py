"""The pymeshlab filters: layers, attributes, agreement with the CLI, edits, projects, scripts, errors.

Runs on the numpy backend, on Spot (tests/data) and the generated CAD part with sharp edges
(tests/shapes.py, in place of Fandisk), 20 cells, and on small icospheres. Never imports FreeCAD: pymeshlab cannot share a process with it.
"""

from __future__ import annotations

import faulthandler
import json
import sys
from pathlib import Path

import numpy as np
import pytest

faulthandler.enable()

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]'); "
                                "the MeshLab filters need it")

import meshlab_filters as tf  # noqa: E402
from conftest import model_path, read_ply_vertices  # noqa: E402
from core.errors import MeshError, TesseraError  # noqa: E402
from core.mesh.intake import from_arrays  # noqa: E402
from core.mesh.models import icosphere  # noqa: E402
from meshlab_filters.__main__ import main as filters_main  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

N_CELLS = 20


def meshset(path: Path) -> "pymeshlab.MeshSet":
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    return ms


def ico_meshset(subdivisions: int = 2) -> "pymeshlab.MeshSet":
    v, f = icosphere(subdivisions)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "ico.obj")
    return ms


def cells_of(ms) -> np.ndarray:
    return ms.current_mesh().vertex_custom_scalar_attribute_array(tf.CELL_ATTRIBUTE)


@pytest.fixture(scope="module")
def spot(tmp_path_factory):
    """Spot tessellated by the filter: (MeshSet, summary, .tess path)."""
    path = model_path("spot")
    tess = tmp_path_factory.mktemp("spot") / "spot.tess"
    ms = meshset(path)
    summary = tf.tessellate(ms, cells=N_CELLS, backend="numpy", save=str(tess))
    return ms, summary, tess


# ------------------------------------------------------------------------------------ tessellate
def test_tessellate_adds_a_layer_with_cells_colours_and_quality(spot):
    ms, summary, tess = spot
    assert ms.mesh_number() == 2 and ms.current_mesh_id() == summary["layer"]
    assert [ms.mesh(i).label() for i in tf.layer_ids(ms)] == ["spot.obj", "spot_cells"]
    assert not ms.is_mesh_visible(0) and ms.is_mesh_visible(summary["layer"])
    m = ms.current_mesh()
    source = ms.mesh(0)
    assert np.array_equal(m.vertex_matrix(), source.vertex_matrix())  # vertex i is vertex i
    assert np.array_equal(m.face_matrix(), source.face_matrix())
    cell = cells_of(ms)
    assert np.array_equal(cell, np.round(cell)) and np.array_equal(np.unique(cell), np.arange(N_CELLS))
    quality = m.vertex_scalar_array()
    assert quality.min() > 0.0 and quality.max() == pytest.approx(1.0)
    assert summary["cells"] == N_CELLS and len(summary["seeds"]) == N_CELLS and tess.is_file()
    assert summary["tess"] == str(tess) and summary["mesh"]["vertices"] == m.vertex_number()


def test_colours_are_uniform_per_cell_and_differ_across_neighbours(spot):
    ms, _, _ = spot
    m = ms.current_mesh()
    cell = cells_of(ms).astype(np.int64)
    rgb = np.round(m.vertex_color_matrix()[:, :3] * 255).astype(np.int64)
    for c in range(N_CELLS):
        assert len(np.unique(rgb[cell == c], axis=0)) == 1
    f = m.face_matrix()
    edges = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    border = edges[cell[edges[:, 0]] != cell[edges[:, 1]]]
    assert len(border) > 0
    assert (rgb[border[:, 0]] != rgb[border[:, 1]]).any(axis=1).all()


def test_tessellate_agrees_with_the_cli(spot, tmp_path, capsys):
    from core.cli import main as tessera

    ms, summary, _ = spot
    out = tmp_path / "cli.ply"
    capsys.readouterr()
    rc = tessera(["tessellate", model_path("spot"), "--cells", N_CELLS, "--backend", "numpy", "-o", out,
                  "--json", "-q"])
    cli = json.loads(capsys.readouterr().out)
    assert rc == 0
    for key in ("cells", "vertices", "faces", "seeds", "steps", "adjacency", "junctions", "cell_area_mm2"):
        assert summary[key] == cli[key], key
    assert set(cli) - {"output"} <= set(summary)
    vertex = read_ply_vertices(out)
    assert np.array_equal(vertex["cell"], cells_of(ms).astype(np.int64))
    rgb = np.round(ms.current_mesh().vertex_color_matrix()[:, :3] * 255).astype(np.uint8)
    assert np.array_equal(np.stack([vertex["red"], vertex["green"], vertex["blue"]], 1), rgb)
    assert np.allclose(vertex["field"], ms.current_mesh().vertex_scalar_array(), atol=1e-6)


# ------------------------------------------------------------------------------------ edit, relax
@pytest.fixture(scope="module")
def edited(spot):
    """A fresh Spot MeshSet continued from the .tess file (insert, remove), then merged through its
    in-memory session: (ms, [report of the first call, report of the second])."""
    _, summary, tess = spot
    ms = meshset(model_path("spot"))
    vertex = next(v for v in range(0, 2930, 97) if v not in set(summary["seeds"]))
    first = tf.edit(ms, ops=[{"op": "insert", "vertex": vertex}, {"op": "remove", "cell": 3}], tess=str(tess))
    a, b = (int(c) for c in tf.editor_of(ms).adjacency()[0])
    second = tf.edit(ms, ops=[{"op": "merge", "cells": [a, b]}])
    return ms, [first, second]


def test_edit_changes_the_cell_count_as_asked(edited):
    ms, (first, second) = edited
    assert [r["op"] for r in first["ops"] + second["ops"]] == ["insert", "remove", "merge"]
    assert [r["cells_after"] for r in first["ops"] + second["ops"]] == [N_CELLS + 1, N_CELLS, N_CELLS - 1]
    assert second["cells"] == N_CELLS - 1 and ms.current_mesh_id() == second["layer"] != first["layer"]
    assert np.array_equal(np.unique(cells_of(ms)), second["cell_ids"])  # stable ids, as ops take them
    assert 3 not in second["cell_ids"] and N_CELLS in second["cell_ids"]
    assert [ms.mesh(i).label() for i in tf.layer_ids(ms)] == ["spot.obj", "spot_cells"]


def test_edit_continues_the_session_and_a_failing_edit_keeps_nothing(edited):
    ms, _ = edited
    undo = tf.edit(ms, ops=[{"op": "undo"}])
    assert undo["cells"] == N_CELLS and ms.mesh_number() == 2
    layer, before = ms.current_mesh_id(), cells_of(ms).copy()
    history = list(tf.editor_of(ms).history)
    ok = undo["cell_ids"][0]
    with pytest.raises(FilterParameterError) as err:
        tf.edit(ms, ops=[{"op": "remove", "cell": ok}, {"op": "remove", "cell": 999}])
    assert err.value.parameter == "ops" and "item 1" in str(err.value) and "999" in str(err.value)
    assert ms.current_mesh_id() == layer and np.array_equal(cells_of(ms), before)
    assert tf.editor_of(ms).history == history and len(tf.editor_of(ms).cells) == N_CELLS


def test_relax_keeps_the_cells_and_moves_seeds(edited):
    ms, _ = edited
    editor = tf.editor_of(ms)
    pins = {c: list(cell.pins) for c, cell in editor.cells.items()}
    report = tf.relax(ms, iterations=2)
    assert [r["op"] for r in report["ops"]] == ["relax"] and report["cells"] == len(pins)
    assert sorted(report["cell_ids"]) == sorted(pins) and ms.mesh_number() == 2
    moved = [c for c, cell in tf.editor_of(ms).cells.items() if cell.pins != pins[c]]
    assert moved
    with pytest.raises(FilterParameterError) as err:
        tf.relax(ms, cells=[999])
    assert err.value.parameter == "cells" and "999" in str(err.value)


def test_sessions_are_refused_on_plain_or_changed_layers():
    ms = ico_meshset(2)
    with pytest.raises(TesseraError, match="holds no Tessera tessellation"):
        tf.edit(ms, ops=[{"op": "undo"}])
    tf.tessellate(ms, cells=6, backend="numpy")
    assert tf.tessera_layers(ms) == [1]
    again = tf.tessellate(ms, cells=5, backend="numpy")  # on a Tessera layer: regrown in place
    assert again["layer"] == 2 and tf.tessera_layers(ms) == [2] and ms.mesh_number() == 2
    assert ms.current_mesh().label() == "ico_cells" and len(np.unique(cells_of(ms))) == 5
    ms.apply_filter("apply_coord_laplacian_smoothing", stepsmoothnum=1)
    with pytest.raises(TesseraError, match="changed since Tessera wrote it"):
        tf.relax(ms)


# ------------------------------------------------------------------------------------ projects
def test_export_project_loads_back_with_every_layer(spot, tmp_path):
    ms, _, _ = spot
    current = ms.current_mesh_id()
    written = tf.export_project(ms, str(tmp_path / "spot.mlp"))
    assert ms.current_mesh_id() == current
    assert [e["label"] for e in written["layers"]] == ["spot.obj", "spot_cells"]
    assert all((tmp_path / e["file"]).is_file() for e in written["layers"])
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "spot.mlp"))
    ids = tf.layer_ids(back)
    assert [back.mesh(i).label() for i in ids] == ["spot.obj", "spot_cells"]
    assert [back.is_mesh_visible(i) for i in ids] == [False, True]
    cells = back.mesh(ids[1])
    assert cells.vertex_number() == ms.current_mesh().vertex_number()
    assert np.array_equal(cells.vertex_color_matrix(), ms.current_mesh().vertex_color_matrix())
    assert np.allclose(cells.vertex_scalar_array(), ms.current_mesh().vertex_scalar_array())
    assert np.array_equal(read_ply_vertices(tmp_path / written["layers"][1]["file"])["cell"], cells_of(ms))
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_layer_transforms_are_kept_in_layers_and_projects(tmp_path):
    ms = ico_meshset(2)
    matrix = np.array([[2, 0, 0, 5], [0, 3, 0, 6], [0, 0, 4, 7], [0, 0, 0, 1]], dtype=float)
    ms.set_matrix(transformmatrix=matrix, freeze=False)
    tf.tessellate(ms, cells=6, backend="numpy")
    assert np.array_equal(ms.current_mesh().transform_matrix(), matrix)
    tf.export_project(ms, str(tmp_path / "ico.mlp"))
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "ico.mlp"))
    assert all(np.array_equal(back.mesh(i).transform_matrix(), matrix) for i in tf.layer_ids(back))


def test_export_project_refuses_a_wrong_path(spot, tmp_path):
    ms, _, _ = spot
    with pytest.raises(FilterParameterError) as err:
        tf.export_project(ms, str(tmp_path / "spot.ply"))
    assert err.value.parameter == "path" and ".mlp" in str(err.value)


# ------------------------------------------------------------------------------------ runner
def test_runner_mixes_native_and_tessera_filters(tmp_path, capsys):
    path = model_path("cad-part")
    script = tmp_path / "script.json"
    script.write_text(json.dumps([
        {"filter": "apply_coord_laplacian_smoothing", "params": {"stepsmoothnum": 1}},
        {"filter": "tessellate", "params": {"cells": N_CELLS, "backend": "numpy"}},
    ]))
    out = tmp_path / "cad-part_cells.ply"
    capsys.readouterr()
    rc = filters_main(["run", script, path, "-o", out, "--json"])
    report = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert [s["filter"] for s in report["steps"]] == ["apply_coord_laplacian_smoothing", "tessellate"]
    vertex = read_ply_vertices(out)
    assert np.array_equal(np.unique(vertex["cell"]), np.arange(N_CELLS))
    source = meshset(path)  # keep the MeshSet alive: a Mesh reference does not
    original = source.current_mesh().vertex_matrix()
    assert len(vertex) == len(original)
    assert not np.allclose(np.stack([vertex["x"], vertex["y"], vertex["z"]], 1), original)  # smoothed first


def test_runner_writes_a_project(tmp_path):
    v, f = icosphere(2)
    mesh = tmp_path / "ico.ply"
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "ico")
    ms.save_current_mesh(str(mesh))
    script = tmp_path / "s.json"
    script.write_text(json.dumps([{"filter": "tessellate", "params": {"cells": 6, "backend": "numpy"}},
                                  {"filter": "relax", "params": {"iterations": 1}}]))
    assert filters_main(["run", script, mesh, "-o", tmp_path / "out" / "ico.mlp"]) == 0
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "out" / "ico.mlp"))
    assert back.mesh_number() == 2


def test_runner_names_unknown_filters_and_parameters(tmp_path, capsys):
    ms = ico_meshset(1)
    with pytest.raises(tf.UnknownFilterError, match="did you mean tessellate"):
        tf.run_script(ms, [{"filter": "tesselate", "params": {"cells": 4}}])
    with pytest.raises(tf.ScriptError, match="stepsmoothnum"):
        tf.run_script(ms, [{"filter": "apply_coord_laplacian_smoothing", "params": {"stepsmoothnu": 2}}])
    with pytest.raises(FilterParameterError, match="script step 1"):
        tf.run_script(ms, [{"filter": "apply_coord_laplacian_smoothing"}, {"filter": "tessellate",
                                                                           "params": {"cells": 0}}])
    script = tmp_path / "bad.json"
    script.write_text(json.dumps([{"filter": "apply_coord_laplacian_smothing"}]))
    capsys.readouterr()
    rc = filters_main(["run", script, "default", "-o", tmp_path / "x.ply"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "apply_coord_laplacian_smoothing" in err and "Traceback" not in err


# ------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("params, parameter, words", [
    ({"cells": 0}, "cells", ">= 1"),
    ({"cells": "ten"}, "cells", "an integer"),
    ({"cells": 10_000}, "cells", "at most the mesh's 162 vertices"),
    ({"cells": 4, "placement": "grid"}, "placement", "'random', 'voxel', 'lloyd'"),
    ({"cells": 4, "lloyd_iters": -1}, "lloyd_iters", ">= 0"),
    ({"cells": 4, "backend": "cuda"}, "backend", "'auto', 'opencl', 'numpy'"),
    ({"cels": 4}, "cels", "did you mean 'cells'"),
])
def test_tessellate_parameter_errors_name_the_parameter(params, parameter, words):
    ms = ico_meshset(2)
    with pytest.raises(FilterParameterError) as err:
        tf.tessellate(ms, **params)
    assert isinstance(err.value, ValueError) and err.value.parameter == parameter
    assert f"'{parameter}'" in str(err.value) and words in str(err.value)
    assert ms.mesh_number() == 1


@pytest.mark.parametrize("call, parameter", [
    (lambda ms: tf.relax(ms, iterations=0), "iterations"),
    (lambda ms: tf.relax(ms, cells="all"), "cells"),
    (lambda ms: tf.edit(ms, ops="insert"), "ops"),
    (lambda ms: tf.edit(ms, ops=[{"vertex": 3}]), "ops"),
    (lambda ms: tf.edit(ms, ops=[{"op": "insert", "vertex": 10**6}]), "ops"),
    (lambda ms: tf.edit(ms, ops=[{"op": "grow"}]), "ops"),
    (lambda ms: tf.edit(ms, ops=[], tess="/nonexistent/x.tess"), "tess"),
])
def test_edit_parameter_errors_name_the_parameter(call, parameter):
    ms = ico_meshset(2)
    tf.tessellate(ms, cells=6, backend="numpy")
    with pytest.raises(FilterParameterError) as err:
        call(ms)
    assert err.value.parameter == parameter and f"'{parameter}'" in str(err.value)


def test_bad_meshes_raise_the_core_mesh_error():
    n = 24   # a Moebius strip: non-orientable, which no repair makes printable
    t = 2 * np.pi * np.arange(n) / n
    rails = [np.stack([(10 + w * np.cos(t / 2)) * np.cos(t), (10 + w * np.cos(t / 2)) * np.sin(t),
                       w * np.sin(t / 2)], axis=1) for w in (2.0, -2.0)]
    v = np.vstack(rails)
    f = []
    for i in range(n):
        a2, b2 = (i + 1, n + i + 1) if i < n - 1 else (n, 0)
        f += [[i, n + i, a2], [n + i, b2, a2]]
    f = np.asarray(f, dtype=np.int32)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f), "strip")
    with pytest.raises(MeshError) as err:
        tf.tessellate(ms, cells=2, backend="numpy")
    with pytest.raises(MeshError) as core:
        from_arrays(v, f, source="layer 0 'strip'")
    assert str(err.value) == str(core.value) and "non-orientable" in str(err.value)
    with pytest.raises(MeshError, match="holds no mesh"):
        tf.tessellate(pymeshlab.MeshSet())
    cloud = pymeshlab.MeshSet()
    cloud.add_mesh(pymeshlab.Mesh(vertex_matrix=v), "cloud")
    with pytest.raises(MeshError, match="no faces"):
        tf.tessellate(cloud)


def test_freecad_in_the_process_is_refused_clearly(monkeypatch):
    from meshlab_filters import filters

    monkeypatch.setitem(sys.modules, "FreeCAD", object())
    with pytest.raises(ImportError, match="separate process"):
        filters._import_pymeshlab()


# ------------------------------------------------------------------------------------ listing
def test_list_prints_every_filter_with_its_parameters(capsys):
    assert set(tf.FILTERS) == {"tessellate", "edit", "relax", "decompose", "fabricate", "partition", "paths", "analyse",
                               "export_project"}
    capsys.readouterr()
    assert filters_main(["--list"]) == 0
    out = capsys.readouterr().out
    for spec in tf.FILTERS.values():
        assert f"{spec.name} filter - " in out
        for p in spec.params:
            assert f"\t{p.name} : {p.type_name}" in out
    assert "\tcells : int = 50" in out
    assert filters_main(["--list", "relax"]) == 0
    assert "tessellate" not in capsys.readouterr().out
    assert filters_main(["--list", "relx"]) == 2
    assert "did you mean relax" in capsys.readouterr().err
