"""The Tessellation feature in FreeCAD: grow, regrow, edit, save, reopen, and the GUI command.

FreeCAD only ever runs in subprocesses (importing it here would break ``import pymeshlab`` for
the rest of the session), each with ``HOME`` in a temporary folder:

- the build step runs in this venv's Python with ``import_freecad()`` and writes a ``.FCStd``;
- the reopen step runs in ``freecadcmd`` (a fresh process, the addon linked into its Mod folder
  and ``TESSERA_VENV`` set, as a user would run it) and must find the identical tessellation
  without growing or even reading the stored state;
- the GUI step runs ``freecad`` under Xvfb: the Tessellate command on the built-in model, a
  screenshot whose model pixels must show many cell colours, and the headless document opened
  in the GUI (it gets its view provider and colours).

Each subprocess writes a JSON result; the assertions are made here. Tests skip, saying what is
missing, only where FreeCAD, freecadcmd, freecad or xvfb-run is absent.
"""

from __future__ import annotations

import ast
import json
import os
import sys
from pathlib import Path

import pytest

from conftest import model_path
from test_freecad_addon import (
    ROOT, _isolated_env, _run, _skip_unless, _tessera_errors, _user_mod_dir,
)

from freecad_workbench import install_addon
from freecad_workbench.freecad_import import find_freecad_lib

VENV = Path(sys.prefix)  # this interpreter's venv: what TESSERA_VENV points FreeCAD at
FEATURES = ROOT / "freecad_workbench" / "features"


def _env(home: Path, **extra: str):
    env = _isolated_env(home, **extra)
    env["PYTHONPATH"] = str(ROOT)
    return env


def _result(path: Path, run) -> dict:
    assert path.is_file(), f"the script left no result (rc={run.returncode}):\n{run.stdout}"
    data = json.loads(path.read_text())
    assert "error" not in data, data["error"] + "\n--- output:\n" + run.stdout
    return data


def _linked_home(root: Path) -> Path:
    home = root / "home"
    home.mkdir(parents=True)
    install_addon.install(mod_dir=str(_user_mod_dir(home)))
    return home


# --------------------------------------------------------------------------- static checks


def _literal(path: Path, name: str):
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{name} not found in {path}")


def test_feature_choices_mirror_the_engine():
    from core.fields import BACKENDS
    from core.mesh.growth_mesh import GROWTH_MESHES
    from core.tessellation.seeds import PLACEMENTS

    path = FEATURES / "tessellation.py"
    assert tuple(_literal(path, "PLACEMENTS")) == tuple(PLACEMENTS)
    assert tuple(_literal(path, "BACKENDS")) == tuple(BACKENDS)
    assert tuple(_literal(path, "GROWTH_MESHES")) == tuple(GROWTH_MESHES)


def _imports(path: Path):
    """(module name, at top level?) of every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            yield node.module or "", id(node) in top


def test_headless_modules_never_import_the_gui():
    """Headless FreeCADGui has no addCommand: features and api stay GUI-free (a reopened
    document imports the proxies headless), and api imports the GUI only lazily."""
    for path in sorted(FEATURES.glob("*.py")):
        for module, _ in _imports(path):
            assert not module.startswith(("FreeCADGui", "freecad_workbench.gui", "PySide")), \
                f"{path.name} imports {module}"
    for module, top in _imports(ROOT / "freecad_workbench" / "api.py"):
        if module.startswith(("FreeCADGui", "freecad_workbench.gui", "PySide")):
            assert not top, f"api.py imports {module} at module level"
    for module, top in _imports(ROOT / "freecad_workbench" / "gui" / "observer.py"):
        assert not top or module in {"FreeCAD", "__future__"}, \
            "observer.py is imported at GUI start-up: keep it free of heavy imports"


# --------------------------------------------------------------------------- headless build

BUILD_SCRIPT = r"""
import json, sys, traceback
ROOT, MODEL, FCSTD, RESULT = sys.argv[1:5]
sys.path.insert(0, ROOT)
out = {}
try:
    from freecad_workbench.freecad_import import import_freecad
    App = import_freecad()
    import Mesh
    import numpy as np
    from core.errors import TesseraError
    from freecad_workbench import api

    def state(obj):
        labels = list(obj.Labels)
        return {"n_labels": len(labels), "distinct": len(set(labels)), "cells": obj.CellCount,
                "status": obj.Status, "growth_runs": obj.GrowthRuns, "loads": obj.StateLoads,
                "points": obj.Mesh.CountPoints, "facets": obj.Mesh.CountFacets,
                "face_colors": len(obj.FaceColors), "seeds": len(obj.Seeds),
                "cell_ids": len(obj.CellIds), "adjacency": len(obj.Adjacency),
                "history": list(obj.EditHistory), "labels": labels,
                "touched": "Touched" in obj.State}

    doc = App.newDocument("Build")
    spot = doc.addObject("Mesh::Feature", "Spot")
    spot.Mesh = Mesh.Mesh(MODEL)
    out["source_points"] = spot.Mesh.CountPoints
    try:
        api.make_tessellation(doc, spot, cells=0)
    except TesseraError as exc:
        out["bad_cells"] = str(exc)
    out["objects_after_bad_call"] = len(doc.Objects)

    obj = api.make_tessellation(doc, spot, cells=20, backend="numpy")
    doc.recompute()
    out["grown20"] = state(obj)

    obj.Cells = 25
    doc.recompute()
    out["grown25"] = state(obj)

    obj.touch()
    doc.recompute()
    out["touched"] = state(obj)

    pts = np.array([(p.x, p.y, p.z) for p in obj.Mesh.Topology[0]])
    far = np.min(np.linalg.norm(pts[:, None, :] - pts[list(obj.Seeds)][None], axis=2), axis=1)
    vertex = int(np.argmax(far))
    out["insert_vertex"] = vertex
    out["reports"] = api.apply_edits(obj, [{"op": "insert", "vertex": vertex}])
    out["edited"] = state(obj)

    try:
        # edit 0 succeeds (a cheap freeze), edit 1 fails: neither may be kept
        api.apply_edits(obj, [{"op": "freeze", "cells": [0]}, {"op": "remove", "cell": 9999}])
    except TesseraError as exc:
        out["bad_edit"] = str(exc)
    out["after_bad_edit"] = state(obj)
    out["frozen_after_bad_edit"] = api.tessellation_editor(obj).cells[0].frozen
    out["loads_after_reload"] = obj.StateLoads

    obj.Cells = 0
    doc.recompute()
    out["bad_recompute"] = state(obj)
    obj.Cells = 25
    doc.recompute()
    out["back_to_25"] = state(obj)

    doc.saveAs(FCSTD)
    out["saved"] = state(obj)
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The build step's results and its saved document (spot, 20 -> 25 cells, one insert)."""
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install "
                    "freecad-python3), or set FREECAD_LIB")
    model = model_path("spot")
    work = tmp_path_factory.mktemp("fc_build")
    (work / "home").mkdir()
    script = work / "build.py"
    script.write_text(BUILD_SCRIPT)
    fcstd, result = work / "spot.FCStd", work / "build.json"
    run = _run([sys.executable, str(script), str(ROOT), str(model), str(fcstd), str(result)],
               _env(work / "home"), work, timeout=300)
    data = _result(result, run)
    assert run.returncode == 0, run.stdout
    return data, fcstd


def _check_consistent(state: dict, cells: int) -> None:
    assert state["n_labels"] == state["points"]
    assert state["distinct"] == state["cells"] == state["cell_ids"] == state["seeds"] == cells
    assert state["face_colors"] == state["facets"]
    assert state["adjacency"] % 2 == 0 and state["adjacency"] >= 2 * (cells - 1)


def test_grow_regrow_and_edit_headless(built):
    data, _ = built
    assert "cells must be an integer >= 1" in data["bad_cells"], data["bad_cells"]
    assert data["objects_after_bad_call"] == 1, "a refused make_tessellation left an object"

    g20 = data["grown20"]
    assert g20["n_labels"] == data["source_points"], "one label per source vertex"
    _check_consistent(g20, 20)
    assert g20["status"].startswith("ok: 20 cells"), g20["status"]
    assert g20["growth_runs"] == 1

    g25 = data["grown25"]
    _check_consistent(g25, 25)
    assert g25["growth_runs"] == 2

    touched = data["touched"]  # same parameters: restored from TessFile, not regrown
    assert touched["growth_runs"] == 2 and touched["labels"] == g25["labels"]
    assert touched["status"].startswith("restored: 25 cells"), touched["status"]

    edited = data["edited"]
    _check_consistent(edited, 26)
    assert edited["growth_runs"] == 2
    assert not edited["touched"], "results are Output properties: an edit needs no recompute"
    assert [json.loads(h) for h in edited["history"]] == [
        {"op": "insert", "vertex": data["insert_vertex"]}]
    [report] = data["reports"]
    assert report["op"] == "insert" and report["cells_after"] == 26
    assert edited["labels"][data["insert_vertex"]] == 25, "the new cell takes the next id"

    assert data["bad_edit"].startswith("edit 1 (") and "9999" in data["bad_edit"]
    after = data["after_bad_edit"]
    assert after["labels"] == edited["labels"] and after["history"] == edited["history"], \
        "a failing batch of edits must leave no edit behind"
    assert after["status"].startswith("error: edit 1"), after["status"]
    assert data["frozen_after_bad_edit"] is False, "edit 0 of the failed batch was kept"
    assert data["loads_after_reload"] == edited["loads"] + 1, \
        "after a failed batch the state must be read back from TessFile"

    bad = data["bad_recompute"]  # the error is in Status; the last result stays usable
    assert bad["status"].startswith("error: Cells must be an integer >= 1"), bad["status"]
    assert bad["labels"] == edited["labels"] and bad["growth_runs"] == 2

    back = data["back_to_25"]  # parameters as stored again: the edited state comes back
    assert back["labels"] == edited["labels"] and back["growth_runs"] == 2
    assert back["status"].startswith("restored: 26 cells from the stored state (1 edit)")


# --------------------------------------------------------------------------- reopen


REOPEN_SCRIPT = r"""
import json, os, sys, traceback
FCSTD, RESULT = os.environ["TESSERA_TEST_FCSTD"], os.environ["TESSERA_TEST_RESULT"]
out = {}
try:
    import FreeCAD as App
    import freecad_workbench
    out["package"] = os.path.abspath(freecad_workbench.__file__)
    doc = App.openDocument(FCSTD)
    obj = doc.getObject("Tessellation")

    def state():
        return {"labels": list(obj.Labels), "growth_runs": obj.GrowthRuns,
                "loads": obj.StateLoads, "cells": obj.CellCount, "status": obj.Status,
                "history": list(obj.EditHistory), "points": obj.Mesh.CountPoints,
                "face_colors": len(obj.FaceColors)}

    out["opened"] = state()
    out["proxy"] = type(obj.Proxy).__module__ + "." + type(obj.Proxy).__name__
    out["tess_file"] = os.path.isfile(obj.TessFile)
    from freecad_workbench import api
    taken = set(obj.Seeds)
    vertex = next(i for i in range(obj.Mesh.CountPoints // 3, obj.Mesh.CountPoints)
                  if i not in taken)
    out["reports"] = api.apply_edits(obj, [{"op": "insert", "vertex": vertex}])
    out["edited"] = state()
    obj.touch()
    doc.recompute()
    out["recomputed"] = state()
    print("TESSERA-ERROR-CHECK-BEGIN", flush=True)
    obj.Cells = 10 ** 6
    doc.recompute()
    print("TESSERA-ERROR-CHECK-END", flush=True)
    out["error_status"] = obj.Status
    out["after_error"] = state()
except Exception:
    out["error"] = traceback.format_exc()
with open(RESULT, "w") as fh:
    json.dump(out, fh)
"""


def test_reopen_in_fresh_freecadcmd_restores_without_regrowth(built, tmp_path: Path):
    freecadcmd = _skip_unless("freecadcmd")
    data, fcstd = built
    saved = data["saved"]
    home = _linked_home(tmp_path)
    script, result = tmp_path / "reopen.py", tmp_path / "reopen.json"
    script.write_text(REOPEN_SCRIPT)
    env = _isolated_env(home, TESSERA_VENV=str(VENV), TESSERA_TEST_FCSTD=str(fcstd),
                        TESSERA_TEST_RESULT=str(result))
    run = _run([freecadcmd, str(script)], env, tmp_path, timeout=300)
    out = _result(result, run)
    assert run.returncode == 0, run.stdout
    assert out["package"].startswith(str(home)), "freecadcmd did not load the linked addon"
    assert out["proxy"] == "freecad_workbench.features.tessellation.Tessellation"

    opened = out["opened"]  # identical, and nothing grown or even read on load
    assert opened["labels"] == saved["labels"]
    assert opened["growth_runs"] == saved["growth_runs"] == 2
    assert opened["loads"] == saved["loads"]
    assert opened["history"] == saved["history"] and opened["cells"] == 26
    assert opened["face_colors"] > 0 and opened["points"] == saved["points"]
    assert out["tess_file"], "TessFile was not restored from the .FCStd"

    edited = out["edited"]  # the editing state came back from the document
    assert edited["cells"] == 27 and len(set(edited["labels"])) == 27
    assert edited["growth_runs"] == 2 and edited["loads"] == saved["loads"] + 1
    assert len(edited["history"]) == 2
    recomputed = out["recomputed"]
    assert recomputed["labels"] == edited["labels"] and recomputed["growth_runs"] == 2
    assert recomputed["status"].startswith("restored: 27 cells")

    # A core error during recompute: Status plus exactly one line in the Report view.
    assert out["error_status"].startswith("error: ") and "exceeds" in out["error_status"]
    assert out["after_error"]["labels"] == edited["labels"]
    window = run.stdout.split("TESSERA-ERROR-CHECK-BEGIN", 1)[1].split("TESSERA-ERROR-CHECK-END")[0]
    # (freecadcmd's console sequencer also prints "Recompute... (50 %)" lines here)
    lines = [line for line in window.splitlines() if "Tessera" in line or "rror" in line]
    assert len(lines) == 1 and lines[0].startswith("Tessera: Tessellation: Cells 1000000 "
                                                   "exceeds"), window
    assert "Traceback" not in run.stdout, run.stdout
    assert not _tessera_errors(run.stdout), run.stdout


# --------------------------------------------------------------------------- GUI


#: A GUI macro's result file and watchdog: ``save()`` writes ``result`` to RESULT_PATH; after
#: WATCHDOG_S seconds the macro gives up (both set by the test before the macro's text).
MACRO_GUARD = r"""
def save():
    with open(RESULT_PATH, "w") as fh:
        json.dump(result, fh)


def watchdog():
    result["error"] = "watchdog: macro still running after %d s" % WATCHDOG_S
    save()
    os._exit(3)


guard = threading.Timer(WATCHDOG_S, watchdog)
guard.daemon = True
guard.start()
"""

#: The start of a GUI macro: imports, ``result``, MACRO_GUARD, a timer that rejects any modal
#: dialog (e.g. "save changes?" on closing: never block the run), and ``active(command)``.
GUI_PRELUDE = r"""
import json, os, threading, traceback
import FreeCAD, FreeCADGui
from PySide import QtCore, QtGui

result = {}
""" + MACRO_GUARD + r"""


def close_dialogs():
    box = QtGui.QApplication.activeModalWidget()
    if box is not None:
        box.reject()


closer = QtCore.QTimer(FreeCADGui.getMainWindow())
closer.timeout.connect(close_dialogs)
closer.start(200)


def active(name):
    cmd = FreeCADGui.Command.get(name) if hasattr(FreeCADGui, "Command") else None
    return bool(cmd.isActive()) if cmd is not None else None
"""

#: The end of a GUI macro's ``run()`` (its body a ``try:`` block): any error into ``result``, then
#: ``save()``, every document closed, the main window closed; and ``run`` started once the event
#: loop is up.
GUI_EPILOGUE = r"""
    except Exception:
        result["error"] = traceback.format_exc()
    finally:
        save()
        for name in list(FreeCAD.listDocuments()):
            FreeCAD.closeDocument(name)
        QtCore.QTimer.singleShot(0, FreeCADGui.getMainWindow().close)


QtCore.QTimer.singleShot(0, run)
"""

GUI_MACRO = r"""
import json, os, sys, threading, traceback
import FreeCAD, FreeCADGui
from PySide import QtCore, QtGui

result = {"dialogs": []}

""" + MACRO_GUARD + r"""


def close_dialogs():
    box = QtGui.QApplication.activeModalWidget()
    if box is not None:
        result["dialogs"].append([box.windowTitle(), box.text() if hasattr(box, "text") else ""])
        box.reject()


closer = QtCore.QTimer(FreeCADGui.getMainWindow())
closer.timeout.connect(close_dialogs)
closer.start(200)


def run():
    try:
        FreeCADGui.activateWorkbench("TesseraWorkbench")
        result["workbench"] = FreeCADGui.activeWorkbench().name()
        import Mesh
        from core.mesh.models import default_model
        from freecad_workbench.features.meshconv import freecad_mesh
        from freecad_workbench.gui import task_tessellate

        doc = FreeCAD.newDocument("GuiCheck")
        vase = doc.addObject("Mesh::Feature", "Vase")
        vase.Mesh = freecad_mesh(*default_model())
        doc.recompute()
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(vase)
        cmd = FreeCADGui.Command.get("Tessera_Tessellate") if hasattr(FreeCADGui, "Command") else None
        result["command_active"] = bool(cmd.isActive()) if cmd is not None else None
        FreeCADGui.runCommand("Tessera_Tessellate")
        panel = task_tessellate.current()
        result["panel_open"] = panel is not None
        panel.set_values(cells=30, backend="numpy", placement="random", seed=1)
        result["accepted"] = panel.accept()
        result["panel_closed"] = task_tessellate.current() is None
        obj = doc.getObject("Tessellation")
        vobj = obj.ViewObject
        result["status"] = obj.Status
        result["cells"] = obj.CellCount
        result["vp"] = type(vobj.Proxy).__name__
        result["coloring"] = bool(vobj.Coloring)
        result["source_hidden"] = not vase.ViewObject.Visibility
        result["children"] = [o.Name for o in vobj.claimChildren()]
        result["can_undo"] = "Tessellate" in doc.UndoNames
        view = FreeCADGui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()
        view.saveImage(IMAGE_PATH, 800, 600, "White")
        result["image"] = os.path.isfile(IMAGE_PATH)
        doc.saveAs(GUI_FCSTD)
        FreeCAD.closeDocument(doc.Name)

        # Saved by the GUI, reopened: the view provider and its colours come back.
        gdoc = FreeCAD.openDocument(GUI_FCSTD)
        FreeCADGui.updateGui()
        gobj = gdoc.getObject("Tessellation")
        result["reopened_vp"] = type(getattr(gobj.ViewObject, "Proxy", None)).__name__
        result["reopened_coloring"] = bool(gobj.ViewObject.Coloring)
        result["reopened_growth_runs"] = gobj.GrowthRuns
        view = FreeCADGui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()
        view.saveImage(REOPENED_IMAGE_PATH, 800, 600, "White")
        FreeCAD.closeDocument(gdoc.Name)

        if HEADLESS_FCSTD:
            hdoc = FreeCAD.openDocument(HEADLESS_FCSTD)
            import time
            for _ in range(20):  # the observer attaches from a timer
                QtGui.QApplication.processEvents()
                time.sleep(0.01)
            hobj = hdoc.getObject("Tessellation")
            result["headless_vp"] = type(getattr(hobj.ViewObject, "Proxy", None)).__name__
            result["headless_coloring"] = bool(hobj.ViewObject.Coloring)
            result["headless_growth_runs"] = hobj.GrowthRuns
            result["headless_cells"] = hobj.CellCount
            FreeCAD.closeDocument(hdoc.Name)
    except Exception:
        result["error"] = traceback.format_exc()
    finally:
        save()
        QtCore.QTimer.singleShot(0, FreeCADGui.getMainWindow().close)


QtCore.QTimer.singleShot(0, run)  # once the event loop runs and the main window is up
"""


def _colour_clusters(path: Path) -> tuple:
    """(clusters, model pixels): distinct colours among the non-background pixels.

    Shading scales a colour's brightness, so pixels are grouped by chromaticity
    ``(r, g, b) / (r + g + b)`` in steps of 0.025; a cluster needs 0.3% of the model's pixels.
    """
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    pixels = rgb.reshape(-1, 3)
    background = (pixels > 245).all(axis=1)
    model = pixels[~background & (pixels.sum(axis=1) > 60)]
    if len(model) == 0:
        return 0, 0
    chroma = model / model.sum(axis=1, keepdims=True)
    keys = np.round(chroma[:, :2] / 0.025).astype(np.int64)
    _, counts = np.unique(keys, axis=0, return_counts=True)
    return int((counts >= 0.003 * len(model)).sum()), int(len(model))


def test_gui_tessellate_command_shows_cell_colours(built, tmp_path: Path):
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    _, fcstd = built
    home = _linked_home(tmp_path)
    result_path, image = tmp_path / "gui.json", tmp_path / "tessellation.png"
    reopened_image = tmp_path / "reopened.png"
    macro = tmp_path / "tessera_gui_tessellate.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nIMAGE_PATH = {str(image)!r}\n"
                     f"REOPENED_IMAGE_PATH = {str(reopened_image)!r}\n"
                     f"GUI_FCSTD = {str(tmp_path / 'gui.FCStd')!r}\n"
                     f"HEADLESS_FCSTD = {str(fcstd)!r}\nWATCHDOG_S = 240\n" + GUI_MACRO)
    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home, TESSERA_VENV=str(VENV)), tmp_path, timeout=300)
    result = _result(result_path, run)
    assert run.returncode == 0, f"FreeCAD exited with {run.returncode}:\n{run.stdout}"
    assert result["workbench"] == "TesseraWorkbench"
    assert result["command_active"] in (True, None)
    assert result["panel_open"] and result["accepted"] and result["panel_closed"]
    assert result["status"].startswith("ok: 30 cells"), result["status"]
    assert result["cells"] == 30
    assert result["vp"] == "ViewProviderTessellation" and result["coloring"]
    assert result["source_hidden"] and result["children"] == ["Vase"]
    assert result["can_undo"]
    assert result["dialogs"] == [], result["dialogs"]
    assert result["headless_vp"] == "ViewProviderTessellation" and result["headless_coloring"]
    assert result["headless_growth_runs"] == 2 and result["headless_cells"] == 26
    assert not _tessera_errors(run.stdout), "\n".join(_tessera_errors(run.stdout))

    assert result["image"] and image.is_file()
    clusters, pixels = _colour_clusters(image)
    assert pixels > 20_000, f"the model covers only {pixels} pixels of the screenshot"
    assert clusters >= 8, f"only {clusters} colour clusters on the model: cells not coloured?"
    assert result["reopened_vp"] == "ViewProviderTessellation" and result["reopened_coloring"]
    assert result["reopened_growth_runs"] == 1, "reopening in the GUI must not regrow"
    reopened_clusters, _ = _colour_clusters(reopened_image)
    assert reopened_clusters >= 8, f"reopened document shows {reopened_clusters} colour clusters"
    keep = os.environ.get("TESSERA_KEEP_SCREENSHOT")
    if keep:  # refresh docs/images/freecad_tessellation.png with TESSERA_KEEP_SCREENSHOT=path
        Path(keep).write_bytes(image.read_bytes())
