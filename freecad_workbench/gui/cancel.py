"""Esc cancels Tessera's long runs in the GUI (see ``features.feedback``).

FreeCAD 0.20 nests a progress indicator started inside a feature's ``execute`` in the
recompute's own sequencer, where it processes no events: Esc never reaches it. An
:class:`EscapeCancel` lets Qt process events itself while the engine runs (at most every
0.15 s: the window repaints and the status bar shows the progress), with an application event
filter, installed after FreeCAD's so that it sees the key first, that catches Esc; then it asks
"Cancel ...?" and a Yes raises ``core.errors.TesseraError``. :func:`install` (run by
``InitGui.py``) hands it to the features, which import no GUI module.
"""

from __future__ import annotations

import time

import FreeCAD


class EscapeCancel:
    """Esc cancels: call :meth:`check` often (it returns at once between polls); raises
    TesseraError("cancelled by the user ...") when the user pressed Esc and confirmed. Does
    nothing without the GUI. Use as a context manager around the run."""

    POLL_S = 0.15

    def __init__(self, label: str) -> None:
        self.label = label
        self.pressed = False
        self.filter = None
        self.last = 0.0

    def __enter__(self) -> "EscapeCancel":
        if not FreeCAD.GuiUp:
            return self
        try:
            from PySide import QtCore, QtGui

            watch = self

            class EscapeFilter(QtCore.QObject):
                def eventFilter(self, obj, event):  # noqa: N802 - Qt's name
                    if event.type() == QtCore.QEvent.KeyPress and event.key() == QtCore.Qt.Key_Escape:
                        watch.pressed = True
                        return True
                    return False

            self.filter = EscapeFilter()
            QtGui.QApplication.instance().installEventFilter(self.filter)
        except Exception:
            self.filter = None
        return self

    def check(self, message: str) -> None:
        """Let the GUI breathe; raise TesseraError when the user cancelled."""
        if self.filter is None:
            return
        now = time.perf_counter()
        if now - self.last < self.POLL_S:
            return
        self.last = now
        from PySide import QtGui

        try:
            import FreeCADGui

            FreeCADGui.getMainWindow().statusBar().showMessage(f"{self.label}: {message} (Esc cancels)")
        except Exception:
            pass
        QtGui.QApplication.processEvents()
        if not self.pressed:
            return
        self.pressed = False
        answer = QtGui.QMessageBox.question(None, "Tessera", f"Cancel {self.label.replace('Tessera: ', '')}?",
                                            QtGui.QMessageBox.Yes | QtGui.QMessageBox.No, QtGui.QMessageBox.No)
        if answer == QtGui.QMessageBox.Yes:
            from core.errors import TesseraError

            raise TesseraError(f"cancelled by the user while {message}")

    def __exit__(self, *exc) -> None:
        if self.filter is not None:
            try:
                from PySide import QtGui

                QtGui.QApplication.instance().removeEventFilter(self.filter)
                import FreeCADGui

                FreeCADGui.getMainWindow().statusBar().clearMessage()
            except Exception:
                pass
            self.filter = None


def install() -> None:
    """Make every Tessera long run in this GUI cancellable with Esc."""
    from freecad_workbench.features.feedback import set_cancel_factory

    set_cancel_factory(EscapeCancel)
