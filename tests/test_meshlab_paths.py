"""The pymeshlab paths filter: the paths as an edge layer (an edge per path segment, on the surface,
quality = layer height), the segmentation layer, agreement with core and the CLI's files, errors.

On the open vase of core.paths.shapes written as OBJ and on Spot (tests/data) scaled to 100 mm by
MeshLab's own filter; a slicing takes about a second on two cores. Never imports FreeCAD.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]')")
trimesh = pytest.importorskip("trimesh")

import meshlab_filters as tf  # noqa: E402
from core.mesh.intake import from_arrays  # noqa: E402
from core.paths.files import height_colors  # noqa: E402
from core.paths.shapes import vase  # noqa: E402
from core.paths.slicer import PathsOptions, slice_paths  # noqa: E402
from meshlab_filters.paths import paths, paths_layers  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

SPOT = Path(__file__).resolve().parent / "data" / "spot.obj"


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def load(model: str, folder: Path) -> "pymeshlab.MeshSet":
    ms = pymeshlab.MeshSet()
    if model == "vase":
        ms.load_new_mesh(str(write_obj(folder / "vase.obj", *vase())))
    else:  # Spot, scaled to 100 mm by MeshLab's scaling filter
        ms.load_new_mesh(str(SPOT))
        box = ms.current_mesh().bounding_box()
        ms.apply_filter("compute_matrix_from_scaling_or_normalization",
                        axisx=100.0 / max(box.dim_x(), box.dim_y(), box.dim_z()), uniformflag=True, freeze=True)
    return ms


def core_result(ms, layer: int, **options):
    """The same slicing straight through core, on the layer as intake reads it."""
    m = ms.mesh(layer)
    mesh = from_arrays(m.vertex_matrix(), m.face_matrix())
    return slice_paths(mesh.vertices, mesh.faces, PathsOptions(**options))


@pytest.fixture(scope="module", params=["vase", "spot"])
def sliced(request, tmp_path_factory):
    """(model, MeshSet, report, core's PathsResult) for the default options."""
    ms = load(request.param, tmp_path_factory.mktemp(request.param))
    report = paths(ms)
    return request.param, ms, report, core_result(ms, report["layer"])


def test_the_edge_layer_has_an_edge_per_path_segment(sliced):
    model, ms, report, result = sliced
    assert ms.current_mesh_id() == report["layer"] == 0 and not ms.is_mesh_visible(0)
    assert paths_layers(ms) == [report["paths_layer"], report["segmentation_layer"]]
    stem = "vase" if model == "vase" else "spot"
    assert [ms.mesh(i).label() for i in paths_layers(ms)] == [f"{stem}_paths", f"{stem}_segmentation"]
    m = ms.mesh(report["paths_layer"])
    assert m.face_number() == 0 and report["layers"] == len(result.layers) > 10
    assert m.edge_number() == report["edges"] == len(result.segments())
    assert m.vertex_number() == report["points"] == sum(len(p.points) for l in result.layers for p in l.polylines)
    edges = m.edge_matrix()
    assert np.array_equal(m.vertex_matrix()[edges].reshape(-1, 2, 3), result.segments())   # in print order


def test_the_path_vertices_lie_on_the_surface(sliced):
    _, ms, report, _ = sliced
    source = ms.mesh(report["layer"])
    surface = trimesh.Trimesh(source.vertex_matrix(), source.face_matrix(), process=False)
    _, distance, _ = surface.nearest.on_surface(ms.mesh(report["paths_layer"]).vertex_matrix())
    assert distance.max() < 1e-6


def test_quality_is_the_layer_height_and_colours_follow_it(sliced):
    _, ms, report, result = sliced
    m = ms.mesh(report["paths_layer"])
    heights = np.concatenate([d.height for l in result.layers for d in l.data])
    q = m.vertex_scalar_array()
    assert np.allclose(q, heights, rtol=0, atol=1e-12)
    assert q.min() == pytest.approx(report["layer_height_mm"]["min"], abs=1e-4)
    assert q.max() == pytest.approx(report["layer_height_mm"]["max"], abs=1e-4)
    expected = height_colors(q, 0.6, 2.0)
    assert np.array_equal(np.round(m.vertex_color_matrix()[:, :3] * 255).astype(int), expected.astype(int))
    layer = m.vertex_custom_scalar_attribute_array("layer")
    assert np.array_equal(layer, np.concatenate([np.full(len(p.points), k) for k, l in enumerate(result.layers)
                                                 for p in l.polylines]))
    up = m.vertex_custom_point_attribute_matrix("up")
    assert np.allclose(np.linalg.norm(up, axis=1), 1.0)


def test_the_segmentation_layer_holds_part_and_field(sliced):
    _, ms, report, result = sliced
    m = ms.mesh(report["segmentation_layer"])
    assert (m.vertex_number(), m.face_number()) == (report["mesh"]["vertices"], report["mesh"]["faces"])
    assert np.all(m.vertex_custom_scalar_attribute_array("part") == 0) and report["parts"] == 1
    assert np.allclose(m.vertex_custom_scalar_attribute_array("field"), result.field)
    assert np.allclose(m.vertex_scalar_array(), result.field)


def test_partition_saddles_output_dir_and_a_second_run_replacing_the_layers(tmp_path):
    ms = load("spot", tmp_path)
    first = paths(ms)
    out = tmp_path / "out"
    report = paths(ms, partition_saddles=True, layer_height=1.2, output_dir=str(out), png=True)
    assert not {first["paths_layer"], first["segmentation_layer"]} & set(tf.layer_ids(ms))
    assert report["parts"] > 1 and report["options"]["partition_saddles"]
    seg = ms.mesh(report["segmentation_layer"])
    assert set(np.unique(seg.vertex_custom_scalar_attribute_array("part"))) == set(map(float, range(report["parts"])))
    assert len(np.unique(seg.vertex_color_matrix(), axis=0)) == report["parts"]
    for name in ("paths.json", "paths.csv", "paths.obj", "segmentation.ply", "report.json", "paths.png"):
        assert (out / name).is_file(), name
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["layers"] == report["layers"] and on_disk["points"] == report["points"]
    with open(out / "paths.csv") as fh:
        rows = list(csv.DictReader(fh))
    m = ms.mesh(report["paths_layer"])
    assert len(rows) == m.vertex_number()
    assert np.allclose([float(r["layer_height"]) for r in rows], m.vertex_scalar_array(), atol=6e-5)
    assert np.allclose([[float(r[c]) for c in "xyz"] for r in rows], m.vertex_matrix(), atol=6e-5)


def test_runs_from_a_script_with_a_targets_file(tmp_path):
    ms = load("vase", tmp_path)
    top = ms.current_mesh().vertex_matrix()
    rim = top[top[:, 2] > top[:, 2].max() - 1e-6][::4]
    (tmp_path / "targets.json").write_text(json.dumps([rim.tolist()]))
    (step,) = tf.run_script(ms, [{"filter": "paths", "params": {"targets": str(tmp_path / "targets.json"),
                                                                 "union": "smooth", "max_height": 2.5}}])
    result = step["result"]
    assert result["options"]["union"] == "smooth" and len(result["targets"]) == 1
    assert ms.mesh(result["paths_layer"]).edge_number() == result["edges"] > 0


@pytest.mark.parametrize("params, parameter, words", [
    ({"layer_height": 0.0}, "layer_height", "> 0"),
    ({"min_height": 2.5}, "min_height", "above 'max_height'"),
    ({"layer_height": 3.0}, "layer_height", "outside ['min_height', 'max_height']"),
    ({"union": "max"}, "union", "'min', 'smooth'"),
    ({"radius": -1.0}, "radius", "> 0 mm"),
    ({"base": "nowhere.json"}, "base", "'auto', 'zmin' or an existing JSON file"),
    ({"targets": "nowhere.json"}, "targets", "names no file"),
    ({"png": True}, "png", "needs output_dir"),
    ({"layer_hieght": 1.0}, "layer_hieght", "did you mean 'layer_height'"),
])
def test_bad_parameters_name_the_parameter_before_any_work(tmp_path, params, parameter, words):
    ms = load("vase", tmp_path)
    with pytest.raises(FilterParameterError) as err:
        paths(ms, **params)
    assert err.value.parameter == parameter and words in str(err.value), str(err.value)
    assert "--" not in str(err.value) and ms.mesh_number() == 1


def test_a_bad_targets_file_is_refused_naming_targets(tmp_path):
    ms = load("vase", tmp_path)
    (tmp_path / "t.json").write_text("[[1, 2]]")
    with pytest.raises(FilterParameterError) as err:
        paths(ms, targets=str(tmp_path / "t.json"))
    assert err.value.parameter == "targets" and "[x, y, z]" in str(err.value) and "--" not in str(err.value)
    assert ms.mesh_number() == 1
