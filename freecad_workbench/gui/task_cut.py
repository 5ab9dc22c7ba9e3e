"""Move a cut plane by dragging it in the 3D view (GUI only): the *Move cut plane* task panel.

Select a cut slab (a child of a Fabrication's *CutPlanes* group, or of a Cuts object) and run
*Tessera > Move cut plane*. An arrow dragger (Coin's ``SoTranslate1Dragger``) sits on the cut,
along the arm: dragging it slides the slab along the arm (a preview: only the slab's
``Placement`` moves) and updates *Offset*; *Tilt* turns the cut about the surface normal and
*Cut here* switches it off. OK stores the adjustment in the owner's ``CutAdjustments``
(``api.adjust_cut``, one undoable step) and recomputes: the parts, connectors and builds follow.
Cancel puts the slab back.

A macro can drive the open panel like a drag: ``task_cut.current().drag_to(2.5)`` (mm along the
arm, from where the cut is now), then ``accept()``.
"""

from __future__ import annotations

from typing import Optional, Tuple

import FreeCAD
import FreeCADGui

_OPEN: Optional["MoveCutPanel"] = None


def current() -> Optional["MoveCutPanel"]:
    """The Move cut plane panel now shown, or ``None``."""
    return _OPEN


def is_cut_slab(obj) -> bool:
    """A cut slab made by Tessera (it carries its cut's frame)."""
    return obj is not None and {"CutFrame", "CutIndex", "Cells"} <= set(obj.PropertiesList)


def cut_owner(slab):
    """The Fabrication or Cuts object whose ``CutAdjustments`` hold ``slab``'s cut, or ``None``."""
    seen, todo = set(), [slab]
    while todo:
        obj = todo.pop()
        for parent in obj.InList:
            if parent.Name in seen:
                continue
            seen.add(parent.Name)
            if "CutAdjustments" in parent.PropertiesList:
                return parent
            todo.append(parent)
    return None


def current_adjustment(owner, cells: Tuple[int, int]) -> dict:
    """The adjustment stored for the arm between ``cells`` ({offset, tilt, enabled}; zeros if none)."""
    from freecad_workbench.features.fabrication import parse_adjustment

    key = sorted(int(c) for c in cells)
    for line in owner.CutAdjustments:
        if line.strip():
            entry = parse_adjustment(line)
            if entry["cells"] == key:
                return entry
    return {"cells": key, "offset": 0.0, "tilt": 0.0, "enabled": True}


class MoveCutPanel:
    """Drag one cut along its arm; offset, tilt, on/off; OK applies."""

    def __init__(self, slab) -> None:
        import numpy as np
        from PySide import QtGui

        owner = cut_owner(slab)
        if owner is None:
            raise ValueError(f"{slab.Label} belongs to no Tessera fabrication or cuts object")
        self.slab, self.owner = slab, owner
        self.cells = tuple(int(c) for c in str(slab.Cells).split("-"))
        frame = np.asarray(slab.CutFrame, dtype=np.float64).reshape(4, 4)
        self.origin, self.axis = frame[:3, 3], frame[:3, 2]  # the cut's centre, the arm's direction
        self.start = current_adjustment(owner, self.cells)
        self.original_placement = FreeCAD.Placement(slab.Placement)
        self.moved = 0.0
        self._node = self._dragger = self._view = None

        self.form = QtGui.QWidget()
        self.form.setWindowTitle("Move cut plane")
        layout = QtGui.QVBoxLayout(self.form)
        layout.addWidget(QtGui.QLabel(f"Cut {slab.CutIndex} between cells {self.cells[0]} and {self.cells[1]} "
                                      f"of {owner.Label}: drag the arrow along the arm"))
        form = QtGui.QFormLayout()
        self.offset = QtGui.QDoubleSpinBox()
        self.offset.setRange(-500.0, 500.0)
        self.offset.setDecimals(2)
        self.offset.setSuffix(" mm")
        self.offset.setValue(float(self.start["offset"]))
        self.offset.setToolTip("How far the cut moves along its arm from where Tessera put it")
        form.addRow("Offset", self.offset)
        self.tilt = QtGui.QDoubleSpinBox()
        self.tilt.setRange(-80.0, 80.0)
        self.tilt.setDecimals(1)
        self.tilt.setSuffix(" deg")
        self.tilt.setValue(float(self.start["tilt"]))
        self.tilt.setToolTip("Turn of the cut about the surface normal")
        form.addRow("Tilt", self.tilt)
        self.enabled = QtGui.QCheckBox("Cut here")
        self.enabled.setChecked(bool(self.start["enabled"]))
        form.addRow(self.enabled)
        layout.addLayout(form)
        self.status = QtGui.QLabel(str(getattr(slab, "Outcome", "")))
        self.status.setWordWrap(True)
        layout.addWidget(self.status)
        self.offset.valueChanged.connect(self._offset_typed)

    # -- the dragger ------------------------------------------------------------------------
    def attach(self) -> None:
        """Put the arrow dragger on the cut in the active 3D view (no view: typing still works)."""
        try:
            from pivy import coin

            view = FreeCADGui.ActiveDocument.ActiveView
            node = coin.SoSeparator()
            place = coin.SoTransform()
            place.translation.setValue(*[float(x) for x in self.origin])
            place.rotation.setValue(coin.SbRotation(coin.SbVec3f(1, 0, 0), coin.SbVec3f(*[float(x) for x in self.axis])))
            scale = coin.SoScale()
            self.scale = max(2.0, 0.6 * float(self.slab.Shape.BoundBox.DiagonalLength) / 2)
            scale.scaleFactor.setValue(self.scale, self.scale, self.scale)
            dragger = coin.SoTranslate1Dragger()
            dragger.addValueChangedCallback(self._dragged)
            for child in (place, scale, dragger):
                node.addChild(child)
            view.getSceneGraph().addChild(node)
            self._node, self._dragger, self._view = node, dragger, view
        except Exception as exc:
            FreeCAD.Console.PrintWarning(f"Tessera: no dragger in the 3D view ({exc}); type the offset\n")

    def detach(self) -> None:
        if self._view is not None and self._node is not None:
            try:
                self._view.getSceneGraph().removeChild(self._node)
            except Exception:
                pass
        self._node = self._dragger = self._view = None

    def _dragged(self, _data, dragger) -> None:
        """Coin callback while dragging: the dragger's x (its local units) along the arm."""
        self.drag_to(float(dragger.translation.getValue()[0]) * self.scale, from_dragger=True)

    def drag_to(self, distance: float, from_dragger: bool = False) -> None:
        """Show the cut ``distance`` mm along its arm from where it is now (a preview)."""
        self.moved = float(distance)
        if not from_dragger and self._dragger is not None:
            self._dragger.translation.setValue(self.moved / self.scale, 0.0, 0.0)
            return  # the dragger's callback comes back here with from_dragger=True
        shift = FreeCAD.Vector(*[float(x) * self.moved for x in self.axis])
        self.slab.Placement = FreeCAD.Placement(shift, FreeCAD.Rotation()).multiply(self.original_placement)
        self.offset.blockSignals(True)
        self.offset.setValue(float(self.start["offset"]) + self.moved)
        self.offset.blockSignals(False)
        self.slab.purgeTouched()  # a preview, not an edit

    def _offset_typed(self, value: float) -> None:
        self.drag_to(float(value) - float(self.start["offset"]))

    # -- task dialog hooks ------------------------------------------------------------------
    def getStandardButtons(self) -> int:
        from PySide import QtGui

        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def accept(self) -> bool:
        from freecad_workbench import api

        doc = self.owner.Document
        offset, tilt, on = float(self.offset.value()), float(self.tilt.value()), bool(self.enabled.isChecked())
        self._close()
        doc.openTransaction("Tessera Move cut plane")
        try:
            api.adjust_cut(self.owner, self.cells, offset=offset, tilt=tilt, enabled=on)
        except Exception as exc:
            doc.abortTransaction()
            FreeCAD.Console.PrintError(f"Tessera: {self.owner.Label}: cannot move the cut: "
                                       f"{' '.join(str(exc).split())}\n")
            return True
        doc.commitTransaction()
        FreeCAD.Console.PrintMessage(f"Tessera: {self.owner.Label}: cut {self.cells[0]}-{self.cells[1]} at "
                                     f"{offset:g} mm, tilt {tilt:g} deg, {'on' if on else 'off'}: {self.owner.Status}\n")
        return True

    def reject(self) -> bool:
        try:
            self.slab.Placement = self.original_placement
            self.slab.purgeTouched()
        except Exception:  # the slab was removed meanwhile
            pass
        self._close()
        return True

    def _close(self) -> None:
        global _OPEN
        self.detach()
        if _OPEN is self:
            _OPEN = None
        FreeCADGui.Control.closeDialog()


def show(slab) -> bool:
    """Open the panel on a cut slab; False (one line in the Report view) when it cannot."""
    global _OPEN
    try:
        panel = MoveCutPanel(slab)
    except Exception as exc:
        FreeCAD.Console.PrintError(f"Tessera: cannot move {getattr(slab, 'Label', slab)}: {exc}\n")
        return False
    try:
        FreeCADGui.Control.showDialog(panel)
    except Exception as exc:  # "Active task dialog found"
        FreeCAD.Console.PrintError(f"Tessera: cannot open the Move cut plane panel: {exc}; close the open task "
                                   "dialog first\n")
        return False
    panel.attach()
    _OPEN = panel
    return True
