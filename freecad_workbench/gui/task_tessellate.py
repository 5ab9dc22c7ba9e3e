"""Task panel of Tessera_Tessellate: parameters of a new or an existing Tessellation (GUI only).

The panel builds its widgets in code (five fields need no ``.ui`` file). OK runs the headless API
in one undoable transaction and recomputes; errors become one line in the Report view and the
panel stays open so the values can be corrected. :func:`current` returns the open panel (macros
and tests fill it in and call ``accept()``).
"""

from __future__ import annotations

import traceback
from typing import Optional

import FreeCAD
import FreeCADGui

from freecad_workbench.features.tessellation import BACKENDS, PLACEMENTS

_OPEN: Optional["TessellateTaskPanel"] = None


def current() -> Optional["TessellateTaskPanel"]:
    """The Tessellate panel now shown, or ``None``."""
    return _OPEN


def show(source=None, obj=None) -> bool:
    """Open the panel to tessellate ``source`` or to edit the Tessellation ``obj``.

    Returns False (with one line in the Report view) when another task dialog is open.
    """
    global _OPEN
    panel = TessellateTaskPanel(source=source, obj=obj)
    try:
        FreeCADGui.Control.showDialog(panel)
    except Exception as exc:  # "Active task dialog found"
        FreeCAD.Console.PrintError(f"Tessera: cannot open the Tessellate panel: {exc}; close "
                                   "the open task dialog first\n")
        return False
    _OPEN = panel
    return True


class TessellateTaskPanel:
    """Cells, seed placement, random seed, Lloyd iterations, backend."""

    def __init__(self, source=None, obj=None) -> None:
        from PySide import QtGui

        self.source, self.obj = source, obj
        self.form = QtGui.QWidget()
        self.form.setWindowTitle("Tessellate" if obj is None else f"Tessellation {obj.Label}")
        layout = QtGui.QFormLayout(self.form)
        target = obj.Label if obj is not None else getattr(source, "Label", "?")
        layout.addRow(QtGui.QLabel(("Edit " if obj is not None else "Grow cells on ") + target))

        self.cells = QtGui.QSpinBox()
        self.cells.setRange(1, 1_000_000)
        self.cells.setToolTip("Number of cells")
        self.placement = QtGui.QComboBox()
        self.placement.addItems(list(PLACEMENTS))
        self.placement.setToolTip("random, voxel (even), lloyd (voxel, then Lloyd iterations)")
        self.seed = QtGui.QSpinBox()
        self.seed.setRange(0, 2**31 - 1)
        self.seed.setToolTip("Random seed of the random placement")
        self.lloyd = QtGui.QSpinBox()
        self.lloyd.setRange(0, 1000)
        self.lloyd.setToolTip("Lloyd iterations of the lloyd placement")
        self.backend = QtGui.QComboBox()
        self.backend.addItems(list(BACKENDS))
        self.backend.setToolTip("auto: OpenCL when a device works, else numpy")
        for text, widget in (("Cells", self.cells), ("Seed placement", self.placement),
                             ("Random seed", self.seed), ("Lloyd iterations", self.lloyd),
                             ("Backend", self.backend)):
            layout.addRow(text, widget)
        if obj is not None:
            self.set_values(cells=obj.Cells, placement=obj.SeedPlacement, seed=obj.Seed,
                            lloyd_iters=obj.LloydIterations, backend=obj.Backend)
        else:
            self.set_values(cells=50, placement="random", seed=0, lloyd_iters=5, backend="auto")

    # -- values -----------------------------------------------------------------------------
    def set_values(self, cells=None, placement=None, seed=None, lloyd_iters=None,
                   backend=None) -> None:
        if cells is not None:
            self.cells.setValue(int(cells))
        if placement is not None:
            self.placement.setCurrentIndex(list(PLACEMENTS).index(placement))
        if seed is not None:
            self.seed.setValue(int(seed))
        if lloyd_iters is not None:
            self.lloyd.setValue(int(lloyd_iters))
        if backend is not None:
            self.backend.setCurrentIndex(list(BACKENDS).index(backend))

    def values(self) -> dict:
        return {"cells": self.cells.value(), "placement": self.placement.currentText(),
                "seed": self.seed.value(), "lloyd_iters": self.lloyd.value(),
                "backend": self.backend.currentText()}

    # -- task dialog hooks ------------------------------------------------------------------
    def getStandardButtons(self) -> int:
        from PySide import QtGui

        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)

    def accept(self) -> bool:
        from core.errors import TesseraError

        from freecad_workbench import api

        doc = FreeCAD.ActiveDocument
        if doc is None:
            FreeCAD.Console.PrintError("Tessera: no active document\n")
            return False
        values = self.values()
        doc.openTransaction("Tessellate")
        try:
            if self.obj is None:
                self.obj = api.make_tessellation(doc, self.source, **values)
            else:
                self.obj.Cells = values["cells"]
                self.obj.SeedPlacement = values["placement"]
                self.obj.Seed = values["seed"]
                self.obj.LloydIterations = values["lloyd_iters"]
                self.obj.Backend = values["backend"]
            doc.recompute()
        except TesseraError as exc:
            doc.abortTransaction()
            FreeCAD.Console.PrintError(f"Tessera: {' '.join(str(exc).split())}\n")
            return False
        except Exception as exc:  # a bug: one line in the Report view, details in the log
            doc.abortTransaction()
            FreeCAD.Console.PrintError(f"Tessera: internal error: {type(exc).__name__}: "
                                       f"{' '.join(str(exc).split())}\n")
            FreeCAD.Console.PrintLog(traceback.format_exc())
            return False
        doc.commitTransaction()
        source = getattr(self.obj, "Source", None)
        if source is not None and not self.obj.Status.startswith("error"):
            try:
                source.ViewObject.Visibility = False
            except Exception:
                pass
        self._close()
        return True

    def reject(self) -> bool:
        self._close()
        return True

    def _close(self) -> None:
        global _OPEN
        if _OPEN is self:
            _OPEN = None
        FreeCADGui.Control.closeDialog()
