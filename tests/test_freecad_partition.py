"""Partition in FreeCAD (issue 23): ``api.make_partition`` splits a closed mesh into Part solids
that print without support, with the cut planes as movable ``Part::Plane`` objects; moving one
and recomputing cuts the model again (``core.partition.recut``).

The first tests check ``core.partition.recut`` alone (no FreeCAD): Spot at 150 mm, partitioned
with 30 runs, cut again along its own planes gives the same parts; a moved plane other closed
parts of the same total volume; planes off the model are refused. Then one script (this venv's
Python with ``import_freecad()``) builds the Partition, moves a plane, tries bad parameters and
saves; a second process reopens the document.
"""

from __future__ import annotations

import sys
from functools import lru_cache

import numpy as np
import pytest

from test_freecad_addon import ROOT, _isolated_env, _run, _skip_unless, _tessera_errors
from test_freecad_tessellation import GUI_EPILOGUE, GUI_PRELUDE, VENV, _env, _linked_home, _result

from freecad_workbench.freecad_import import find_freecad_lib

SPOT = ROOT / "tests" / "data" / "spot.obj"


@lru_cache(maxsize=None)
def _spot_partition(connector: str = "none"):
    from core.mesh.intake import open_model
    from core.partition.params import PartitionParams
    from core.partition.partition import partition
    from core.partition.recut import RecutPlane, face_point

    if not SPOT.is_file():
        pytest.skip("tests/data/spot.obj is missing")
    mesh = open_model(str(SPOT), "mm", 150.0, "auto")
    params = PartitionParams(runs=30, seed=0, connector=connector)
    P = partition(mesh.vertices, mesh.faces, params)
    planes = []
    for c in P.cuts:
        child = P.parts[c.child]
        point, _ = face_point(child.vertices, child.faces, c.normal, float(c.normal @ c.point))
        planes.append(RecutPlane(point, c.normal, c.kind))
    return mesh, params, P, planes


def _closed(part) -> bool:
    import manifold3d as m3d

    from core.geometry.cad import to_manifold

    man = to_manifold(part.vertices, part.faces)
    return man.status() == m3d.Error.NoError and len(man.decompose()) == 1 and man.volume() > 0


@pytest.mark.parametrize("connector", ["none", "pin"])
def test_recut_along_the_partitions_own_planes_gives_its_parts(connector):
    from core.partition.recut import recut

    mesh, params, P, planes = _spot_partition(connector)
    assert len(P.cuts) >= 2, "Spot at 150 mm needs cuts"
    R = recut(mesh.vertices, mesh.faces, planes, params)
    assert len(R.parts) == len(P.parts) and len(R.cuts) == len(P.cuts)
    by_volume = lambda parts: sorted(parts, key=lambda p: p.volume)  # noqa: E731
    for a, b in zip(by_volume(P.parts), by_volume(R.parts)):
        assert b.volume == pytest.approx(a.volume, rel=1e-5)
        assert b.direction == pytest.approx(a.direction, abs=1e-9)
    assert R.model_volume == pytest.approx(P.model_volume, rel=1e-12)
    if connector == "none":
        assert sum(p.volume for p in R.parts) == pytest.approx(R.model_volume, rel=1e-9)


def test_a_moved_plane_cuts_other_closed_parts():
    from core.partition.recut import RecutPlane, recut

    mesh, params, P, planes = _spot_partition()
    first = planes[0]
    moved = [RecutPlane(first.point + 6.0 * first.normal, first.normal)] + planes[1:]
    R = recut(mesh.vertices, mesh.faces, moved, params)
    before = sorted(p.volume for p in P.parts)
    after = sorted(p.volume for p in R.parts)
    assert len(after) == len(before) and max(abs(a - b) for a, b in zip(after, before)) > 1000.0
    assert all(_closed(p) for p in R.parts)
    assert sum(after) == pytest.approx(R.model_volume, rel=1e-9)
    assert [c.kind for c in R.cuts][0] == "moved" and all(p.placement is not None for p in R.parts)


def test_planes_off_the_model_are_refused():
    from core.errors import TesseraError
    from core.partition.recut import RecutPlane, recut

    mesh, params, _, planes = _spot_partition()
    far = RecutPlane(planes[0].point + np.array([500.0, 0, 0]), planes[0].normal)
    with pytest.raises(TesseraError, match="cut 0: its point .* lies in no part"):
        recut(mesh.vertices, mesh.faces, [far], params)
    with pytest.raises(TesseraError, match="not a direction"):
        recut(mesh.vertices, mesh.faces, [RecutPlane(planes[0].point, np.zeros(3))], params)


# --------------------------------------------------------------------------- FreeCAD

SCRIPT = r"""
import json, os, sys, traceback
sys.path.insert(0, os.environ["TESSERA_ROOT"])
from freecad_workbench.freecad_import import import_freecad
App = import_freecad()
from freecad_workbench import api
FCSTD, RESULT, SPOT = sys.argv[1:4]
out = {}

def group(p, key):
    return [c for c in p.Group if getattr(c, "TesseraKey", None) == key][0].Group

def parts_of(p):
    return [{"volume": o.Shape.Volume, "closed": o.Shape.isClosed(), "valid": o.Shape.isValid(),
             "solids": len(o.Shape.Solids), "direction": list(o.PrintDirection), "support_free": o.SupportFree,
             "engine_volume": o.PartVolume} for o in group(p, "parts")]

try:
    import numpy as np
    from core.errors import ParameterError
    from core.mesh.intake import open_model
    from freecad_workbench.features.meshconv import freecad_mesh

    s = open_model(SPOT, "mm", 150.0, "auto")
    doc = App.newDocument("Partition")
    src = doc.addObject("Mesh::Feature", "Spot")
    src.Mesh = freecad_mesh(s.vertices, s.faces)
    n0 = len(doc.Objects)
    bad = {}
    for what, kw in (("overhang", dict(overhang=95)), ("runs", dict(runs=0)), ("connector", dict(connector="glue")),
                     ("build_volume", dict(build_volume=(100, 100))), ("seed", dict(seed=-1))):
        try:
            api.make_partition(src, **kw)
        except ParameterError as exc:
            bad[what] = str(exc)
    try:
        api.make_partition(doc.addObject("App::DocumentObjectGroup", "NotAMesh"))
    except ParameterError as exc:
        bad["source"] = str(exc)
    out["bad"], out["added_by_bad"] = bad, len(doc.Objects) - n0 - 1

    p = api.make_partition(src, runs=30)
    doc.recompute()
    planes = group(p, "cut_planes")
    out["built"] = {"status": p.Status, "parts": parts_of(p), "part_count": p.PartCount, "cut_count": p.CutCount,
                    "planes": [o.TypeId for o in planes], "arrows": len(group(p, "print_directions")),
                    "model_volume": p.ModelVolume.Value, "mesh_volume": float(src.Mesh.Volume),
                    "runs": p.EngineRuns, "source_visible": src.Visibility}
    doc.recompute()
    out["built"]["runs_after_recompute"] = p.EngineRuns

    pl = planes[0]
    n = pl.Placement.Rotation.multVec(App.Vector(0, 0, 1))
    home = App.Placement(pl.Placement)
    pl.Placement = App.Placement(home.Base + n * 6.0, home.Rotation)
    doc.recompute()
    out["moved"] = {"status": p.Status, "parts": parts_of(p), "runs": p.EngineRuns, "moved": p.PlanesMoved,
                    "placement": list(pl.Placement.Base)}
    pl.Placement = App.Placement(home.Base + App.Vector(500, 0, 0), home.Rotation)
    doc.recompute()
    out["far"] = {"status": p.Status, "parts": len(group(p, "parts"))}
    pl.Placement = App.Placement(home.Base + n * 6.0, home.Rotation)
    p.Overhang = 100.0
    doc.recompute()
    out["bad_property"] = {"status": p.Status, "parts": len(group(p, "parts"))}
    p.Overhang = 45.0
    doc.recompute()
    out["restored"] = {"status": p.Status, "runs": p.EngineRuns, "parts": parts_of(p)}
    doc.saveAs(FCSTD)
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
    p = doc.getObject("Partition")
    def group(key):
        return [c for c in p.Group if getattr(c, "TesseraKey", None) == key][0].Group
    vols = lambda: [o.Shape.Volume for o in group("parts")]
    out["before"] = {"status": p.Status, "volumes": vols(), "runs": p.EngineRuns, "moved": p.PlanesMoved,
                     "placement": list(group("cut_planes")[0].Placement.Base), "is_partition": api.is_partition(p)}
    doc.recompute()
    out["recomputed"] = {"runs": p.EngineRuns, "volumes": vols()}
    p.PlanesHash = ""             # force a recut along the saved planes
    p.touch()
    doc.recompute()
    out["recut"] = {"status": p.Status, "runs": p.EngineRuns, "volumes": vols()}
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def partitioned(tmp_path_factory):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install freecad-python3)")
    pytest.importorskip("manifold3d", reason="the partition needs manifold3d")
    if not SPOT.is_file():
        pytest.skip("tests/data/spot.obj is missing")
    work = tmp_path_factory.mktemp("fc_partition")
    (work / "home").mkdir()
    env = _env(work / "home", TESSERA_ROOT=str(ROOT))
    (work / "build.py").write_text(SCRIPT)
    (work / "reopen.py").write_text(REOPEN)
    fcstd = work / "partition.FCStd"
    run = _run([sys.executable, str(work / "build.py"), str(fcstd), str(work / "build.json"), str(SPOT)],
               env, work, timeout=300)
    built = _result(work / "build.json", run)
    run2 = _run([sys.executable, str(work / "reopen.py"), str(fcstd), str(work / "reopen.json")], env, work,
                timeout=120)
    return built, _result(work / "reopen.json", run2), run.stdout


def _solid_parts(parts, model_volume):
    assert parts and all(p["closed"] and p["valid"] and p["solids"] == 1 and p["volume"] > 0 for p in parts), parts
    assert sum(p["volume"] for p in parts) == pytest.approx(model_volume, rel=0.005)
    for p in parts:
        assert p["volume"] == pytest.approx(p["engine_volume"], rel=1e-6)
        assert np.linalg.norm(p["direction"]) == pytest.approx(1.0)


def test_spot_becomes_closed_solid_parts_with_their_print_directions(partitioned):
    built, _, _ = partitioned
    b = built["built"]
    assert b["status"].startswith(f"ok: {b['part_count']} parts"), b["status"]
    assert len(b["parts"]) == b["part_count"] >= 3 and b["arrows"] == b["part_count"]
    assert b["planes"] == ["Part::Plane"] * b["cut_count"] and b["cut_count"] >= 2
    assert b["model_volume"] == pytest.approx(b["mesh_volume"], rel=1e-5)   # FreeCAD sums in float32
    _solid_parts(b["parts"], b["model_volume"])
    assert b["runs"] == 1 and b["runs_after_recompute"] == 1 and b["source_visible"] is False


def test_moving_a_plane_cuts_the_model_again(partitioned):
    built, _, _ = partitioned
    b, m = built["built"], built["moved"]
    assert m["status"].startswith("ok:") and "cut again along" in m["status"] and m["moved"], m["status"]
    assert m["runs"] == 2
    _solid_parts(m["parts"], b["model_volume"])
    before = sorted(p["volume"] for p in b["parts"])
    after = sorted(p["volume"] for p in m["parts"])
    assert max(abs(x - y) for x, y in zip(before, after)) > 1000.0


def test_bad_parameters_and_planes_give_clear_errors(partitioned):
    built, _, _ = partitioned
    bad = built["bad"]
    assert set(bad) == {"overhang", "runs", "connector", "build_volume", "seed", "source"}, bad
    for name in ("overhang", "runs", "build_volume", "seed"):
        assert name in bad[name] and "--" not in bad[name], bad[name]
    assert "mesh" in bad["source"] and built["added_by_bad"] == 0
    far, prop = built["far"], built["bad_property"]
    assert far["status"].startswith("error: cut 0: its point") and "inside the part" in far["status"], far
    assert far["parts"] == len(built["moved"]["parts"]), "a failed recut keeps the last parts"
    assert prop["status"].startswith("error:") and "Overhang" in prop["status"], prop
    r = built["restored"]
    assert r["status"].startswith("ok:") and r["status"].endswith("(unchanged)"), r["status"]
    assert r["runs"] == built["moved"]["runs"], "parameters set back: the last parts stand, nothing runs"
    moved = sorted(p["volume"] for p in built["moved"]["parts"])
    assert sorted(p["volume"] for p in r["parts"]) == pytest.approx(moved)


def test_reopened_partition_keeps_its_parts_and_planes(partitioned):
    built, reopened, _ = partitioned
    before, r = reopened["before"], built["restored"]
    assert before["is_partition"] and before["moved"] and before["status"] == r["status"]
    assert sorted(before["volumes"]) == pytest.approx(sorted(p["volume"] for p in r["parts"]), rel=1e-9)
    assert before["placement"] == pytest.approx(built["moved"]["placement"])
    assert reopened["recomputed"]["runs"] == before["runs"], "unchanged: nothing runs after reopening"
    recut = reopened["recut"]
    assert recut["runs"] == before["runs"] + 1 and recut["status"].startswith("ok:")
    assert sorted(recut["volumes"]) == pytest.approx(sorted(before["volumes"]), rel=1e-6)


# --------------------------------------------------------------------------- GUI

GUI_MACRO = GUI_PRELUDE + r"""


def run():
    try:
        FreeCADGui.activateWorkbench("TesseraWorkbench")
        from core.mesh.intake import open_model
        from freecad_workbench.features.meshconv import freecad_mesh

        s = open_model(SPOT, "mm", 150.0, "auto")
        doc = FreeCAD.newDocument("GuiPartition")
        src = doc.addObject("Mesh::Feature", "Spot")
        src.Mesh = freecad_mesh(s.vertices, s.faces)
        doc.recompute()
        FreeCADGui.Selection.clearSelection()
        result["inactive_without_selection"] = active("Tessera_Partition")
        FreeCADGui.Selection.addSelection(src)
        result["active"] = active("Tessera_Partition")
        FreeCADGui.runCommand("Tessera_Partition")
        part = [o for o in doc.Objects if o.Name.startswith("Partition")][0]
        planes = [c for c in part.Group if getattr(c, "TesseraKey", None) == "cut_planes"][0].Group
        result["status"] = part.Status
        result["undo"] = list(doc.UndoNames)
        result["icon_stage"] = type(part.ViewObject.Proxy).__name__
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(planes[0])
        result["move_active"] = active("Tessera_MovePartitionPlane")
        FreeCADGui.runCommand("Tessera_MovePartitionPlane")
        edit = FreeCADGui.ActiveDocument.getInEdit()
        result["in_edit"] = edit.Object.Name if edit is not None else None
        pl = planes[0]
        n = pl.Placement.Rotation.multVec(FreeCAD.Vector(0, 0, 1))
        pl.Placement = FreeCAD.Placement(pl.Placement.Base + n * 6.0, pl.Placement.Rotation)   # as a drag
        FreeCADGui.ActiveDocument.resetEdit()
        doc.recompute()
        result["after_move"] = part.Status
        result["volumes"] = sum(o.Shape.Volume for o in
                                [c for c in part.Group if getattr(c, "TesseraKey", None) == "parts"][0].Group)
        result["model"] = part.ModelVolume.Value
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(part)
        FreeCADGui.runCommand("Std_Delete")
        result["left"] = len([o for o in doc.Objects if "TesseraKey" in o.PropertiesList])
""" + GUI_EPILOGUE


def test_gui_partition_and_move_plane_commands(tmp_path):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed")
    if not SPOT.is_file():
        pytest.skip("tests/data/spot.obj is missing")
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    home = _linked_home(tmp_path)
    result_path = tmp_path / "gui.json"
    macro = tmp_path / "tessera_gui_partition.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nSPOT = {str(SPOT)!r}\nWATCHDOG_S = 150\n" + GUI_MACRO)
    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home, TESSERA_VENV=str(VENV)), tmp_path, timeout=200)
    result = _result(result_path, run)
    assert result["inactive_without_selection"] is not True and result["active"] is not False, result
    assert result["status"].startswith("ok: ") and "Tessera Partition" in result["undo"], result
    assert result["icon_stage"] == "ViewProviderStage"
    assert result["move_active"] is not False and result["in_edit"], result
    assert "cut again along" in result["after_move"], result["after_move"]
    assert result["volumes"] == pytest.approx(result["model"], rel=0.005)
    assert result["left"] == 0, "Delete takes the generated parts, planes and arrows along"
    assert not _tessera_errors(run.stdout), run.stdout


def test_the_new_commands_are_registered_with_their_icons():
    import ast
    import xml.etree.ElementTree as ET

    from freecad_workbench import paths

    tree = ast.parse((ROOT / "freecad_workbench" / "gui" / "commands.py").read_text())
    values = {t.id: node.value for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
              for t in ([node.target] if isinstance(node, ast.AnnAssign) else node.targets) if isinstance(t, ast.Name)}
    commands = {k.value for k in values["COMMANDS"].keys}
    for name, icon in (("Tessera_Paths", "Tessera_Paths"), ("Tessera_Partition", "Tessera_Partition"),
                       ("Tessera_MovePartitionPlane", "Tessera_MoveCut")):
        assert name in commands and name in ast.literal_eval(values["TOOLBAR"]) and name in ast.literal_eval(values["MENU"])
        root = ET.parse(paths.icon(icon)).getroot()
        assert root.tag == "{http://www.w3.org/2000/svg}svg" and root.get("viewBox")
