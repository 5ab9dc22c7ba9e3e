"""The Edit task panel, the preferences and the command icons.

- ``op_for_pick`` / ``pending_op`` (``freecad_workbench.gui.task_edit``) need neither FreeCAD nor
  Qt: they are tested here directly on a small tessellation (an icosphere, 10 cells, numpy), and
  every op they make is applied to the editor, so the engine accepts it.
- ``preferences.defaults()`` is headless-safe: without FreeCAD loaded it gives the engine's
  defaults (and never imports FreeCAD); with a parameter group it reads it, falling back on
  unset or invalid values.
- The GUI step runs the real ``freecad`` under Xvfb (a macro, as in the other FreeCAD tests):
  the preferences page saves a shell thickness, a tessellation of the built-in vase is opened in
  the Edit panel, one insert goes through the panel's pick handler (as a click does), a freeze
  through its Coin mouse callback at the view's centre, undo through the panel; then the
  Decompose command (which must use the preferred shell) and the Fabricate command; screenshots.
"""

from __future__ import annotations

import ast
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from test_freecad_addon import ROOT, _isolated_env, _run, _skip_unless, _tessera_errors
from test_freecad_tessellation import GUI_EPILOGUE, MACRO_GUARD, VENV, _colour_clusters, _linked_home, _result

from freecad_workbench import paths

# --------------------------------------------------------------------------- op_for_pick


@pytest.fixture
def editor():
    """A fresh editor: 10 cells on an icosphere of radius 20 mm (642 vertices), numpy."""
    from core.editing.editor import TessellationEditor
    from core.fields import get_backend
    from core.mesh.models import icosphere
    from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

    vertices, faces = icosphere(3)
    ctx = MeshContext(vertices * 20.0, faces)
    backend = get_backend("numpy")
    tess = tessellate(ctx, TessellationOptions(cells=10, seed=3, backend="numpy"),
                      backend=backend)
    return TessellationEditor.from_tessellation(tess, backend)


def _points(editor):
    return np.asarray(editor.context.input_vertices, dtype=np.float64)


def _far_vertex(editor) -> int:
    """The vertex farthest from every seed."""
    pts = _points(editor)
    seeds = [editor.cells[c].pins[0] for c in editor.cell_ids]
    far = np.min(np.linalg.norm(pts[:, None] - pts[seeds][None], axis=2), axis=1)
    return int(np.argmax(far))


def _on(editor, vertex: int, lift: float = 0.05):
    """A point near ``vertex``, slightly off the surface (as a pick on a facet is)."""
    p = _points(editor)[vertex]
    return (p * (1.0 + lift / np.linalg.norm(p))).tolist()


def _vertex_of(editor, cell: int) -> int:
    return int(editor.cells[cell].pins[0])


def test_task_edit_imports_without_freecad_or_qt():
    from freecad_workbench.gui import task_edit

    assert set(task_edit.MODES) == {"insert", "remove", "move", "merge", "freeze", "seed_line",
                                    "seed_ring", "paint", "relax"}
    assert set(task_edit.HINTS) == set(task_edit.MODES)
    for module in ("FreeCAD", "FreeCADGui", "PySide", "PySide2"):
        assert module not in sys.modules, f"importing task_edit loaded {module}"


def test_insert_remove_freeze(editor):
    from freecad_workbench.gui.task_edit import nearest_vertex, op_for_pick

    state: dict = {}
    vertex = _far_vertex(editor)
    assert nearest_vertex(editor, _on(editor, vertex), state) == vertex
    op = op_for_pick("insert", editor, _on(editor, vertex), state)
    assert op == {"op": "insert", "vertex": vertex}
    before = len(editor.cells)
    assert editor.apply(op).cells_after == before + 1
    new_cell = int(editor.input_labels[vertex])

    op = op_for_pick("freeze", editor, _on(editor, vertex), state)
    assert op == {"op": "freeze", "cells": [new_cell]}
    editor.apply(op)
    assert op_for_pick("freeze", editor, _on(editor, vertex), state) == \
        {"op": "unfreeze", "cells": [new_cell]}, "a second pick unfreezes (toggle)"
    editor.apply({"op": "unfreeze", "cells": [new_cell]})

    op = op_for_pick("remove", editor, _on(editor, vertex), state)
    assert op == {"op": "remove", "cell": new_cell}
    assert editor.apply(op).cells_after == before


def test_move_and_merge_take_two_picks(editor):
    from freecad_workbench.gui.task_edit import describe_picks, op_for_pick

    state: dict = {}
    cell = editor.cell_ids[2]
    target = _far_vertex(editor)
    assert op_for_pick("move", editor, _on(editor, _vertex_of(editor, cell)), state) is None
    assert state["cell"] == cell and f"cell {cell}" in describe_picks("move", state)
    op = op_for_pick("move", editor, _on(editor, target), state)
    assert op == {"op": "move", "cell": cell, "vertex": target} and "cell" not in state
    editor.apply(op)
    assert editor.cells[cell].pins[0] == target

    a, b = (int(x) for x in editor.adjacency()[0])
    assert op_for_pick("merge", editor, _on(editor, _vertex_of(editor, a)), state) is None
    # the same cell again keeps waiting for a different one
    assert op_for_pick("merge", editor, _on(editor, _vertex_of(editor, a)), state) is None
    op = op_for_pick("merge", editor, _on(editor, _vertex_of(editor, b)), state)
    assert op == {"op": "merge", "cells": [a, b]}
    before = len(editor.cells)
    assert editor.apply(op).cells_after == before - 1


def test_seed_line_and_paint_collect_until_apply(editor):
    from freecad_workbench.gui.task_edit import clear_picks, op_for_pick, pending_op

    pts = _points(editor)
    start = _far_vertex(editor)
    # three points along a short arc around the far vertex
    near = np.argsort(np.linalg.norm(pts - pts[start], axis=1))[1:40]
    line = [int(near[-1]), start, int(near[-2])]
    state: dict = {}
    assert pending_op("seed_line", editor, state) is None
    for v in line:
        assert op_for_pick("seed_line", editor, pts[v].tolist(), state) is None
    op = pending_op("seed_line", editor, state)
    assert op["op"] == "seed_line" and np.allclose(op["points"], pts[line])
    before = len(editor.cells)
    assert editor.apply(op).cells_after == before + 1
    clear_picks(state)
    assert pending_op("seed_line", editor, state) is None

    edge = np.linalg.norm(pts[editor.context.input_faces[:, 0]]
                          - pts[editor.context.input_faces[:, 1]], axis=1).mean()
    state = {"brush": 1.5 * edge}
    target = int(np.argmin(pts[:, 2]))  # the south pole: far from the line
    assert op_for_pick("paint", editor, pts[target].tolist(), state) is None
    first = list(state["vertices"])
    assert target in first and len(first) > 1
    neighbour = int(np.argsort(np.linalg.norm(pts - pts[target], axis=1))[3])
    op_for_pick("paint", editor, pts[neighbour].tolist(), state)
    assert set(first) <= set(state["vertices"])
    op = pending_op("paint", editor, state)
    assert op == {"op": "paint", "vertices": state["vertices"]}
    assert editor.apply(op).cells_after == before + 2


def test_seed_ring_axis_is_the_surface_normal(editor):
    from freecad_workbench.gui.task_edit import op_for_pick

    vertex = _far_vertex(editor)
    point = _on(editor, vertex, lift=0.0)
    op = op_for_pick("seed_ring", editor, point, {"radius": 6.0})
    assert op["op"] == "seed_ring" and op["radius"] == 6.0 and op["center"] == point
    radial = np.asarray(point) / np.linalg.norm(point)
    assert float(np.dot(op["axis"], radial)) > 0.99, "axis must be the outward normal"
    assert abs(np.linalg.norm(op["axis"]) - 1.0) < 1e-9
    before = len(editor.cells)
    assert editor.apply(op).cells_after == before + 1
    # without a radius: a default from the mesh's edge length
    assert op_for_pick("seed_ring", editor, point, {})["radius"] > 0


def test_relax_pick_is_local_and_apply_is_global(editor):
    from freecad_workbench.gui.task_edit import op_for_pick, pending_op

    cell = editor.cell_ids[4]
    op = op_for_pick("relax", editor, _on(editor, _vertex_of(editor, cell)), {"iterations": 2})
    assert op == {"op": "relax", "iterations": 2, "cells": [cell]}
    editor.apply(op)
    op = pending_op("relax", editor, {"iterations": 1})
    assert op == {"op": "relax", "iterations": 1}
    assert editor.apply(op).cells_after == 10


def test_unknown_mode_is_refused(editor):
    from freecad_workbench.gui.task_edit import op_for_pick

    with pytest.raises(ValueError, match="unknown edit mode"):
        op_for_pick("explode", editor, (0.0, 0.0, 20.0), {})


# --------------------------------------------------------------------------- preferences


class _Group:
    """A stand-in for a FreeCAD parameter group."""

    def __init__(self, floats=None, strings=None):
        self.floats, self.strings = dict(floats or {}), dict(strings or {})

    def GetFloat(self, name, default=0.0):
        return self.floats.get(name, default)

    def GetString(self, name, default=""):
        return self.strings.get(name, default)

    def SetFloat(self, name, value):
        self.floats[name] = value

    def SetString(self, name, value):
        self.strings[name] = value


def test_defaults_fall_back_to_the_engine():
    from core.fabrication.fabricate import FabricateParams
    from core.decomposition.parts import DecomposeParams

    from freecad_workbench.gui import preferences

    engine = preferences.core_defaults()
    dec, fab = DecomposeParams(), FabricateParams()
    assert engine == {"build_volume": tuple(fab.build_volume), "shell": dec.shell,
                      "clearance": dec.clearance, "connector": fab.connector,
                      "backend": "auto"}
    assert "FreeCAD" not in sys.modules
    assert preferences.defaults() == engine, "without FreeCAD loaded: the engine's defaults"
    assert "FreeCAD" not in sys.modules, "defaults() must never import FreeCAD"

    assert preferences.defaults(_Group()) == engine, "an empty group: the engine's defaults"
    group = _Group()
    preferences.store({"build_volume": (200, 150, 100), "shell": 1.5, "clearance": 0.0,
                       "connector": "bolt:M4", "backend": "numpy"}, group)
    assert preferences.defaults(group) == {"build_volume": (200.0, 150.0, 100.0), "shell": 1.5,
                                           "clearance": 0.0, "connector": "bolt:M4",
                                           "backend": "numpy"}
    bad = _Group({"BuildVolumeX": -1.0, "ShellThickness": 0.0, "Clearance": -1.0},
                 {"Connector": "glue", "Backend": "cuda"})
    assert preferences.defaults(bad) == engine, "invalid values fall back"


def test_commands_have_their_own_icons_and_edit_is_registered():
    tree = ast.parse((ROOT / "freecad_workbench" / "gui" / "commands.py").read_text())
    values = {t.id: node.value for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
              for t in ([node.target] if isinstance(node, ast.AnnAssign) else node.targets)
              if isinstance(t, ast.Name)}
    commands = {k.value for k in values["COMMANDS"].keys}
    assert "Tessera_Edit" in commands
    assert "Tessera_Edit" in ast.literal_eval(values["TOOLBAR"])
    assert "Tessera_Edit" in ast.literal_eval(values["MENU"])
    for name in ("Tessera_Edit", "Tessera_Decompose", "Tessera_Fabricate",
                 "Tessera_MoveCut", "Tessera_ExportParts"):
        path = Path(paths.icon(name))
        assert path.is_file(), f"{name} has no icon"
        root = ET.parse(path).getroot()
        assert root.tag == "{http://www.w3.org/2000/svg}svg" and root.get("viewBox")
    assert "preferences" in (ROOT / "InitGui.py").read_text()


# --------------------------------------------------------------------------- GUI


GUI_MACRO = r"""
import json, os, threading, time, traceback
import FreeCAD, FreeCADGui
from PySide import QtCore, QtGui

result = {"dialogs": [], "t": {}}
T0 = time.time()


def mark(name):
    result["t"][name] = round(time.time() - T0, 1)

""" + MACRO_GUARD + r"""


def close_dialogs():
    box = QtGui.QApplication.activeModalWidget()
    if box is not None:
        result["dialogs"].append(box.windowTitle())
        box.reject()


closer = QtCore.QTimer(FreeCADGui.getMainWindow())
closer.timeout.connect(close_dialogs)
closer.start(200)


def active(name):
    cmd = FreeCADGui.Command.get(name) if hasattr(FreeCADGui, "Command") else None
    return bool(cmd.isActive()) if cmd is not None else None


def pump(seconds=0.3):
    end = time.time() + seconds
    while time.time() < end:
        QtGui.QApplication.processEvents()
        time.sleep(0.01)


def window_shot(path, key):
    # the whole main window as a picture, and what it shows: toolbars, tree labels, task panel
    mw = FreeCADGui.getMainWindow()
    for tree in mw.findChildren(QtGui.QTreeWidget):
        tree.expandAll()
    pump(0.5)
    labels = []
    for tree in mw.findChildren(QtGui.QTreeWidget):
        if tree.isVisible():
            it = QtGui.QTreeWidgetItemIterator(tree)
            while it.value():
                labels.append(it.value().text(0))
                it += 1
    # a widget grab leaves the OpenGL 3D view blank: render the view at its size and paint it in
    shot = mw.grab()
    sub = mw.findChild(QtGui.QMdiArea).activeSubWindow()
    pasted = False
    if sub is not None:
        canvas = sub.widget()
        corner = canvas.mapTo(mw, QtCore.QPoint(0, 0))
        rendered = path + ".view.png"
        FreeCADGui.ActiveDocument.ActiveView.saveImage(rendered, canvas.width(), canvas.height(), "Current")
        painter = QtGui.QPainter(shot)
        painter.drawImage(corner, QtGui.QImage(rendered))
        painter.end()
        os.remove(rendered)
        pasted = True
    result["window_" + key] = {
        "saved": bool(shot.save(path)),
        "view_pasted": pasted,
        "size": [mw.width(), mw.height()],
        "toolbars": [b.windowTitle() for b in mw.findChildren(QtGui.QToolBar) if b.isVisible()],
        "tree": labels,
        "task_panel": bool(FreeCADGui.Control.activeDialog()),
    }


def run():
    try:
        FreeCADGui.getMainWindow().showMaximized()
        FreeCADGui.activateWorkbench("TesseraWorkbench")
        result["workbench"] = FreeCADGui.activeWorkbench().name()
        import numpy as np
        from core.mesh.models import default_model
        from freecad_workbench import api
        from freecad_workbench.features.meshconv import freecad_mesh
        from freecad_workbench.gui import preferences, task_edit

        # The preferences page: load, change the shell thickness, save.
        result["page_registered"] = bool(preferences._REGISTERED)  # by InitGui at start-up
        # Edit > Preferences builds the page (the closer timer rejects the modal dialog)
        built = preferences.TesseraPreferencePage.built
        FreeCADGui.runCommand("Std_DlgPreferences")
        pump(0.5)
        result["page_built_by_dialog"] = preferences.TesseraPreferencePage.built - built
        result["preferences_dialog"] = result["dialogs"]
        result["dialogs"] = []
        page = preferences.TesseraPreferencePage()
        page.loadSettings()
        result["page_shell_loaded"] = page.shell.value()
        page.shell.setValue(1.2)
        page.saveSettings()
        result["defaults"] = preferences.defaults()

        doc = FreeCAD.newDocument("GuiEdit")
        tess = api.make_tessellation(doc, freecad_mesh(*default_model()), cells=CELLS,
                                     backend="numpy")
        doc.recompute()
        mark("grown")
        tess.Source.ViewObject.Visibility = False  # as the Tessellate command does
        result["cells_grown"] = tess.CellCount
        view = FreeCADGui.ActiveDocument.ActiveView
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()

        FreeCADGui.Selection.clearSelection()
        result["edit_active_without_selection"] = active("Tessera_Edit")
        FreeCADGui.Selection.addSelection(tess)
        result["edit_active"] = active("Tessera_Edit")
        FreeCADGui.runCommand("Tessera_Edit")
        panel = task_edit.current()
        result["panel_open"] = panel is not None
        result["picking_on"] = panel._callback is not None
        result["selection_while_editing"] = len(FreeCADGui.Selection.getSelection())

        # One insert through the panel's pick handler, at a mesh point far from every seed.
        pts = np.array([(p.x, p.y, p.z) for p in tess.Mesh.Topology[0]])
        seeds = list(tess.Seeds)
        far = np.min(np.linalg.norm(pts[:, None, :] - pts[seeds][None], axis=2), axis=1)
        vertex = int(np.argmax(far))
        panel.set_mode("insert")
        before = tess.CellCount
        op = panel.handle_pick(tuple(pts[vertex]))
        mark("inserted")
        result["insert_op"] = op
        result["cells_before"] = before
        result["cells_after"] = tess.CellCount
        result["label_at_pick"] = tess.Labels[vertex]
        result["last"] = panel.last
        result["status_text"] = panel.status.text()
        result["history"] = list(tess.EditHistory)

        # A click at the view's centre, through the Coin mouse callback: freeze, then undo.
        panel.set_mode("freeze")
        w, h = view.getSize()
        position = (int(w // 2), int(h // 2))
        result["centre_hits"] = panel.point_at(position) is not None
        result["centre_info"] = str(view.getObjectInfo(position))
        result["size"] = [w, h]
        panel.on_mouse({"Type": "SoMouseButtonEvent", "Button": "BUTTON1", "State": "DOWN",
                        "Position": position})
        # what FreeCAD's own selection does on a click: the panel must undo it
        FreeCADGui.Selection.addSelection(tess)
        panel.on_mouse({"Type": "SoMouseButtonEvent", "Button": "BUTTON1", "State": "UP",
                        "Position": position})
        pump(0.5)
        result["selection_after_click"] = len(FreeCADGui.Selection.getSelection())
        editor = api.tessellation_editor(tess)
        result["frozen_after_click"] = [c for c in editor.cell_ids if editor.cells[c].frozen]
        result["last_after_click"] = panel.last
        panel.undo()
        editor = api.tessellation_editor(tess)
        result["frozen_after_undo"] = [c for c in editor.cell_ids if editor.cells[c].frozen]
        # move by dragging: press on a cell at the centre, release 40 px to the right
        panel.set_mode("move")
        editor = api.tessellation_editor(tess)
        start_point = panel.point_at(position)
        end_pos = (position[0] + 40, position[1])
        end_point = panel.point_at(end_pos)
        result["drag_points"] = [start_point is not None, end_point is not None]
        history_before = len(tess.EditHistory)
        panel.on_mouse({"Type": "SoMouseButtonEvent", "Button": "BUTTON1", "State": "DOWN", "Position": position})
        pump(0.3)
        panel.on_mouse({"Type": "SoMouseButtonEvent", "Button": "BUTTON1", "State": "UP", "Position": end_pos})
        pump(0.5)
        result["drag_last"] = panel.last
        result["drag_history"] = [history_before, len(tess.EditHistory)]
        if tess.EditHistory:
            result["drag_op"] = json.loads(tess.EditHistory[-1])
        panel.undo()
        # an error keeps the panel open: remove a cell that does not exist
        print("TESSERA-EDIT-ERROR-BEGIN", flush=True)
        result["bad_op"] = panel.apply({"op": "remove", "cell": 99999})
        print("TESSERA-EDIT-ERROR-END", flush=True)
        result["panel_open_after_error"] = task_edit.current() is panel
        result["cells_after_error"] = tess.CellCount

        view.fitAll()
        FreeCADGui.updateGui()
        view.saveImage(EDIT_IMAGE, 800, 600, "White")
        window_shot(WINDOW_EDIT_IMAGE, "edit")
        panel.reject()
        result["panel_closed"] = task_edit.current() is None

        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(tess)
        FreeCADGui.runCommand("Tessera_Decompose")
        mark("decomposed")
        [dec] = api.find_decompositions(doc)
        result["dec_status"] = dec.Status
        result["dec_shell"] = float(dec.Shell)
        result["dec_shells"] = dec.ShellCount
        # each shell in its cell's colour: the colour the tessellation shows on that cell's faces
        labels, face_colors = list(tess.Labels), list(tess.FaceColors)
        shown = {}
        for i, (a, b, c) in enumerate(tess.Mesh.Topology[1]):
            if labels[a] == labels[b] == labels[c]:
                shown.setdefault(labels[a], [round(x, 3) for x in face_colors[i][:3]])
        result["shell_colours"] = [
            [[round(x, 3) for x in s.ViewObject.ShapeColor[:3]], shown.get(tess.CellIds[s.PartCell])]
            for s in dec.Group if getattr(s, "PartKind", "") == "shell"]
        profile = [g for g in dec.Group if g.Label == "StepProfile"]
        result["profile_visible"] = [s.Visibility for g in profile for s in g.Group]
        tess.Visibility = False
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()
        window_shot(WINDOW_DECOMPOSITION_IMAGE, "decomposition")
        FreeCADGui.runCommand("Tessera_Fabricate")
        mark("fabricated")
        [fab] = api.find_fabrications(doc)
        result["fab_status"] = fab.Status
        result["fab_parts"] = fab.PartCount
        result["fab_connector"] = fab.Connector
        view.viewIsometric()
        view.fitAll()
        FreeCADGui.updateGui()
        view.saveImage(FINAL_IMAGE, 800, 600, "White")
        result["images"] = [os.path.isfile(EDIT_IMAGE), os.path.isfile(FINAL_IMAGE)]
""" + GUI_EPILOGUE

def _largest_share(path: Path) -> float:
    """Share of the model's pixels in the most common chromaticity (as ``_colour_clusters``)."""
    from PIL import Image

    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64).reshape(-1, 3)
    model = rgb[~(rgb > 245).all(axis=1) & (rgb.sum(axis=1) > 60)]
    keys = np.round(model[:, :2] / model.sum(axis=1, keepdims=True) / 0.025).astype(np.int64)
    _, counts = np.unique(keys, axis=0, return_counts=True)
    return float(counts.max() / len(model))


CELLS = 12  # 16 cells on the vase fail in the engine (border retraction), 12 work


def test_gui_edit_panel_insert_then_decompose_and_fabricate(tmp_path: Path):
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    home = _linked_home(tmp_path)
    result_path = tmp_path / "gui.json"
    edit_image, final_image = tmp_path / "edit.png", tmp_path / "final.png"
    windows = {"edit": tmp_path / "freecad_window_edit.png",
               "decomposition": tmp_path / "freecad_window_decomposition.png"}
    macro = tmp_path / "tessera_gui_edit.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nEDIT_IMAGE = {str(edit_image)!r}\n"
                     f"FINAL_IMAGE = {str(final_image)!r}\nCELLS = {CELLS}\n"
                     f"WINDOW_EDIT_IMAGE = {str(windows['edit'])!r}\n"
                     f"WINDOW_DECOMPOSITION_IMAGE = {str(windows['decomposition'])!r}\n"
                     "WATCHDOG_S = 200\n" + GUI_MACRO)
    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home, TESSERA_VENV=str(VENV)), tmp_path, timeout=240)
    result = _result(result_path, run)
    assert run.returncode == 0, f"FreeCAD exited with {run.returncode}:\n{run.stdout}"
    assert result["workbench"] == "TesseraWorkbench"

    # preferences: the page saved to the parameter group, defaults() reads it
    assert result["page_registered"] and "preferences page not added" not in run.stdout
    assert result["page_built_by_dialog"] >= 1, result["preferences_dialog"]
    assert result["page_shell_loaded"] == 1.0
    assert result["defaults"]["shell"] == 1.2 and result["defaults"]["backend"] == "auto"

    # the panel and the insert through its pick handler
    assert result["cells_grown"] == CELLS
    assert result["edit_active_without_selection"] is not True
    assert result["edit_active"] is not False
    assert result["panel_open"] and result["picking_on"]
    assert result["selection_while_editing"] == 0, \
        "the panel clears the selection (its highlight hides the cell colours)"
    assert result["insert_op"]["op"] == "insert"
    assert result["cells_after"] == result["cells_before"] + 1 == CELLS + 1
    assert result["label_at_pick"] == CELLS, "the new cell (next id) owns the picked vertex"
    assert result["last"]["op"] == "insert" and result["last"]["cells"] == CELLS + 1
    assert "insert" in result["status_text"] and f"{CELLS + 1} cells" in result["status_text"]
    assert len(result["history"]) == 1

    # the Coin mouse callback path (getObjectInfo at the view's centre), then undo
    assert result["centre_hits"], "the view's centre should be on the vase"
    assert len(result["frozen_after_click"]) == 1, result
    assert result["last_after_click"]["op"] == "freeze"
    assert result["frozen_after_undo"] == []

    # a drag in move mode moves the pressed cell's seed to where the mouse is released
    assert result["drag_points"] == [True, True], "both ends of the drag on the vase"
    assert result["drag_last"]["op"] == "move", result["drag_last"]
    assert result["drag_history"][1] == result["drag_history"][0] + 1
    assert result["drag_op"]["op"] == "move"

    # an error: one line in the Report view, the panel stays open, nothing changes
    assert result["bad_op"] is None and result["panel_open_after_error"]
    assert result["cells_after_error"] == CELLS + 1
    window = run.stdout.split("TESSERA-EDIT-ERROR-BEGIN", 1)[1].split("TESSERA-EDIT-ERROR-END")[0]
    lines = [line for line in window.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Tessera: ") and "99999" in lines[0], window
    assert result["panel_closed"]
    assert result["selection_after_click"] == 0, "a click must not leave the cells highlighted"

    # decompose (with the preferred shell) and fabricate, through the commands
    assert result["dec_status"].startswith(f"ok: {CELLS + 1} shells"), result["dec_status"]
    assert result["dec_shell"] == 1.2
    assert result["fab_status"].startswith("ok: "), result["fab_status"]
    assert result["fab_parts"] > CELLS and result["fab_connector"] == "snap"
    assert result["dialogs"] == [], result["dialogs"]
    assert not _tessera_errors(run.stdout), "\n".join(_tessera_errors(run.stdout))

    assert result["images"] == [True, True]
    clusters, pixels = _colour_clusters(edit_image)
    assert pixels > 20_000, f"the model covers only {pixels} pixels of the screenshot"
    assert clusters >= 8, f"only {clusters} colour clusters on the edited tessellation"
    assert _largest_share(edit_image) < 0.5, \
        "one colour covers half the model: the cells are not coloured (selection highlight?)"
    final_clusters, final_pixels = _colour_clusters(final_image)
    assert final_pixels > 10_000 and final_clusters >= 2, (final_clusters, final_pixels)

    # shells wear their cells' colours (a user matches a shell to its cell); the step profile,
    # labelled for what it is, waits hidden
    pairs = result["shell_colours"]
    assert len(pairs) == CELLS + 1 and all(shell == cell for shell, cell in pairs), pairs
    assert len({tuple(shell) for shell, _ in pairs}) >= 4, pairs
    assert result["profile_visible"] and not any(result["profile_visible"]), result["profile_visible"]

    # the whole window, as the docs show it: the Tessera toolbar, the task panel while editing,
    # the model tree with the stage objects and a decomposition in the 3D view
    edit, dec = result["window_edit"], result["window_decomposition"]
    for shot in (edit, dec):
        assert shot["saved"] and shot["size"][0] >= 1000 and shot["size"][1] >= 700, shot
        assert "Tessera" in shot["toolbars"] and shot["view_pasted"], shot
    assert edit["task_panel"], "the Edit task panel is open in the edit screenshot"
    assert not dec["task_panel"]
    tree = " ".join(dec["tree"])
    assert "Tessellation" in tree and "Decomposition" in tree, dec["tree"]
    clusters, pixels = _colour_clusters(windows["decomposition"])
    assert pixels > 50_000 and clusters >= 4, (clusters, pixels)
    target = os.environ.get("TESSERA_DOC_IMAGES")   # set to docs/images to refresh the docs' pictures
    if target:
        for path in windows.values():
            shutil.copyfile(path, Path(target) / path.name)
