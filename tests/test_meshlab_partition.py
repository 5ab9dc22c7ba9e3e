"""The pymeshlab partition filter: part layers that are closed solids adding up to the model, in
print orientation or model position, the CLI's files, errors naming the parameter, scripts.

Spot (tests/data) scaled to 150 mm by MeshLab's own scaling filter; a partition takes about 2 s on
two cores. Never imports FreeCAD: pymeshlab cannot share a process with it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]')")
pytest.importorskip("manifold3d", reason="partitioning needs manifold3d")
trimesh = pytest.importorskip("trimesh")

import meshlab_filters as tf  # noqa: E402
from core.errors import TesseraError  # noqa: E402
from core.mesh.models import icosphere  # noqa: E402
from meshlab_filters.partition import partition, partition_layers  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

SPOT = Path(__file__).resolve().parent / "data" / "spot.obj"
SIZE = 150.0


def spot_meshset() -> "pymeshlab.MeshSet":
    """Spot loaded by pymeshlab and scaled to 150 mm (largest extent) by its native filter."""
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SPOT))
    box = ms.current_mesh().bounding_box()
    ms.apply_filter("compute_matrix_from_scaling_or_normalization",
                    axisx=SIZE / max(box.dim_x(), box.dim_y(), box.dim_z()), uniformflag=True, freeze=True)
    return ms


def labels(ms) -> list[str]:
    return [ms.mesh(i).label() for i in tf.layer_ids(ms)]


def measures(ms, layer: int) -> tuple[dict, dict]:
    current = ms.current_mesh_id()
    ms.set_current_mesh(layer)
    try:
        return ms.get_topological_measures(), ms.get_geometric_measures()
    finally:
        ms.set_current_mesh(current)


@pytest.fixture(scope="module")
def printed():
    """(MeshSet, report, the model's volume mm^3 measured by MeshLab) for the default partition."""
    ms = spot_meshset()
    assert max(ms.current_mesh().bounding_box().dim_x(), ms.current_mesh().bounding_box().dim_y(),
               ms.current_mesh().bounding_box().dim_z()) == pytest.approx(SIZE)
    volume = ms.get_geometric_measures()["mesh_volume"]
    return ms, partition(ms), volume


def test_one_closed_manifold_layer_per_part_whose_volumes_add_up_to_the_model(printed):
    ms, report, volume = printed
    n = report["totals"]["parts"]
    assert n >= 2 and [e["label"] for e in report["part_layers"]] == [f"spot_part_{k:02d}" for k in range(n)]
    assert labels(ms) == ["spot.obj"] + [f"spot_part_{k:02d}" for k in range(n)]
    assert ms.current_mesh_id() == report["layer"] == 0 and not ms.is_mesh_visible(0)
    assert partition_layers(ms) == [e["layer"] for e in report["part_layers"]]
    total = 0.0
    for entry, made in zip(report["parts"], report["part_layers"]):
        topo, geo = measures(ms, made["layer"])
        assert topo["boundary_edges"] == 0 and topo["is_mesh_two_manifold"], made["label"]
        assert topo["non_two_manifold_vertices"] == 0 and topo["connected_components_number"] == 1, made["label"]
        m = ms.mesh(made["layer"])
        assert trimesh.Trimesh(m.vertex_matrix(), m.face_matrix(), process=False).is_watertight, made["label"]
        assert geo["mesh_volume"] == pytest.approx(entry["volume_mm3"], rel=1e-6), made["label"]
        total += geo["mesh_volume"]
    assert total == pytest.approx(volume, rel=0.005)
    assert report["totals"]["model_volume_mm3"] == pytest.approx(volume, rel=0.005)


def test_print_orientation_is_the_default_each_part_on_the_plate_laid_out_along_x(printed):
    ms, report, _ = printed
    assert report["position"] == "print" and report["output_dir"] is None
    shifts = []
    for entry, made in zip(report["parts"], report["part_layers"]):
        m = ms.mesh(made["layer"])
        v = m.vertex_matrix()
        assert v.min(axis=0) == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)            # the box corner on z = 0
        assert np.ptp(v, axis=0) == pytest.approx(entry["bbox_mm"], abs=2e-3)       # as the report places it
        matrix = m.transform_matrix()
        assert np.allclose(matrix[:3, :3], np.eye(3)) and matrix[1, 3] == matrix[2, 3] == 0
        shifts.append((matrix[0, 3], entry["bbox_mm"][0]))
    for (x0, w0), (x1, _) in zip(shifts, shifts[1:]):                             # side by side, no overlap
        assert x1 >= x0 + w0
    part = [ms.mesh(e["layer"]).vertex_custom_scalar_attribute_array("part") for e in report["part_layers"]]
    assert [set(p) for p in part] == [{float(k)} for k in range(len(part))]
    colours = [tuple(np.unique(ms.mesh(e["layer"]).vertex_color_matrix(), axis=0)[0]) for e in report["part_layers"]]
    assert len(set(colours)) == len(colours)                                        # one colour per part
    json.dumps(report)


def test_model_position_with_output_dir_replaces_the_layers_and_writes_the_cli_files(tmp_path):
    ms = spot_meshset()
    first = partition(ms, runs=50)
    box = ms.current_mesh().bounding_box()
    report = partition(ms, runs=50, position="model", output_dir=str(tmp_path / "out"), png=True)
    assert not {e["layer"] for e in first["part_layers"]} & set(tf.layer_ids(ms))     # replaced
    assert labels(ms) == ["spot.obj"] + [e["label"] for e in report["part_layers"]]
    lo, hi = np.array(box.min()), np.array(box.max())
    total = 0.0
    for made in report["part_layers"]:
        v = ms.mesh(made["layer"]).vertex_matrix()
        assert (v.min(axis=0) >= lo - 1e-6).all() and (v.max(axis=0) <= hi + 1e-6).all()   # where it is in the model
        total += measures(ms, made["layer"])[1]["mesh_volume"]
    assert total == pytest.approx(report["totals"]["model_volume_mm3"], rel=0.005)
    out = tmp_path / "out"
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["parts"] == report["parts"]
    assert on_disk["totals"] == report["totals"] and report["output_dir"] == str(out)
    for p in report["parts"]:
        stl = trimesh.load(p["file"], force="mesh")
        assert stl.is_watertight and stl.volume == pytest.approx(p["volume_mm3"], rel=1e-3)
    assert (out / "skeleton.obj").is_file() and (out / "preview.png").is_file()


def test_runs_from_a_script_and_is_listed(tmp_path):
    ms = spot_meshset()
    steps = [{"filter": "partition", "params": {"runs": 30, "overhang": 50.0}}]
    (result,) = tf.run_script(ms, steps)
    assert result["filter"] == "partition" and result["result"]["parameters"]["overhang_deg"] == 50.0
    assert len(partition_layers(ms)) == result["result"]["totals"]["parts"]
    assert "partition" in tf.load_all() and "\tposition : str = 'print'" in tf.format_filter_list("partition")


@pytest.mark.parametrize("params, parameter, words", [
    ({"overhang": 90.0}, "overhang", "between 0 and 90"),
    ({"overhang": -5.0}, "overhang", "a number in [0, 90]"),
    ({"runs": 0}, "runs", "an integer in [1, 100000]"),
    ({"seed": -1}, "seed", ">= 0"),
    ({"build_x": 200.0}, "build_y", "all three"),
    ({"build_x": 200.0, "build_y": 0.0, "build_z": 200.0}, "build_y", "> 0 mm"),
    ({"connector": "glue"}, "connector", "unknown connector"),
    ({"position": "side"}, "position", "'print', 'model'"),
    ({"png": True}, "png", "needs output_dir"),
    ({"ovrhang": 40.0}, "ovrhang", "did you mean 'overhang'"),
])
def test_bad_parameters_name_the_parameter_before_any_work(params, parameter, words):
    v, f = icosphere(2)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32)), "ico")
    with pytest.raises(FilterParameterError) as err:
        partition(ms, **params)
    assert err.value.parameter == parameter and f"'{parameter}'" in str(err.value)
    assert words in str(err.value) and "--" not in str(err.value)
    assert ms.mesh_number() == 1


def test_output_dir_naming_a_file_is_refused(tmp_path):
    ms = spot_meshset()
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(FilterParameterError) as err:
        partition(ms, output_dir=str(tmp_path / "f.txt"))
    assert err.value.parameter == "output_dir" and ms.mesh_number() == 1


def test_a_surface_without_volume_is_refused_and_nothing_is_added():
    ms = pymeshlab.MeshSet()
    v = np.array([[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]], dtype=float)
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)), "sheet")
    with pytest.raises(TesseraError, match="^partition: "):
        partition(ms, runs=10)
    assert ms.mesh_number() == 1 and partition_layers(ms) == []
    with pytest.raises(TesseraError, match="holds no mesh"):
        partition(pymeshlab.MeshSet())
