"""The pymeshlab fabricate filter: part layers, closed solids, agreement with core, errors, files, projects.

Runs on the built-in default model with 12 cells on the numpy backend with pin connectors (one
filter run, one core run and one re-run; the file takes about 60 s on two shared cores). Never imports FreeCAD:
pymeshlab cannot share a process with it.
"""

from __future__ import annotations

import csv
import faulthandler
import json
from functools import lru_cache

import numpy as np
import pytest

faulthandler.enable()

pymeshlab = pytest.importorskip("pymeshlab", reason="pymeshlab is not installed (pip install 'tessera[meshlab]'); "
                                "the MeshLab filters need it")
pytest.importorskip("manifold3d", reason="fabrication needs manifold3d (pip install manifold3d)")

import meshlab_filters as tf  # noqa: E402
from conftest import read_ply_vertices  # noqa: E402
from core.decomposition.decompose import decompose as core_decompose  # noqa: E402
from core.errors import ParameterError, TesseraError  # noqa: E402
from core.output.fabfiles import KIND_COLORS  # noqa: E402
from core.fabrication.fabricate import FabricateParams  # noqa: E402
from core.fabrication.fabricate import fabricate as core_fabricate  # noqa: E402
from core.fields import get_backend  # noqa: E402
from core.mesh.models import default_model, icosphere  # noqa: E402
from core.decomposition.parts import DecomposeParams  # noqa: E402
from core.tessellation.tessellate import MeshContext, TessellationOptions  # noqa: E402
from core.tessellation.tessellate import tessellate as core_tessellate  # noqa: E402
from core.output.fabfiles import fabrication_report  # noqa: E402
from meshlab_filters.fabricate import _parameter_error, fabricate, fabrication_layers  # noqa: E402
from meshlab_filters.registry import FilterParameterError  # noqa: E402

N_CELLS = 12
CONNECTOR = "pin"
EXTRA_KEYS = {"cells", "layer", "output_dir", "part_layers"}


@lru_cache(maxsize=None)
def vase() -> tuple[np.ndarray, np.ndarray]:
    return default_model()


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
def fabricated(tmp_path_factory):
    """The default model tessellated and fabricated by the filters, the folder written:
    (MeshSet, Tessera layer, report, output folder)."""
    out = tmp_path_factory.mktemp("fab") / "vase"
    ms = default_meshset()
    layer = tf.tessellate(ms, cells=N_CELLS, backend="numpy")["layer"]
    report = fabricate(ms, connector=CONNECTOR, backend="numpy", output_dir=str(out))
    return ms, layer, report, out


@pytest.fixture(scope="module")
def core_fab():
    """The same fabrication straight through core, as ``tessera fabricate`` makes it."""
    v, f = vase()
    backend = get_backend("numpy")
    tess = core_tessellate(MeshContext(v, f), TessellationOptions(cells=N_CELLS, backend="numpy"), backend=backend)
    dec = core_decompose(tess, DecomposeParams(), backend)
    return core_fabricate(dec, FabricateParams(connector=CONNECTOR))


# ------------------------------------------------------------------------------------ layers
def test_adds_one_layer_per_numbered_part(fabricated, core_fab):
    ms, layer, report, _ = fabricated
    names = [p.name for p in core_fab.parts]
    assert len(report["part_layers"]) == report["parts"] == len(names)
    assert ms.mesh_number() == 2 + report["parts"]  # the source, its Tessera layer, the parts
    assert labels(ms) == ["default", "default_cells"] + names
    assert [e["name"] for e in report["part_layers"]] == names
    assert all(n.startswith(("shell_", "junction_")) for n in names)
    assert ms.current_mesh_id() == layer == report["layer"] and not ms.is_mesh_visible(layer)
    assert fabrication_layers(ms) == [e["layer"] for e in report["part_layers"]]
    assert all(ms.is_mesh_visible(e["layer"]) for e in report["part_layers"])
    assert tf.part_layers(ms) == []  # decompose's own registry is untouched
    tf.session_of(ms)  # the session is untouched: edit and relax still work on it


def test_part_layers_are_closed_solids(fabricated):
    ms, layer, report, _ = fabricated
    try:
        for made in report["part_layers"]:
            ms.set_current_mesh(made["layer"])
            topo = ms.get_topological_measures()
            assert topo["boundary_edges"] == 0 and topo["is_mesh_two_manifold"], made["name"]
            assert topo["non_two_manifold_vertices"] == 0, made["name"]
            volume = ms.get_geometric_measures()["mesh_volume"]
            assert volume == pytest.approx(made["volume_mm3"], rel=1e-3, abs=0.01), made["name"]
    finally:
        ms.set_current_mesh(layer)


def test_cell_attribute_and_colours_follow_the_kind(fabricated):
    ms, layer, report, _ = fabricated
    ids = tf.editor_of(ms).cell_ids
    kinds = [e["kind"] for e in report["part_layers"]]
    assert kinds == ["shell"] * report["shells"] + ["junction"] * report["junctions"]
    for made in report["part_layers"]:
        m = ms.mesh(made["layer"])
        attr = m.vertex_custom_scalar_attribute_array(tf.CELL_ATTRIBUTE)
        expected = int(ids[made["cell"]]) if made["kind"] == "shell" else -1
        assert made["cell_id"] == expected and np.all(attr == expected), made["name"]
        colours = np.unique(m.vertex_color_matrix(), axis=0)
        assert len(colours) == 1
        assert np.array_equal(colours[0][:3], np.asarray(KIND_COLORS[made["kind"]]) / 255.0)
    assert sorted(e["cell_id"] for e in report["part_layers"] if e["kind"] == "shell") == sorted(map(int, ids))


# ------------------------------------------------------------------------------------ report
def test_report_agrees_with_core(fabricated, core_fab):
    _, _, report, _ = fabricated
    assert report["parts"] == len(core_fab.parts)
    assert report["shells"] == core_fab.kinds.count("shell") == N_CELLS
    assert report["junctions"] == core_fab.kinds.count("junction")
    assert [e["label"] for e in report["part_layers"]] == core_fab.labels
    assert [e["kind"] for e in report["part_layers"]] == core_fab.kinds
    assert [e["neighbours"] for e in report["part_layers"]] == core_fab.neighbours
    assert [e["volume_mm3"] for e in report["part_layers"]] == pytest.approx(
        [p.volume for p in core_fab.parts], rel=1e-6, abs=1e-3)
    assert len(report["builds"]) == len(core_fab.packing.builds)
    assert [e["build"] for e in report["part_layers"]] == [int(b) + 1 for b in core_fab.packing.build_of]
    expected = fabrication_report(core_fab)
    assert report["parameters"] == expected["parameters"]
    assert report["parameters"]["connector"] == CONNECTOR and report["decomposition"]["cells"] == N_CELLS
    assert [(c["cells"], c["enabled"], c["parts"], c["connector"]) for c in report["cuts"]] == \
        [(c["cells"], c["enabled"], c["parts"], c["connector"]) for c in expected["cuts"]]
    assert report["connectors_joined"] == expected["connectors_joined"]
    assert report["cells"] == N_CELLS
    json.dumps(report)  # JSON-ready without help


def test_report_has_the_keys_of_write_fabrication(fabricated, core_fab):
    _, _, report, out = fabricated
    bare = fabrication_report(core_fab)  # what fabricate returns without output_dir
    assert set(report) - EXTRA_KEYS == set(bare) | {"previews"}
    assert all(set(b) == set(bare["builds"][0]) | {"file"} for b in report["builds"])
    assert report["output_dir"] == str(out)


# ------------------------------------------------------------------------------------ files
def test_output_dir_holds_the_fabrication(fabricated):
    _, _, report, out = fabricated
    with open(out / "parts.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["label"] for r in rows] == [e["label"] for e in report["part_layers"]]
    builds = sorted(out.glob("builds/*.3mf"))
    assert len(builds) == len(report["builds"]) >= 1
    assert sorted(b["file"] for b in report["builds"]) == sorted(str(b) for b in builds)
    assert len(list(out.glob("parts/*.stl"))) == report["parts"]
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["parts"] == report["parts"] and on_disk["cuts"] == report["cuts"]


def test_export_project_loads_back(fabricated, tmp_path):
    ms, layer, report, _ = fabricated
    written = tf.export_project(ms, str(tmp_path / "vase.mlp"))
    assert ms.current_mesh_id() == layer
    names = [e["name"] for e in report["part_layers"]]
    back = pymeshlab.MeshSet()
    back.load_project(str(tmp_path / "vase.mlp"))
    assert labels(back) == ["default", "default_cells"] + names
    for made, entry, i in zip(report["part_layers"], written["layers"][2:], tf.layer_ids(back)[2:]):
        assert entry["id"] == made["layer"]
        assert back.mesh(i).vertex_number() == ms.mesh(made["layer"]).vertex_number()
        assert np.all(read_ply_vertices(tmp_path / entry["file"])["cell"] == made["cell_id"])


# ------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("params, parameter, words", [
    ({"build_x": -1.0}, "build_x", "> 0 mm"),
    ({"build_z": 0}, "build_z", "> 0 mm"),
    ({"build_y": "big"}, "build_y", "a number"),
    ({"connector": "glue"}, "connector", "unknown connector 'glue'"),
    ({"connector": "bolt:M9"}, "connector", "bolt size"),
    ({"spacing": -1.0}, "spacing", ">= 0"),
    ({"cuts": "no/such/cuts.json"}, "cuts", "'all', 'fit' or an existing cuts file"),
    ({"cuts": 3}, "cuts", "a string"),
    ({"labels": "yes"}, "labels", "True or False"),
    ({"border": 0}, "border", "> 0 mm"),
    ({"inlay": 0.3}, "inlay", "must exceed 'clearance'"),
    ({"backend": "cuda"}, "backend", "'auto', 'opencl', 'numpy'"),
    ({"conector": "pin"}, "conector", "did you mean 'connector'"),
])
def test_parameter_errors_name_the_parameter_before_any_work(params, parameter, words):
    ms = ico_meshset()  # no tessellation: the parameters are checked first
    with pytest.raises(FilterParameterError) as err:
        fabricate(ms, **params)
    assert isinstance(err.value, ValueError) and err.value.parameter == parameter
    assert err.value.filter == "fabricate"
    assert f"'{parameter}'" in str(err.value) and words in str(err.value) and "--" not in str(err.value)
    assert ms.mesh_number() == 1


def test_bad_cuts_files_and_output_dirs_are_refused_before_any_work(tmp_path):
    ms = ico_meshset()
    bad = tmp_path / "cuts.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(FilterParameterError, match="not a Tessera cuts file") as err:
        fabricate(ms, cuts=str(bad))
    assert err.value.parameter == "cuts"
    with pytest.raises(FilterParameterError, match="names a file") as err:
        fabricate(ms, output_dir=str(bad))
    assert err.value.parameter == "output_dir"
    assert ms.mesh_number() == 1 and not (tmp_path / "parts.csv").exists()


def test_core_errors_found_late_name_a_parameter():
    packing = ParameterError("part 0 (1) does not fit the build volume 10 x 20 x 30 mm in any of the 48 "
                             "orientations tried: laid flat it measures 94.2 x 29.9 x 30.9 mm; cut it into smaller "
                             "parts or use a larger build volume")
    err = _parameter_error(packing, (10.0, 20.0, 30.0))
    assert isinstance(err, FilterParameterError) and err.parameter == "build_x" and "build_x=10" in str(err)
    err = _parameter_error(ParameterError("cuts file: no arm between cells (1, 2) in this skeleton; was it "
                                          "written for another tessellation?"), (1.0, 1.0, 1.0))
    assert err.parameter == "cuts" and "another tessellation" in str(err)
    err = _parameter_error(ParameterError("a bolt of 200.0 mm is longer than the table (100 mm)"), (1.0, 1.0, 1.0))
    assert err.parameter == "connector"


def test_a_layer_without_a_tessellation_is_refused():
    ms = ico_meshset()
    with pytest.raises(TesseraError, match="^fabricate: .*run tessellate first"):
        fabricate(ms, backend="numpy")
    with pytest.raises(TesseraError, match="holds no mesh"):
        fabricate(pymeshlab.MeshSet())
    assert ms.mesh_number() == 1


def test_fabricate_is_listed():
    assert "fabricate" in tf.load_all() and "fabricate" in tf.FILTER_NAMES
    listing = tf.format_filter_list("fabricate")
    assert "\tconnector : str = 'snap'" in listing and "\tbuild_y : float = 284.0" in listing
    assert "\toutput_dir : str = ''" in listing


# ------------------------------------------------------------------------------------ re-runs (last: changes the
# module's MeshSet)
def test_running_again_replaces_the_part_layers(fabricated):
    ms, layer, first, _ = fabricated
    second = fabricate(ms, connector="none", labels=False, spacing=5.0, backend="numpy")
    assert ms.current_mesh_id() == layer and ms.mesh_number() == 2 + second["parts"]
    assert not {e["layer"] for e in first["part_layers"]} & set(tf.layer_ids(ms))
    assert fabrication_layers(ms) == [e["layer"] for e in second["part_layers"]]
    assert labels(ms) == ["default", "default_cells"] + [e["name"] for e in second["part_layers"]]
    assert second["parameters"]["connector"] == "none" and second["parameters"]["labels"] is False
    assert second["output_dir"] is None and "previews" not in second
    assert all("file" not in b for b in second["builds"])
    assert [e["label"] for e in second["part_layers"]] == [e["label"] for e in first["part_layers"]]
