"""The pymeshlab analyse filter: a FEM study (gmsh, CalculiX) of the part layers decompose added, the
displacement on each part layer as quality and colour, the report, errors naming the parameter.

Spot (tests/data) scaled to 100 mm by MeshLab's own filter, 8 cells, 4 mm tetrahedra: about 35 s
on two cores (the decomposition and the equal-volume skin, then the decomposition again). Needs
gmsh (pip) and ccx (CalculiX).
Never imports FreeCAD: pymeshlab cannot share a process with it.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]')")
pytest.importorskip("gmsh", reason="the analysis meshes with gmsh (pip install gmsh)")
pytest.importorskip("manifold3d", reason="decomposition needs manifold3d")
if shutil.which("ccx") is None:
    pytest.skip("the analysis solves with CalculiX: install calculix-ccx (ccx)", allow_module_level=True)

import meshlab_filters as tf  # noqa: E402
from core.analysis.pictures import colour_map  # noqa: E402
from core.errors import TesseraError  # noqa: E402
from meshlab_filters.analyse import analyse, surface_values  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

SPOT = Path(__file__).resolve().parent / "data" / "spot.obj"
CELLS = 8
ELEMENT = 4.0


def labels(ms) -> list[str]:
    return [ms.mesh(i).label() for i in tf.layer_ids(ms)]


def snapshot(ms, report) -> dict:
    """What the part layers hold after a run (the next run replaces them)."""
    layers = []
    for e in report["part_layers"]:
        m = ms.mesh(e["layer"])
        layers.append({"label": m.label(), "quality": m.vertex_scalar_array(), "zmin": m.vertex_matrix()[:, 2].min(),
                       "displacement": m.vertex_custom_scalar_attribute_array("displacement"),
                       "cell": m.vertex_custom_scalar_attribute_array("cell"),
                       "rgb": np.round(m.vertex_color_matrix()[:, :3] * 255).astype(int)})
    return {"layers": layers, "part_layers": tf.part_layers(ms), "current": ms.current_mesh_id(), "labels": labels(ms)}


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    """Spot decomposed and analysed by the filters, then analysed again with output_dir and png.

    Returns {"layer", "before" (labels and cell ids of decompose's part layers), "top" (the load
    point), "report", "after" (snapshot), "errors" (load off the model, fixed region below it),
    "again" (the second report), "after_again", "out"}."""
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SPOT))
    box = ms.current_mesh().bounding_box()
    ms.apply_filter("compute_matrix_from_scaling_or_normalization",
                    axisx=100.0 / max(box.dim_x(), box.dim_y(), box.dim_z()), uniformflag=True, freeze=True)
    layer = tf.tessellate(ms, cells=CELLS, backend="numpy")["layer"]
    parts = tf.decompose(ms, backend="numpy")["part_layers"]
    before = [(ms.mesh(e["layer"]).label(), e["cell_id"]) for e in parts]
    v = ms.mesh(layer).vertex_matrix()
    top = tuple(v[np.argmax(v[:, 2])])                      # the load on the highest point, pushing down
    errors = []
    for params in ({"at": (top[0] + 500.0, top[1], top[2])}, {"at": top, "fix_below": -50.0}):
        with pytest.raises(FilterParameterError) as err:    # checked before any meshing: nothing changes
            analyse(ms, element_size=ELEMENT, **params)
        errors.append(err.value)
    assert tf.part_layers(ms) == [e["layer"] for e in parts] and ms.current_mesh_id() == layer
    report = analyse(ms, at=top, element_size=ELEMENT)
    after = snapshot(ms, report)
    out = tmp_path_factory.mktemp("study")
    again = analyse(ms, at=top, preview=True, equal_volume_skin=False, output_dir=str(out), png=True)
    return {"layer": layer, "before": before, "top": top, "report": report, "after": after, "errors": errors,
            "again": again, "after_again": snapshot(ms, again), "out": out}


def test_the_report_has_the_decomposition_and_a_skin_with_positive_finite_displacements(studied):
    report, top = studied["report"], studied["top"]
    kinds = [(c["name"], c["kind"]) for c in report["configurations"]]
    assert kinds[0] == ("decomposition", "decomposition") and [k for _, k in kinds[1:]] == ["skin"]
    assert report["element_size_mm"] == ELEMENT and report["load_case"]["at_mm"] == pytest.approx(top)
    zmin = min(entry["zmin"] for entry in studied["after"]["layers"])
    assert report["load_case"]["force_n"] == 10.0 and report["load_case"]["fix_below_mm"] == pytest.approx(zmin + 1.0)
    for c in report["configurations"]:
        assert np.isfinite(c["max_displacement_mm"]) and c["max_displacement_mm"] > 0, c["name"]
        assert 0 < c["mean_displacement_mm"] < c["max_displacement_mm"] and c["max_von_mises_mpa"] > 0
        assert c["nodes"] > 0 and c["elements"] > 0 and c["left_out"] == [] and c["files"] == {}
    assert report["layer"] == studied["layer"] and report["output_dir"] is None


def test_each_part_layer_carries_the_displacement_as_quality_and_colour(studied):
    report, after = studied["report"], studied["after"]
    made = report["part_layers"]
    assert [(e["name"], e["cell_id"]) for e in made] == studied["before"]          # same parts, same cells
    assert after["part_layers"] == [e["layer"] for e in made] and after["current"] == studied["layer"]
    assert after["labels"][2:] == [name for name, _ in studied["before"]]
    decomposition = report["configurations"][0]["max_displacement_mm"]
    for entry, layer in zip(made, after["layers"]):
        q = layer["quality"]
        assert layer["label"] == entry["name"]
        assert np.isfinite(q).all() and (q >= 0).all() and q.max() > 0, entry["name"]
        assert np.array_equal(layer["displacement"], q) and np.all(layer["cell"] == entry["cell_id"])
        assert entry["max_displacement_mm"] == pytest.approx(q.max())
        assert np.array_equal(layer["rgb"], colour_map(q, decomposition).astype(int))
    top = max(layer["quality"].max() for layer in after["layers"])
    assert top == pytest.approx(decomposition, rel=0.05)


def test_a_second_run_with_output_dir_replaces_the_layers_and_keeps_the_study(studied):
    again, out, after = studied["again"], studied["out"], studied["after_again"]
    assert [c["kind"] for c in again["configurations"]] == ["decomposition"] and again["element_size_mm"] == 4.0
    assert not set(after["part_layers"]) & set(studied["after"]["part_layers"])   # new layers, same labels
    assert after["labels"] == studied["after"]["labels"] and after["current"] == studied["layer"]
    assert [e["cell_id"] for e in again["part_layers"]] == [cell for _, cell in studied["before"]]
    assert all(np.all(layer["cell"] == cell) for layer, (_, cell) in zip(after["layers"], studied["before"]))
    assert (out / "report.json").is_file() and Path(again["picture"]).is_file() and again["output_dir"] == str(out)
    assert Path(again["configurations"][0]["files"]["deck"]).is_file()
    top = max(layer["quality"].max() for layer in after["layers"])
    assert top == pytest.approx(again["configurations"][0]["max_displacement_mm"], rel=0.05)


def test_a_load_off_the_model_or_below_it_is_refused_naming_the_parameter(studied):
    off, low = studied["errors"]
    assert off.parameter == "at" and "off the model" in str(off) and "--" not in str(off)
    assert low.parameter == "fix_below" and "lowest point" in str(low) and "--" not in str(low)


def test_surface_values_interpolate_on_the_nearest_triangle():
    vertices = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], dtype=float)
    values = np.array([0.0, 1.0, 2.0])
    points = np.array([[0, 0, 3], [10, 0, -1], [2.5, 5, 0], [-5, -5, 0]], dtype=float)
    got = surface_values(points, vertices, np.array([[0, 1, 2]]), values)
    assert got == pytest.approx([0.0, 1.0, 0.25 + 1.0, 0.0])


@pytest.mark.parametrize("params, parameter, words", [
    ({}, "at", "is required"),
    ({"at": [0, 0]}, "at", "three finite numbers"),
    ({"at": (0, 0, 0), "load": 0.0}, "load", "> 0 N"),
    ({"at": (0, 0, 0), "radius": -1.0}, "radius", "> 0 mm"),
    ({"at": (0, 0, 0), "direction": (0, 0, 0)}, "direction", "not all zero"),
    ({"at": (0, 0, 0), "element_size": 0.0}, "element_size", "> 0 mm"),
    ({"at": (0, 0, 0), "compare_skins": "thin"}, "compare_skins", "separated by commas"),
    ({"at": (0, 0, 0), "material": "steel"}, "material", "'pa12'"),
    ({"at": (0, 0, 0), "png": True}, "png", "needs output_dir"),
    ({"at": (0, 0, 0), "elment_size": 3.0}, "elment_size", "did you mean 'element_size'"),
])
def test_bad_parameters_name_the_parameter_before_any_work(params, parameter, words):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SPOT))  # no decomposition: the parameters are checked first
    with pytest.raises(FilterParameterError) as err:
        analyse(ms, **params)
    assert err.value.parameter == parameter and words in str(err.value) and "--" not in str(err.value)
    assert ms.mesh_number() == 1


def test_a_layer_without_a_decomposition_is_refused():
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SPOT))
    with pytest.raises(TesseraError, match="run tessellate and decompose first"):
        analyse(ms, at=(0, 0, 0))
    with pytest.raises(TesseraError, match="holds no mesh"):
        analyse(pymeshlab.MeshSet(), at=(0, 0, 0))
    listing = tf.format_filter_list("analyse")
    assert "analyse" in tf.load_all() and "\tat : tuple[float, float, float] (required)" in listing


def test_a_missing_solver_is_refused_before_any_work(monkeypatch):
    monkeypatch.setenv("TESSERA_CCX", "no-such-ccx")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SPOT))
    with pytest.raises(TesseraError, match="^analyse: CalculiX .ccx. was not found"):
        analyse(ms, at=(0, 0, 0))
    assert ms.mesh_number() == 1
