"""The pymeshlab decompose filter: part layers, closed solids, agreement with core, errors, projects, scripts.

Runs on the built-in default model with 12 cells on the numpy backend (about 5 s per decomposition
on two cores). Never imports FreeCAD: pymeshlab cannot share a process with it.
"""

from __future__ import annotations

import faulthandler
import json
from functools import lru_cache

import numpy as np
import pytest

faulthandler.enable()

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]'); "
                                "the MeshLab filters need it")
pytest.importorskip("manifold3d", reason="decomposition needs manifold3d (pip install manifold3d)")

import meshlab_filters as tf  # noqa: E402
from conftest import read_ply_vertices  # noqa: E402
from core.decomposition.decompose import decompose as core_decompose  # noqa: E402
from core.errors import TesseraError  # noqa: E402
from core.fields import get_backend  # noqa: E402
from core.mesh.models import default_model, icosphere  # noqa: E402
from core.decomposition.parts import DecomposeParams  # noqa: E402
from core.tessellation.tessellate import MeshContext, TessellationOptions  # noqa: E402
from core.tessellation.tessellate import tessellate as core_tessellate  # noqa: E402
from meshlab_filters.__main__ import main as filters_main  # noqa: E402
from meshlab_filters.decompose import decompose, part_layers  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

N_CELLS = 12
PART_NAMES = ["skeleton"] + [f"shell_{k:03d}" for k in range(N_CELLS)]


@lru_cache(maxsize=None)
def vase() -> tuple[np.ndarray, np.ndarray]:
    return default_model()  # 2 s to build


def default_meshset() -> "pymeshlab.MeshSet":
    v, f = vase()
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "default")
    return ms


def ico_meshset() -> "pymeshlab.MeshSet":
    v, f = icosphere(2)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "ico")
    return ms


def labels(ms) -> list[str]:
    return [ms.mesh(i).label() for i in tf.layer_ids(ms)]


@pytest.fixture(scope="module")
def decomposed():
    """The default model tessellated and decomposed by the filters: (MeshSet, Tessera layer, report)."""
    ms = default_meshset()
    layer = tf.tessellate(ms, cells=N_CELLS, backend="numpy")["layer"]
    report = decompose(ms, backend="numpy")
    return ms, layer, report


@pytest.fixture(scope="module")
def core_report():
    """The same decomposition straight through core, as ``tessera decompose`` makes it."""
    v, f = vase()
    backend = get_backend("numpy")
    tess = core_tessellate(MeshContext(v, f), TessellationOptions(cells=N_CELLS, backend="numpy"), backend=backend)
    return core_decompose(tess, DecomposeParams(), backend).report()


# ------------------------------------------------------------------------------------ layers
def test_adds_one_layer_per_part_and_keeps_the_tessera_layer_current(decomposed):
    ms, layer, report = decomposed
    assert [p["name"] for p in report["parts"]] == PART_NAMES
    assert ms.mesh_number() == 2 + len(report["parts"])  # the source, its Tessera layer, the parts
    assert labels(ms) == ["default", "default_cells"] + PART_NAMES
    assert ms.current_mesh_id() == layer == report["layer"]
    assert not ms.is_mesh_visible(layer)  # its surface is the shells' tops
    assert [e["name"] for e in report["part_layers"]] == PART_NAMES
    assert part_layers(ms) == [e["layer"] for e in report["part_layers"]]
    assert all(ms.is_mesh_visible(e["layer"]) for e in report["part_layers"])
    tf.session_of(ms)  # the session is untouched: edit and relax still work on it


def test_part_layers_are_closed_solids_with_the_reported_volumes(decomposed):
    ms, layer, report = decomposed
    try:
        for entry, made in zip(report["parts"], report["part_layers"]):
            ms.set_current_mesh(made["layer"])
            m = ms.current_mesh()
            assert (m.vertex_number(), m.face_number()) == (entry["vertices"], entry["faces"])
            topo = ms.get_topological_measures()
            assert topo["boundary_edges"] == 0 and topo["is_mesh_two_manifold"], entry["name"]
            assert topo["non_two_manifold_vertices"] == 0 and topo["connected_components_number"] == 1
            volume = ms.get_geometric_measures()["mesh_volume"]
            assert volume == pytest.approx(entry["volume_mm3"], rel=1e-3), entry["name"]
            assert entry["watertight"]
    finally:
        ms.set_current_mesh(layer)


def test_cell_attribute_and_colours_follow_the_tessera_layer(decomposed):
    ms, layer, report = decomposed
    source = ms.mesh(layer)
    cell = source.vertex_custom_scalar_attribute_array(tf.CELL_ATTRIBUTE)
    rgba = source.vertex_color_matrix()
    for made in report["part_layers"]:
        m = ms.mesh(made["layer"])
        attr = m.vertex_custom_scalar_attribute_array(tf.CELL_ATTRIBUTE)
        assert np.all(attr == made["cell_id"])
        colours = np.unique(m.vertex_color_matrix(), axis=0)
        assert len(colours) == 1
        if made["cell_id"] >= 0:  # a shell wears its cell's colour
            assert np.array_equal(colours[0], rgba[np.flatnonzero(cell == made["cell_id"])[0]])
    assert [m["cell_id"] for m in report["part_layers"]] == [-1] + list(range(N_CELLS))


def test_report_agrees_with_core(decomposed, core_report):
    _, _, report = decomposed
    assert report["cells"] == core_report["cells"] == N_CELLS
    assert report["parameters"] == core_report["parameters"]
    for key, value in core_report["volumes_mm3"].items():
        assert report["volumes_mm3"][key] == pytest.approx(value, rel=1e-9), key
    assert [(p["name"], p["cell"], p["vertices"], p["faces"]) for p in report["parts"]] == \
        [(p["name"], p["cell"], p["vertices"], p["faces"]) for p in core_report["parts"]]
    assert [p["volume_mm3"] for p in report["parts"]] == pytest.approx(
        [p["volume_mm3"] for p in core_report["parts"]], rel=1e-9)
    assert report["shell_offset_mm"] == pytest.approx(core_report["shell_offset_mm"])
    assert set(report) == set(core_report) | {"layer", "part_layers"}
    json.dumps(report)  # JSON-ready, as the CLI prints it


# ------------------------------------------------------------------------------------ projects
def test_export_project_writes_every_part_layer(decomposed, tmp_path):
    ms, layer, report = decomposed
    written = tf.export_project(ms, str(tmp_path / "vase.mlp"))
    assert ms.current_mesh_id() == layer
    assert [e["label"] for e in written["layers"]] == ["default", "default_cells"] + PART_NAMES
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "vase.mlp"))
    assert labels(back) == ["default", "default_cells"] + PART_NAMES
    for entry, made, (i, file) in zip(report["parts"], report["part_layers"],
                                      [(e["id"], e["file"]) for e in written["layers"][2:]]):
        assert i == made["layer"]
        assert back.mesh(tf.layer_ids(back)[2 + report["part_layers"].index(made)]).vertex_number() == \
            entry["vertices"]
        assert np.all(read_ply_vertices(tmp_path / file)["cell"] == made["cell_id"])


# ------------------------------------------------------------------------------------ scripts
def test_runner_mixes_a_native_filter_tessellate_and_decompose(tmp_path, capsys):
    script = tmp_path / "script.json"
    script.write_text(json.dumps([
        {"filter": "apply_coord_laplacian_smoothing", "params": {"stepsmoothnum": 1}},
        {"filter": "tessellate", "params": {"cells": N_CELLS, "backend": "numpy"}},
        {"filter": "decompose", "params": {"backend": "numpy", "border": 3.0}},
    ]))
    capsys.readouterr()
    rc = filters_main(["run", script, "default", "-o", tmp_path / "out" / "vase.mlp", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert [s["filter"] for s in out["steps"]] == ["apply_coord_laplacian_smoothing", "tessellate", "decompose"]
    result = out["steps"][2]["result"]
    assert result["parameters"]["border"] == 3.0 and result["cells"] == N_CELLS
    assert [p["name"] for p in result["parts"]] == PART_NAMES and all(p["watertight"] for p in result["parts"])
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "out" / "vase.mlp"))
    assert labels(back) == ["default", "default_cells"] + PART_NAMES


# ------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("params, parameter, words", [
    ({"border": 0}, "border", "> 0 mm"),
    ({"shell": -1.0}, "shell", "> 0 mm"),
    ({"rise": "thick"}, "rise", "a number"),
    ({"steps": 11}, "steps", "an integer in [0, 10]"),
    ({"steps": 1.5}, "steps", "an integer in [0, 10]"),
    ({"clearance": -0.1}, "clearance", ">= 0"),
    ({"inlay": 0.3}, "inlay", "must exceed 'clearance'"),
    ({"mould": "yes"}, "mould", "True or False"),
    ({"backend": "cuda"}, "backend", "'auto', 'opencl', 'numpy'"),
    ({"boarder": 3}, "boarder", "did you mean 'border'"),
])
def test_parameter_errors_name_the_parameter_before_any_work(params, parameter, words):
    ms = ico_meshset()  # no tessellation: the parameters are checked first
    with pytest.raises(FilterParameterError) as err:
        decompose(ms, **params)
    assert isinstance(err.value, ValueError) and err.value.parameter == parameter
    assert f"'{parameter}'" in str(err.value) and words in str(err.value) and "--" not in str(err.value)
    assert ms.mesh_number() == 1


def test_cells_too_small_for_the_border_are_refused_and_nothing_is_added(decomposed):
    ms, layer, _ = decomposed
    before = labels(ms)
    with pytest.raises(FilterParameterError) as err:
        decompose(ms, border=100.0, backend="numpy")
    assert err.value.parameter == "border" and "too small" in str(err.value)
    assert labels(ms) == before and ms.current_mesh_id() == layer


def test_a_layer_without_a_tessellation_is_refused():
    ms = ico_meshset()
    with pytest.raises(TesseraError, match="run tessellate first"):
        decompose(ms, backend="numpy")
    with pytest.raises(TesseraError, match="holds no mesh"):
        decompose(pymeshlab.MeshSet())
    assert ms.mesh_number() == 1


def test_decompose_is_listed():
    assert "decompose" in tf.load_all()
    assert "\tmould : bool = False" in tf.format_filter_list("decompose")


def test_running_again_replaces_the_part_layers_and_keeps_the_transform():
    v, f = icosphere(4, radius=2000.0)  # a large sphere: six cells decompose in about a second
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "ball.ply")
    matrix = np.array([[1, 0, 0, 5], [0, 1, 0, 6], [0, 0, 1, 7], [0, 0, 0, 1]], dtype=float)
    ms.set_matrix(transformmatrix=matrix, freeze=False)
    layer = tf.tessellate(ms, cells=6, backend="numpy")["layer"]
    first = decompose(ms, backend="numpy")
    second = decompose(ms, backend="numpy", mould=True)
    names = ["skeleton"] + [f"shell_{k:03d}" for k in range(6)]
    assert labels(ms) == ["ball.ply", "ball_cells"] + names and ms.current_mesh_id() == layer
    assert not {e["layer"] for e in first["part_layers"]} & set(tf.layer_ids(ms))
    assert part_layers(ms) == [e["layer"] for e in second["part_layers"]]
    assert second["parameters"]["mould"] and second["volumes_mm3"] != first["volumes_mm3"]
    assert all(np.array_equal(ms.mesh(i).transform_matrix(), matrix) for i in part_layers(ms))


def test_decompose_a_generated_model_scaled_by_a_native_filter():
    """The genus-1 ring arm (a generated test model, in place of the rocker arm) scaled to 150 mm
    by MeshLab's own transform filter, then tessellated and decomposed: one layer per part, each
    a closed two-manifold, and the exact gap between shells and skeleton reported."""
    from conftest import model_path

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(model_path("ring-arm")))
    box = ms.current_mesh().bounding_box()
    ms.apply_filter("compute_matrix_from_scaling_or_normalization", axisx=150.0 / box.dim_x() if box.dim_x() >= max(
        box.dim_y(), box.dim_z()) else 150.0 / max(box.dim_y(), box.dim_z()), uniformflag=True)
    tf.tessellate(ms, cells=30, placement="voxel", seed=0)
    report = decompose(ms)
    layers = part_layers(ms)
    assert len(layers) == len(report["parts"]) == report["cells"] + len([p for p in report["parts"] if p["cell"] < 0])
    for layer in layers:
        ms.set_current_mesh(layer)
        topo = ms.get_topological_measures()
        assert topo["boundary_edges"] == 0 and topo["is_mesh_two_manifold"], ms.current_mesh().label()
    assert report["min_gap_mm"] >= 0.5 * report["parameters"]["clearance"], report["min_gap_mm"]
