"""Paths in FreeCAD (issue 24): ``api.make_paths`` slices a mesh object or a Decomposition's
surfaces into layers of Part wires, with the upper targets as movable objects.

One script (this venv's Python with ``import_freecad()``) slices the vase of ``core.paths.shapes``
(60 mm), moves its target, tries bad options, slices Spot at 100 mm and the shells of a small
decomposition, and saves; a second process reopens the document and recomputes.
"""

from __future__ import annotations

import sys

import pytest

from test_freecad_addon import ROOT, _isolated_env, _run, _skip_unless, _tessera_errors
from test_freecad_tessellation import GUI_EPILOGUE, GUI_PRELUDE, VENV, _env, _linked_home, _result

from freecad_workbench.freecad_import import find_freecad_lib

SCRIPT = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api
FCSTD, RESULT, SPOT = sys.argv[1:4]
out = {}

def child(p, key):
    return [c for c in p.Group if getattr(c, "TesseraKey", None) == key][0]

def layers_of(p):
    group = child(p, "layers")
    found, todo = [], list(group.Group)
    while todo:
        o = todo.pop(0)
        if o.TypeId == "App::DocumentObjectGroup":
            todo = list(o.Group) + todo
        else:
            found.append(o)
    return found

def targets_of(p):
    return child(p, "targets").Group

try:
    import numpy as np
    from core.errors import ParameterError
    from core.geometry.distance import TriangleDistance
    from core.mesh.intake import open_model
    from core.paths.shapes import vase
    from freecad_workbench.features.meshconv import freecad_mesh, mesh_arrays

    doc = App.newDocument("Paths")
    v, f = vase(height=60.0, edge=2.0)
    src = doc.addObject("Mesh::Feature", "Vase")
    src.Mesh = freecad_mesh(v, f)
    n0 = len(doc.Objects)
    bad = {}
    for what, kw in (("height", dict(layer_height=5.0)), ("minmax", dict(min_height=3.0, max_height=2.0)),
                     ("union", dict(union="max")), ("surface", dict(surface="shells")),
                     ("targets", dict(targets=[[1, 2]])), ("base", dict(base="nowhere.json"))):
        try:
            api.make_paths(src, **kw)
        except ParameterError as exc:
            bad[what] = str(exc)
    out["bad"], out["added_by_bad"] = bad, len(doc.Objects) - n0

    p = api.make_paths(src)
    doc.recompute()
    (surface, res), = api.paths_results(p)
    objs = layers_of(p)
    V, F = mesh_arrays(src.Mesh)
    dist = TriangleDistance(V[F], k=16)
    pts = np.array([(x.Point.x, x.Point.y, x.Point.z) for o in objs for x in o.Shape.Vertexes])
    out["vase"] = {
        "status": p.Status, "runs": p.Runs, "layers": p.LayerCount, "result_layers": len(res.layers),
        "objects": len(objs), "wires": [len(o.Shape.Wires) for o in objs],
        "polylines": [len(l.polylines) for l in res.layers],
        "closed": [sum(w.isClosed() for w in o.Shape.Wires) for o in objs],
        "result_closed": [sum(pl.closed for pl in l.polylines) for l in res.layers],
        "length": float(p.PathLength.Value), "result_length": float(sum(l.length for l in res.layers)),
        "off_mesh": float(dist(pts).max()), "points": len(pts),
        "targets": [(t.TargetKind, len(t.Shape.Edges)) for t in targets_of(p)],
        "heights": [p.LayerHeightMin.Value, p.LayerHeightMean.Value, p.LayerHeightMax.Value],
    }
    doc.recompute()
    out["vase"]["runs_after_recompute"] = p.Runs
    levels = [o.Level for o in layers_of(p)]
    t = targets_of(p)[0]
    t.Placement = App.Placement(App.Vector(0, 0, -8), App.Rotation())
    doc.recompute()
    out["moved"] = {"status": p.Status, "runs": p.Runs, "layers": p.LayerCount,
                    "top": max(o.Shape.BoundBox.ZMax for o in layers_of(p)),
                    "top_before": float(v[:, 2].max()),
                    "levels_changed": [o.Level for o in layers_of(p)] != levels,
                    "objects": len(layers_of(p))}
    t.Placement = App.Placement(App.Vector(60, 0, 0), App.Rotation())   # far off the surface
    doc.recompute()
    out["far"] = {"status": p.Status, "layers": len(layers_of(p))}
    t.Placement = App.Placement(App.Vector(0, 0, -8), App.Rotation())
    p.MinHeight = 3.0
    doc.recompute()
    out["bad_property"] = {"status": p.Status, "layers": len(layers_of(p))}
    p.MinHeight = 0.6
    doc.recompute()
    out["restored"] = {"status": p.Status, "runs": p.Runs}

    s = open_model(SPOT, "mm", 100.0, "auto")
    spot = doc.addObject("Mesh::Feature", "Spot")
    spot.Mesh = freecad_mesh(s.vertices, s.faces)
    sp = api.make_paths(spot, name="SpotPaths")
    doc.recompute()
    (_, sres), = api.paths_results(sp)
    out["spot"] = {"status": sp.Status, "layers": sp.LayerCount, "objects": len(layers_of(sp)),
                   "targets": len(targets_of(sp)), "result_targets": len(sres.targets),
                   "warnings": len(sp.Warnings), "result_warnings": len(sres.warnings),
                   "wires": sum(len(o.Shape.Wires) for o in layers_of(sp)),
                   "polylines": sum(len(l.polylines) for l in sres.layers)}

    from core.mesh.models import default_model
    mv, mf = default_model()
    dm = doc.addObject("Mesh::Feature", "DecVase")
    dm.Mesh = freecad_mesh(mv * (80.0 / np.ptp(mv, axis=0).max()), mf)
    tess = api.make_tessellation(doc, dm, cells=4, placement="voxel", backend="numpy")
    dec = api.make_decomposition(tess)
    shells = api.make_paths(dec, surface="shells", name="ShellPaths")
    doc.recompute()
    pairs = api.paths_results(shells)
    out["shells"] = {"dec": dec.Status, "status": shells.Status, "surfaces": [s.name for s, _ in pairs],
                     "groups": sorted(c.TesseraKey for c in child(shells, "layers").Group),
                     "layers": shells.LayerCount, "result_layers": sum(len(r.layers) for _, r in pairs),
                     "targets": sorted({t.TargetSurface for t in targets_of(shells)})}
    doc.saveAs(FCSTD)
    out["saved"] = {"length": float(p.PathLength.Value), "layers": p.LayerCount, "status": p.Status,
                    "runs": p.Runs, "placement": list(t.Placement.Base)}
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""

REOPEN = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api
FCSTD, RESULT = sys.argv[1:3]
out = {}
try:
    doc = App.openDocument(FCSTD)
    p = doc.getObject("Paths")
    t = [c for c in p.Group if getattr(c, "TesseraKey", None) == "targets"][0].Group[0]
    out["before"] = {"status": p.Status, "layers": p.LayerCount, "runs": p.Runs, "placement": list(t.Placement.Base)}
    doc.recompute()
    out["recomputed"] = {"status": p.Status, "layers": p.LayerCount, "runs": p.Runs}
    p.touch()
    p.InputHash = ""            # force a slice: the moved target must give the same layers again
    doc.recompute()
    out["resliced"] = {"status": p.Status, "layers": p.LayerCount, "runs": p.Runs,
                       "length": float(p.PathLength.Value)}
    out["is_paths"] = api.is_paths(p)
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def sliced(tmp_path_factory):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install freecad-python3)")
    spot = ROOT / "tests" / "data" / "spot.obj"
    if not spot.is_file():
        pytest.skip("tests/data/spot.obj is missing")
    work = tmp_path_factory.mktemp("fc_paths")
    (work / "home").mkdir()
    env = _env(work / "home", TESSERA_ROOT=str(ROOT))
    (work / "build.py").write_text(SCRIPT)
    (work / "reopen.py").write_text(REOPEN)
    fcstd = work / "paths.FCStd"
    run = _run([sys.executable, str(work / "build.py"), str(fcstd), str(work / "build.json"), str(spot)],
               env, work, timeout=300)
    built = _result(work / "build.json", run)
    run2 = _run([sys.executable, str(work / "reopen.py"), str(fcstd), str(work / "reopen.json")], env, work,
                timeout=120)
    return built, _result(work / "reopen.json", run2), run.stdout


def test_the_layers_are_wires_on_the_mesh(sliced):
    built, _, _ = sliced
    s = built["vase"]
    assert s["status"].startswith(f"ok: {s['layers']} layers, path ") and "min/mean/max" in s["status"], s["status"]
    assert s["layers"] == s["result_layers"] == s["objects"] > 20
    assert s["wires"] == s["polylines"], "one wire per polyline, layer by layer"
    assert s["closed"] == s["result_closed"]
    assert s["length"] == pytest.approx(s["result_length"], rel=1e-9)
    assert s["points"] > 1000 and s["off_mesh"] < 1e-6, "every wire vertex lies on the mesh"
    assert s["targets"] == [["loop", 102]] or s["targets"][0][0] == "loop", s["targets"]
    assert s["heights"][0] <= s["heights"][1] <= s["heights"][2] and s["heights"][1] == pytest.approx(1.4, rel=0.05)
    assert s["runs"] == 1 and s["runs_after_recompute"] == 1, "publishing the targets does not make it run again"


def test_moving_a_target_slices_again(sliced):
    built, _, _ = sliced
    m, s = built["moved"], built["vase"]
    assert m["status"].startswith("ok:") and m["runs"] == 2, m
    assert m["levels_changed"] and m["objects"] == m["layers"]
    assert m["layers"] != s["layers"] or m["top"] < m["top_before"] - 1.0


def test_bad_options_raise_and_add_nothing(sliced):
    built, _, _ = sliced
    bad = built["bad"]
    assert set(bad) == {"height", "minmax", "union", "surface", "targets", "base"}, bad
    assert "layer_height" in bad["height"] and "min_height" in bad["minmax"] and "union" in bad["union"]
    assert "decomposition" in bad["surface"] and "targets[0]" in bad["targets"] and "base" in bad["base"]
    assert built["added_by_bad"] == 0
    far, prop = built["far"], built["bad_property"]
    assert far["status"].startswith("error: target ") and "off the surface" in far["status"], far
    assert far["layers"] == built["moved"]["objects"], "a failed recompute keeps the last layers"
    assert prop["status"].startswith("error: ") and "MinHeight" in prop["status"], prop
    assert prop["layers"] == built["moved"]["objects"]
    assert built["restored"]["status"].startswith("ok:") and built["restored"]["runs"] == built["moved"]["runs"]


def test_spot_at_100_mm(sliced):
    built, _, _ = sliced
    s = built["spot"]
    assert s["status"].startswith("ok:"), s["status"]
    assert s["layers"] == s["objects"] > 30 and s["wires"] == s["polylines"]
    assert s["targets"] == s["result_targets"] > 0
    assert s["warnings"] == s["result_warnings"] and f"{s['warnings']} warning" in s["status"]


def test_a_decompositions_shells_are_sliced_each_on_its_own(sliced):
    built, _, _ = sliced
    s = built["shells"]
    assert s["dec"].startswith("ok:") and s["status"].startswith(f"ok: {len(s['surfaces'])} surfaces"), s
    assert len(s["surfaces"]) >= 2 and s["groups"] == sorted(s["surfaces"])
    assert s["layers"] == s["result_layers"] > 0 and s["targets"] == sorted(s["surfaces"])


def test_reopened_paths_keep_the_moved_target_and_recompute_the_same(sliced):
    built, reopened, _ = sliced
    saved, before = built["saved"], reopened["before"]
    assert reopened["is_paths"]
    assert before["status"] == saved["status"] and before["layers"] == saved["layers"]
    assert before["placement"] == pytest.approx(saved["placement"])
    assert reopened["recomputed"]["runs"] == saved["runs"], "unchanged inputs: nothing runs after reopening"
    r = reopened["resliced"]
    assert r["runs"] == saved["runs"] + 1 and r["layers"] == saved["layers"]
    assert r["length"] == pytest.approx(saved["length"], rel=1e-9)


# --------------------------------------------------------------------------- GUI

GUI_MACRO = GUI_PRELUDE + r"""


def run():
    try:
        FreeCADGui.activateWorkbench("TesseraWorkbench")
        from core.paths.shapes import vase
        from freecad_workbench.features.meshconv import freecad_mesh

        doc = FreeCAD.newDocument("GuiPaths")
        src = doc.addObject("Mesh::Feature", "Vase")
        src.Mesh = freecad_mesh(*vase(height=60.0, edge=2.0))
        doc.recompute()
        FreeCADGui.Selection.clearSelection()
        result["inactive_without_selection"] = active("Tessera_Paths")
        FreeCADGui.Selection.addSelection(src)
        result["active"] = active("Tessera_Paths")
        FreeCADGui.runCommand("Tessera_Paths")
        paths = [o for o in doc.Objects if o.Name.startswith("Paths")][0]
        result["status"] = paths.Status
        result["undo"] = list(doc.UndoNames)
        layers = [c for c in paths.Group if getattr(c, "TesseraKey", None) == "layers"][0].Group
        result["line_colours"] = len({tuple(o.ViewObject.LineColor) for o in layers})
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(paths)
        FreeCADGui.runCommand("Std_Delete")
        result["left"] = len([o for o in doc.Objects if "TesseraKey" in o.PropertiesList])
""" + GUI_EPILOGUE


def test_gui_paths_command(tmp_path):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed")
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    home = _linked_home(tmp_path)
    result_path = tmp_path / "gui.json"
    macro = tmp_path / "tessera_gui_paths.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nWATCHDOG_S = 120\n" + GUI_MACRO)
    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home, TESSERA_VENV=str(VENV)), tmp_path, timeout=180)
    result = _result(result_path, run)
    assert result["inactive_without_selection"] is not True and result["active"] is not False, result
    assert result["status"].startswith("ok: ") and "Tessera Print paths" in result["undo"], result
    assert result["line_colours"] >= 1
    assert result["left"] == 0, "Delete takes the generated layers and targets along"
    assert not _tessera_errors(run.stdout), run.stdout
