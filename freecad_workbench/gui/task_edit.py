"""Task panel of Tessera_Edit: edit a Tessellation's cells by picking in the 3D view (GUI only).

Two layers:

- :func:`op_for_pick` and :func:`pending_op` turn a picked point (mm, in the tessellation mesh's
  own coordinates) and the panel's pick state into an editor op dict (``{"op": "insert",
  "vertex": 123}``, ...) or ``None`` while a mode still waits for more picks. They need only
  numpy/scipy and a ``core.editing.editor.TessellationEditor``: no FreeCAD, no Qt, so tests call them
  directly.
- :class:`EditTaskPanel` (FreeCAD and Qt imported lazily, inside its methods) shows the modes,
  catches left clicks on the tessellation through a Coin event callback
  (``view.addEventCallback("SoMouseButtonEvent", ...)`` plus ``view.getObjectInfo``), maps them
  with :func:`op_for_pick` and applies each op through :func:`freecad_workbench.api.apply_edits`
  (persisted in the document, colours refreshed). Errors are one line in the Report view; the
  panel stays open. :func:`current` returns the open panel (macros and tests call its
  :meth:`EditTaskPanel.handle_pick` with a point, as a click does).

Modes and what a pick does:

============  ===================================================================================
insert        a new cell seeded at the picked vertex
remove        removes the picked cell
move          1st pick: the cell; 2nd pick: the vertex its seed moves to
merge         1st pick: a cell; 2nd pick: another cell; they merge
freeze        toggles the picked cell frozen / unfrozen
seed_line     each pick adds a point; *Apply* seeds one cell along the polyline
seed_ring     a ring cell: centre at the pick, axis = surface normal there, radius from the panel
paint         each pick paints the vertices within the brush radius; *Apply* makes them one cell
relax         a pick relaxes the picked cell (local Lloyd); *Apply* relaxes all cells
============  ===================================================================================
"""

from __future__ import annotations

import time
import traceback
from typing import Optional, Sequence

#: Edit modes, in the panel's order.
MODES = ("insert", "remove", "move", "merge", "freeze", "seed_line", "seed_ring", "paint",
         "relax")

#: What the panel tells the user to do in each mode.
HINTS = {
    "insert": "Click on the model: a new cell grows from there.",
    "remove": "Click a cell to remove it.",
    "move": "Drag a cell to where its seed moves (or click the cell, then the point).",
    "merge": "Click a cell, then a neighbouring cell to merge them.",
    "freeze": "Click a cell to freeze it (or unfreeze a frozen one).",
    "seed_line": "Click points along a line, then Apply: one cell along the line.",
    "seed_ring": "Click the ring's centre; axis = surface normal there, radius below.",
    "paint": "Click to paint vertices within the brush radius, then Apply: one cell.",
    "relax": "Click a cell to relax it, or Apply to relax all cells.",
}

#: A release this many pixels (or more) from its press is a drag (move mode).
DRAG_PIXELS = 4

#: Modes that collect picks and need *Apply*.
COLLECTING = ("seed_line", "paint")


# --------------------------------------------------------------------------- pick -> op (pure)


def _mesh_index(editor, state: dict):
    """(KD-tree over the input vertices, vertex normals (n, 3), mean edge length mm), cached in
    ``state`` for this editor."""
    import numpy as np
    from scipy.spatial import cKDTree

    ctx = editor.context
    key = (id(editor), int(ctx.n_input))
    cached = state.get("_index")
    if cached is not None and cached[0] == key:
        return cached[1]
    verts = np.asarray(ctx.input_vertices, dtype=np.float64)
    faces = np.asarray(ctx.input_faces, dtype=np.int64)
    tri = verts[faces]  # (m, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    normals = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    edges = np.concatenate([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]])
    mean_edge = float(np.linalg.norm(edges, axis=1).mean()) if len(edges) else 1.0
    index = (cKDTree(verts), normals, mean_edge)
    state["_index"] = (key, index)
    return index


def nearest_vertex(editor, point: Sequence[float], state: Optional[dict] = None) -> int:
    """Index of the input-mesh vertex nearest to ``point`` ((3,) mm, mesh coordinates).

    The input vertices are the first ``n_input`` vertices of the growth mesh, the ones edits
    take (and the tessellation object's ``Mesh`` points, in order)."""
    state = {} if state is None else state
    tree, _, _ = _mesh_index(editor, state)
    _, idx = tree.query([float(c) for c in point])
    return int(idx)


def cell_at(editor, vertex: int) -> Optional[int]:
    """The cell id of an input vertex, or ``None`` where no cell owns it."""
    cell = int(editor.input_labels[int(vertex)])
    return cell if cell in editor.cells else None


def vertex_normal(editor, vertex: int, state: Optional[dict] = None) -> list:
    """Unit (area-weighted) surface normal at an input vertex, as ``[x, y, z]``."""
    state = {} if state is None else state
    _, normals, _ = _mesh_index(editor, state)
    return [float(c) for c in normals[int(vertex)]]


def mean_edge_length(editor, state: Optional[dict] = None) -> float:
    """Mean edge length of the input mesh, mm (the panel's default brush radius)."""
    state = {} if state is None else state
    return _mesh_index(editor, state)[2]


def clear_picks(state: dict) -> None:
    """Forget the picks collected so far (first cell of move/merge, line points, paint)."""
    for key in ("cell", "points", "vertices"):
        state.pop(key, None)


def op_for_pick(mode: str, editor, point: Sequence[float], state: dict) -> Optional[dict]:
    """The editor op a pick at ``point`` makes in ``mode``, or ``None`` (more picks needed, or
    nothing to do there).

    mode : one of :data:`MODES`
    editor : a ``core.editing.editor.TessellationEditor`` (read only; the op is not applied)
    point : (3,) float, mm, in the tessellation mesh's coordinates (the panel removes the
        object's ``Placement``)
    state : the panel's pick state, changed in place: ``cell`` (first pick of move/merge),
        ``points`` (seed_line), ``vertices`` (paint) are collected here; ``radius`` (seed_ring,
        mm), ``brush`` (paint, mm; default one mean edge length), ``iterations`` (relax) are
        read. Caches (keys starting with ``_``) live here too.

    Raises ``ValueError`` for an unknown mode.
    """
    if mode not in MODES:
        raise ValueError(f"unknown edit mode {mode!r}; modes: {', '.join(MODES)}")
    point = [float(c) for c in point]
    vertex = nearest_vertex(editor, point, state)
    cell = cell_at(editor, vertex)

    if mode == "insert":
        return {"op": "insert", "vertex": vertex}
    if mode == "seed_line":
        state.setdefault("points", []).append(point)
        return None
    if mode == "paint":
        import numpy as np

        tree, _, mean_edge = _mesh_index(editor, state)
        brush = float(state.get("brush") or mean_edge)
        found = tree.query_ball_point(point, brush)
        painted = set(state.get("vertices", [])) | {vertex} | {int(v) for v in found}
        state["vertices"] = sorted(int(v) for v in np.unique(list(painted)))
        return None
    if mode == "seed_ring":
        radius = float(state.get("radius") or 0.0)
        if radius <= 0:
            radius = 5.0 * mean_edge_length(editor, state)
        return {"op": "seed_ring", "center": point, "axis": vertex_normal(editor, vertex, state),
                "radius": radius}
    if cell is None:  # the remaining modes pick a cell
        return None
    if mode == "remove":
        return {"op": "remove", "cell": cell}
    if mode == "freeze":
        return {"op": "unfreeze" if editor.cells[cell].frozen else "freeze", "cells": [cell]}
    if mode == "relax":
        return {"op": "relax", "iterations": int(state.get("iterations", 3)), "cells": [cell]}
    if mode == "move":
        first = state.get("cell")
        if first is None or first not in editor.cells:
            state["cell"] = cell
            return None
        del state["cell"]
        return {"op": "move", "cell": first, "vertex": vertex}
    if mode == "merge":
        first = state.get("cell")
        if first is None or first not in editor.cells or first == cell:
            state["cell"] = cell
            return None
        del state["cell"]
        return {"op": "merge", "cells": [first, cell]}
    return None  # pragma: no cover (every mode is handled above)


def pending_op(mode: str, editor, state: dict) -> Optional[dict]:
    """The op *Apply* makes in ``mode`` from the collected picks, or ``None`` (nothing to
    apply): seed_line from ``state["points"]``, paint from ``state["vertices"]``, relax of all
    cells with ``state["iterations"]``. Leaves ``state`` as it is (the panel clears the picks
    once the op was applied)."""
    if mode == "seed_line" and state.get("points"):
        return {"op": "seed_line", "points": [list(p) for p in state["points"]]}
    if mode == "paint" and state.get("vertices"):
        return {"op": "paint", "vertices": list(state["vertices"])}
    if mode == "relax":
        return {"op": "relax", "iterations": int(state.get("iterations", 3))}
    return None


def describe_picks(mode: str, state: dict) -> str:
    """A short text of what has been picked so far in ``mode``."""
    if mode in ("move", "merge") and state.get("cell") is not None:
        return f"cell {state['cell']} picked; " + ("now the target point" if mode == "move"
                                                   else "now the second cell")
    if mode == "seed_line":
        return f"{len(state.get('points', []))} point(s) picked"
    if mode == "paint":
        return f"{len(state.get('vertices', []))} vertices painted"
    return ""


# --------------------------------------------------------------------------- the panel

_OPEN: Optional["EditTaskPanel"] = None


def current() -> Optional["EditTaskPanel"]:
    """The Edit panel now shown, or ``None``."""
    return _OPEN


def show(obj) -> bool:
    """Open the Edit panel on the computed Tessellation ``obj``.

    Returns False (with one line in the Report view) when another task dialog is open or the
    tessellation has no state to edit yet.
    """
    global _OPEN
    import FreeCAD
    import FreeCADGui

    try:
        panel = EditTaskPanel(obj)
    except Exception as exc:
        FreeCAD.Console.PrintError(f"Tessera: cannot edit {getattr(obj, 'Label', obj)}: "
                                   f"{' '.join(str(exc).split())}\n")
        return False
    try:
        FreeCADGui.Control.showDialog(panel)
    except Exception as exc:  # "Active task dialog found"
        panel.detach()
        FreeCAD.Console.PrintError(f"Tessera: cannot open the Edit panel: {exc}; close the open "
                                   "task dialog first\n")
        return False
    _OPEN = panel
    return True


class EditTaskPanel:
    """Pick-based editing of one Tessellation object (modes, Apply, Undo, Redo, status)."""

    def __init__(self, obj) -> None:
        from PySide import QtGui

        from freecad_workbench import api

        self.obj = obj
        self.editor = api.tessellation_editor(obj)  # raises TesseraError when not computed
        self.state: dict = {"radius": 0.0, "brush": 0.0, "iterations": 3}
        self.last: Optional[dict] = None  # {"op", "ms", "cells"} of the last applied op
        self.errors = 0
        self._callback = None
        self._view = None

        self.form = QtGui.QWidget()
        self.form.setWindowTitle(f"Edit {obj.Label}")
        layout = QtGui.QVBoxLayout(self.form)
        layout.addWidget(QtGui.QLabel(f"Edit the cells of {obj.Label}"))

        form = QtGui.QFormLayout()
        self.mode = QtGui.QComboBox()
        self.mode.addItems([m.replace("_", " ") for m in MODES])
        self.mode.setToolTip("What a left click on the model does")
        form.addRow("Mode", self.mode)
        edge = mean_edge_length(self.editor, self.state)
        self.radius = QtGui.QDoubleSpinBox()
        self.radius.setRange(0.01, 100000.0)
        self.radius.setDecimals(2)
        self.radius.setSuffix(" mm")
        self.radius.setValue(round(8.0 * edge, 2))
        self.radius.setToolTip("Seed ring radius")
        form.addRow("Ring radius", self.radius)
        self.brush = QtGui.QDoubleSpinBox()
        self.brush.setRange(0.01, 100000.0)
        self.brush.setDecimals(2)
        self.brush.setSuffix(" mm")
        self.brush.setValue(round(2.0 * edge, 2))
        self.brush.setToolTip("Paint: vertices within this distance of a click are painted")
        form.addRow("Brush radius", self.brush)
        self.iterations = QtGui.QSpinBox()
        self.iterations.setRange(1, 100)
        self.iterations.setValue(3)
        self.iterations.setToolTip("Relax: Lloyd iterations")
        form.addRow("Relax iterations", self.iterations)
        layout.addLayout(form)

        self.hint = QtGui.QLabel()
        self.hint.setWordWrap(True)
        layout.addWidget(self.hint)
        self.picks = QtGui.QLabel()
        layout.addWidget(self.picks)

        row = QtGui.QHBoxLayout()
        self.apply_button = QtGui.QPushButton("Apply")
        self.apply_button.setToolTip("Seed line / paint: make the cell; relax: relax all cells")
        self.clear_button = QtGui.QPushButton("Clear picks")
        row.addWidget(self.apply_button)
        row.addWidget(self.clear_button)
        layout.addLayout(row)
        row = QtGui.QHBoxLayout()
        self.undo_button = QtGui.QPushButton("Undo")
        self.redo_button = QtGui.QPushButton("Redo")
        row.addWidget(self.undo_button)
        row.addWidget(self.redo_button)
        layout.addLayout(row)
        self.status = QtGui.QLabel(f"{obj.CellCount} cells")
        self.status.setWordWrap(True)
        layout.addWidget(self.status)

        self.mode.currentIndexChanged.connect(self._mode_changed)
        self.apply_button.clicked.connect(self.apply_pending)
        self.clear_button.clicked.connect(self.clear)
        self.undo_button.clicked.connect(self.undo)
        self.redo_button.clicked.connect(self.redo)
        self._mode_changed()
        self.attach()

    # -- modes and picks --------------------------------------------------------------------
    def current_mode(self) -> str:
        return MODES[self.mode.currentIndex()]

    def set_mode(self, mode: str) -> None:
        self.mode.setCurrentIndex(MODES.index(mode))

    def _mode_changed(self, *args) -> None:
        mode = self.current_mode()
        clear_picks(self.state)
        self.hint.setText(HINTS[mode])
        self.radius.setEnabled(mode == "seed_ring")
        self.brush.setEnabled(mode == "paint")
        self.iterations.setEnabled(mode == "relax")
        self.apply_button.setEnabled(mode in COLLECTING or mode == "relax")
        self._show_picks()

    def _sync_state(self) -> None:
        self.state["radius"] = float(self.radius.value())
        self.state["brush"] = float(self.brush.value())
        self.state["iterations"] = int(self.iterations.value())

    def _show_picks(self) -> None:
        self.picks.setText(describe_picks(self.current_mode(), self.state))

    def handle_pick(self, point) -> Optional[dict]:
        """A pick at ``point`` (world coordinates, mm; a ``FreeCAD.Vector`` or three numbers) in
        the current mode: the op applied, or ``None`` (waiting for more picks, or failed)."""
        import FreeCAD

        vec = FreeCAD.Vector(*[float(c) for c in point])
        local = self.obj.Placement.inverse().multVec(vec)
        self._sync_state()
        self.editor = self._editor()
        op = op_for_pick(self.current_mode(), self.editor, (local.x, local.y, local.z),
                         self.state)
        self._show_picks()
        if op is None:
            return None
        return op if self.apply(op) is not None else None

    def apply_pending(self) -> Optional[dict]:
        """*Apply*: the collected seed line or paint, or a global relax."""
        import FreeCAD

        self._sync_state()
        op = pending_op(self.current_mode(), self._editor(), self.state)
        if op is None:
            FreeCAD.Console.PrintWarning("Tessera: nothing to apply: pick points first\n")
            return None
        if self.apply(op) is None:
            return None
        clear_picks(self.state)
        self._show_picks()
        return op

    def clear(self) -> None:
        clear_picks(self.state)
        self._show_picks()

    def undo(self):
        return self.apply({"op": "undo"})

    def redo(self):
        return self.apply({"op": "redo"})

    # -- applying ---------------------------------------------------------------------------
    def _editor(self):
        from freecad_workbench import api

        return api.tessellation_editor(self.obj)

    def apply(self, op: dict):
        """Apply one op through ``api.apply_edits`` (persisted, view refreshed); return its
        report, or ``None`` after an error (one line in the Report view)."""
        import FreeCAD
        import FreeCADGui
        from core.errors import TesseraError

        from freecad_workbench import api

        t0 = time.perf_counter()
        try:
            [report] = api.apply_edits(self.obj, [op])
        except TesseraError as exc:
            self.errors += 1
            # the feature has already put it in Status and the Report view
            if not str(self.obj.Status).startswith("error:"):
                FreeCAD.Console.PrintError(f"Tessera: {self.obj.Label}: "
                                           f"{' '.join(str(exc).split())}\n")
            self.status.setText(f"{op['op']} failed (see the Report view); "
                                f"{self.obj.CellCount} cells")
            return None
        except Exception as exc:  # a bug: one line in the Report view, details in the log
            self.errors += 1
            FreeCAD.Console.PrintError(f"Tessera: {self.obj.Label}: edit failed: internal error: "
                                       f"{type(exc).__name__}: {' '.join(str(exc).split())}\n")
            FreeCAD.Console.PrintLog(traceback.format_exc())
            self.status.setText(f"{op['op']} failed (see the Report view)")
            return None
        ms = 1000.0 * (time.perf_counter() - t0)
        self.editor = self._editor()
        self.last = {"op": op["op"], "ms": ms, "engine_ms": float(report.get("ms", 0.0)),
                     "cells": int(self.obj.CellCount)}
        self.status.setText(f"Last: {op['op']} in {ms:.0f} ms; {self.obj.CellCount} cells")
        try:
            FreeCADGui.updateGui()
        except Exception:
            pass
        return report

    # -- 3D view events ---------------------------------------------------------------------
    def attach(self) -> None:
        """Listen for mouse clicks in the active 3D view. While the panel is open, a click on
        the tessellation does not leave it selected (the selection highlight would hide the
        cell colours); it must stay selectable, or the view cannot pick it."""
        import FreeCADGui

        FreeCADGui.Selection.clearSelection()
        try:
            view = FreeCADGui.ActiveDocument.ActiveView
            self._callback = view.addEventCallback("SoMouseButtonEvent", self.on_mouse)
            self._view = view
        except Exception as exc:  # no 3D view (e.g. a spreadsheet is active)
            import FreeCAD

            self._callback, self._view = None, None
            FreeCAD.Console.PrintWarning(f"Tessera: picking is off (no 3D view: {exc})\n")

    def detach(self) -> None:
        if self._view is not None and self._callback is not None:
            try:
                self._view.removeEventCallback("SoMouseButtonEvent", self._callback)
            except Exception:
                pass
        self._view, self._callback = None, None

    def point_at(self, position) -> Optional[tuple]:
        """The point (world, mm) of the tessellation under the screen ``position`` (x, y), or
        ``None`` when the tessellation is not there."""
        if self._view is None:
            return None
        pos = (int(position[0]), int(position[1]))
        # every object under the cursor, nearest first (the source mesh may lie on top)
        if hasattr(self._view, "getObjectsInfo"):
            found = self._view.getObjectsInfo(pos) or []
        else:
            found = [self._view.getObjectInfo(pos)]
        for info in found:
            if info and info.get("Object") == self.obj.Name:
                return (float(info["x"]), float(info["y"]), float(info["z"]))
        return None

    def on_mouse(self, event: dict) -> None:
        """Coin callback: a left button press on the tessellation becomes a pick (applied from
        the Qt event loop, outside Coin's event traversal)."""
        if event.get("Button") != "BUTTON1":
            return
        from PySide import QtCore

        QtCore.QTimer.singleShot(0, self._deselect)  # FreeCAD selects on press or release
        if event.get("CtrlDown") or event.get("ShiftDown") or event.get("AltDown"):
            return
        position = event.get("Position", (0, 0))
        if event.get("State") == "UP":
            # move mode: a release away from the press ends a drag, as a second click would
            down, self._pressed_at = getattr(self, "_pressed_at", None), None
            if down is None or self.current_mode() != "move" or "cell" not in self.state:
                return
            if abs(position[0] - down[0]) + abs(position[1] - down[1]) <= DRAG_PIXELS:
                return
        elif event.get("State") == "DOWN":
            self._pressed_at = tuple(position)
        else:
            return
        point = self.point_at(position)
        if point is None:
            return
        QtCore.QTimer.singleShot(0, lambda: self.handle_pick(point))

    def _deselect(self) -> None:
        import FreeCADGui

        try:
            FreeCADGui.Selection.removeSelection(self.obj)
        except Exception:
            pass

    # -- task dialog hooks ------------------------------------------------------------------
    def getStandardButtons(self) -> int:
        from PySide import QtGui

        return int(QtGui.QDialogButtonBox.Close)

    def accept(self) -> bool:
        self._close()
        return True

    def reject(self) -> bool:
        self._close()
        return True

    def _close(self) -> None:
        global _OPEN
        import FreeCADGui

        self.detach()
        if _OPEN is self:
            _OPEN = None
        FreeCADGui.Control.closeDialog()
