"""Fabrication stage by stage in FreeCAD: Cuts -> Connectors -> Labels -> Build (api.make_cuts,
make_connectors, make_labels, make_build), headless.

One script (this venv's Python with ``import_freecad()``) grows 8 cells on a test model (the
generated genus-1 ring arm of tests/shapes.py, in place of the rocker arm, scaled to 200 mm: under
a third of the bunny's triangles, for the suite's time), decomposes, runs the four stages and,
for comparison, the one-object Fabrication with the same parameters; then changes one stage's parameter at a time and records which stages ran again;
saves. A second process reopens the document: nothing runs, the Build exports the same parts.
Last, ``api.remove`` of the Cuts removes every stage after it and everything they generated.
"""

from __future__ import annotations

import json
import sys

import pytest

from conftest import model_path
from test_freecad_addon import ROOT, _run
from test_freecad_tessellation import _env, _result

from freecad_workbench.freecad_import import find_freecad_lib

BUILD_VOLUME = (380.0, 284.0, 380.0)  # HP 5200
SIZE = 200.0  # mm: the model's largest extent

COMMON = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api

def runs(*objs):
    return [o.Runs for o in objs]

def part_volumes(labels):
    return {c.PartName: round(c.Mesh.Volume, 3) for c in labels.Group}
"""

BUILD = COMMON + r"""
FCSTD, RESULT = sys.argv[1:3]
BUILD_VOLUME = tuple(json.loads(sys.argv[3]))
MODEL, SIZE = sys.argv[4], float(sys.argv[5])
out = {}
try:
    from core.errors import ParameterError
    from core.mesh.intake import load_mesh
    from freecad_workbench.features.meshconv import freecad_mesh

    mesh = load_mesh(MODEL)
    v = mesh.vertices - mesh.vertices.min(axis=0)
    doc = App.newDocument("Stages")
    source = doc.addObject("Mesh::Feature", "Model")
    source.Mesh = freecad_mesh(v * (SIZE / float(v.max(axis=0).max())), mesh.faces)
    tess = api.make_tessellation(doc, source, cells=8, placement="voxel", backend="auto")
    dec = api.make_decomposition(tess)
    doc.recompute()
    out["dec_status"] = dec.Status
    n_before = len(doc.Objects)
    bad = {}
    for what, call in (("connectors_of_dec", lambda: api.make_connectors(dec)),
                       ("bad_volume", lambda: api.make_cuts(dec, build_volume=(0, 1, 1))),
                       ("bad_adjustment", lambda: api.make_cuts(dec, adjustments=["3-x"]))):
        try:
            call()
        except ParameterError as exc:
            bad[what] = str(exc)
    out["bad"] = bad
    out["added_by_bad_calls"] = len(doc.Objects) - n_before
    cuts = api.make_cuts(dec, cuts="all", build_volume=BUILD_VOLUME)
    con = api.make_connectors(cuts, connector="snap")
    lab = api.make_labels(con)
    build = api.make_build(lab, build_volume=BUILD_VOLUME, spacing=3.0)
    doc.recompute()
    stages = (cuts, con, lab, build)
    out["status"] = [o.Status for o in stages]
    out["runs"] = runs(*stages)
    out["counts"] = {"cuts": cuts.CutCount, "pieces": cuts.PieceCount, "joined": con.ConnectorsJoined,
                     "parts": lab.PartCount, "shells": lab.ShellCount, "builds": build.BuildCount,
                     "density": build.Density}
    out["volumes"] = part_volumes(lab)
    out["solid"] = all(c.Mesh.isSolid() and not c.Mesh.hasNonManifolds() for c in lab.Group)
    out["links"] = [[c.TypeId, c.LinkedObject.Name in [p.Name for p in lab.Group]]
                    for g in build.Group for c in g.Group]
    out["connector_solids"] = len(con.Group)
    out["cut_slabs"] = [c.Shape.isValid() and c.Shape.Volume > 0 for c in cuts.Group]

    fab = api.make_fabrication(dec, build_volume=BUILD_VOLUME, cuts="all", connector="snap", spacing=3.0)
    doc.recompute()
    parts_group = [g for g in fab.Group if g.TesseraKey == "parts"][0]
    out["fab_volumes"] = {c.PartName: round(c.Mesh.Volume, 3) for c in parts_group.Group}
    out["fab_builds"] = fab.BuildCount

    doc.recompute()
    out["runs_unchanged"] = runs(*stages)
    build.Spacing = 5.0
    doc.recompute()
    out["runs_after_spacing"] = runs(*stages)
    out["spacing_status"] = build.Status
    con.Connector = "pin"
    doc.recompute()
    out["runs_after_connector"] = runs(*stages)
    out["pin_status"] = con.Status
    first = json.loads(cuts.Report)["cuts"]
    enabled = [c for c in first if c["enabled"]]
    a, b = enabled[0]["cells"]
    api.adjust_cut(cuts, (a, b), enabled=False)
    out["runs_after_adjust"] = runs(*stages)
    out["cut_count_after_adjust"] = [len(enabled), cuts.CutCount]
    cuts.CutAdjustments = []  # everything back as it was: one more run of each stage
    con.Connector = "snap"
    build.Spacing = 3.0
    doc.recompute()
    out["final_runs"] = runs(*stages)
    out["final_volumes"] = part_volumes(lab)
    doc.saveAs(FCSTD)
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""

REOPEN = COMMON + r"""
FCSTD, RESULT, EXPORT = sys.argv[1:4]
out = {}
try:
    doc = App.openDocument(FCSTD)
    cuts, con, lab, build = (doc.getObject(n) for n in ("Cuts", "Connectors", "Labels", "Build"))
    out["recompute"] = doc.recompute()
    out["runs"] = runs(cuts, con, lab, build)
    out["volumes"] = part_volumes(lab)
    report = api.export_fabrication(build, EXPORT)
    out["export"] = {"parts": report["parts"], "files": sorted(os.listdir(EXPORT)),
                     "connector": report["parameters"]["connector"]}
    rows = json.load(open(os.path.join(EXPORT, "parts.json")))
    out["export_volumes"] = {r["name"]: round(r["volume_mm3"], 3) for r in rows}
    n_before = len(doc.Objects)
    generated = sum(1 for o in doc.Objects if "TesseraKey" in o.PropertiesList)
    out["removed"] = api.remove(cuts)
    out["objects"] = [n_before, len(doc.Objects), generated]
    out["left"] = sorted(o.Name for o in doc.Objects if "TesseraKey" in o.PropertiesList
                         and not o.Name.startswith(("Decomposition", "Fabrication")))
    out["remaining_features"] = sorted(o.Label for o in doc.Objects if "Proxy" in o.PropertiesList)
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install freecad-python3)")
    for module in ("manifold3d", "cadquery", "pyamg"):
        pytest.importorskip(module, reason=f"fabrication needs {module}")
    model = model_path("ring-arm")
    work = tmp_path_factory.mktemp("fc_stages")
    (work / "home").mkdir()
    env = _env(work / "home", TESSERA_ROOT=str(ROOT))
    (work / "build.py").write_text(BUILD)
    (work / "reopen.py").write_text(REOPEN)
    fcstd = work / "stages.FCStd"
    run = _run([sys.executable, str(work / "build.py"), str(fcstd), str(work / "build.json"),
                json.dumps(BUILD_VOLUME), str(model), str(SIZE)], env, work, timeout=600)
    built = _result(work / "build.json", run)
    run2 = _run([sys.executable, str(work / "reopen.py"), str(fcstd), str(work / "reopen.json"),
                 str(work / "export")], env, work, timeout=300)
    reopened = _result(work / "reopen.json", run2)
    return built, reopened


def dec_ok(built) -> bool:
    return built["dec_status"].startswith("ok: 8 shells")


def test_the_four_stages_make_the_fabrications_parts(chain):
    built, _ = chain
    assert all(s.startswith("ok") for s in built["status"]), built["status"]
    assert built["runs"] == [1, 1, 1, 1]
    c = built["counts"]
    assert dec_ok(built), built["dec_status"]
    assert c["cuts"] >= 1 and c["pieces"] >= 2 and c["joined"] >= 1 and c["shells"] == 8
    assert c["parts"] == 8 + c["pieces"] and c["builds"] >= 1 and 0 < c["density"] < 1
    assert built["solid"], "every part is a closed manifold solid"
    assert built["volumes"] == pytest.approx(built["fab_volumes"]) and len(built["volumes"]) == c["parts"], \
        "the stages make what the one-object Fabrication makes"
    assert built["links"] and all(t == "App::Link" and ok for t, ok in built["links"])
    assert len(built["links"]) == c["parts"], "every part placed once"
    assert built["connector_solids"] >= 2 * c["joined"]  # a snap: its two halves and all(built["cut_slabs"])
    assert set(built["bad"]) == {"connectors_of_dec", "bad_volume", "bad_adjustment"}, built["bad"]
    assert "not a Tessera cuts object" in built["bad"]["connectors_of_dec"]
    assert "build_volume" in built["bad"]["bad_volume"] and "3-x" in built["bad"]["bad_adjustment"]
    assert built["added_by_bad_calls"] == 0


def test_a_change_recomputes_from_its_stage_on(chain):
    built, _ = chain
    assert built["runs_unchanged"] == [1, 1, 1, 1], "an unchanged recompute runs nothing"
    assert built["runs_after_spacing"] == [1, 1, 1, 2], "Spacing: only the packing again"
    assert built["spacing_status"].startswith("ok")
    assert built["runs_after_connector"] == [1, 2, 2, 3], "Connector: joined, numbered, packed again"
    assert built["pin_status"].startswith("ok")
    assert built["runs_after_adjust"] == [2, 3, 3, 4], "a cut switched off: all four again"
    before, after = built["cut_count_after_adjust"]
    assert after == before - 1, "the cut switched off by hand"
    assert built["final_runs"] == [3, 4, 4, 5]
    assert built["final_volumes"] == pytest.approx(built["volumes"]), "set back, the same parts again"


def test_reopened_stages_do_not_run_and_export_the_same_parts(chain):
    built, reopened = chain
    assert reopened["runs"] == built["final_runs"], "reopening runs no stage"
    assert reopened["volumes"] == pytest.approx(built["final_volumes"])
    assert reopened["export"]["parts"] == len(built["final_volumes"])
    assert reopened["export"]["connector"] == "snap"
    assert {"parts", "builds", "parts.csv", "parts.json", "assembly.md", "report.json"} <= \
        set(reopened["export"]["files"])
    assert reopened["export_volumes"] == pytest.approx(built["final_volumes"], rel=1e-3)


def test_removing_the_cuts_removes_the_stages_after_it_and_their_parts(chain):
    _, reopened = chain
    assert reopened["removed"] == ["Build", "Labels", "Connectors", "Cuts"], reopened["removed"]
    before, after, generated = reopened["objects"]
    assert reopened["left"] == [], "no generated part left behind"
    assert "Decomposition" in reopened["remaining_features"] and "Fabrication" in reopened["remaining_features"]
    assert not {"Cuts", "Connectors", "Labels", "Build"} & set(reopened["remaining_features"])
