"""Document observer of the GUI (GUI only): view providers for documents made headless.

A document built in ``freecadcmd`` or a script has no view provider proxies (they are attached
only when ``FreeCAD.GuiUp``). When such a document is opened in the GUI, this observer gives its
Tessellation objects their view provider, so they show their cell colours (and Decomposition
and Fabrication objects theirs: icon, delete with their parts); objects that already
have one (documents saved by the GUI) are left alone.

FreeCAD 0.20's Python document observers get no "restore finished" signal (1.x adds
``slotFinishRestoreDocument``), so the observer listens for ``slotCreatedDocument``, which comes
before the objects are read, and checks on a timer until ``doc.Restoring`` is false. Installed
once by ``InitGui.py`` at GUI start-up; imports only FreeCAD at module level.
"""

from __future__ import annotations

import FreeCAD

_INSTALLED = []
_POLL_MS = 100
_MAX_POLLS = 3000  # five minutes: a huge document may take that long to load


class TesseraDocumentObserver:
    def slotCreatedDocument(self, doc) -> None:
        _later(doc.Name, 0)

    def slotFinishRestoreDocument(self, doc) -> None:  # FreeCAD 1.x
        _later(doc.Name, 0)


def _later(name: str, polls: int) -> None:
    try:
        from PySide import QtCore

        QtCore.QTimer.singleShot(0 if polls == 0 else _POLL_MS, lambda: _attach(name, polls))
    except Exception:
        pass


def _attach(name: str, polls: int) -> None:
    doc = FreeCAD.listDocuments().get(name)
    if doc is None:  # closed meanwhile
        return
    if getattr(doc, "Restoring", False) or FreeCAD.isRestoring():
        if polls < _MAX_POLLS:
            _later(name, polls + 1)
        return
    try:
        from freecad_workbench.gui import view_stage, view_tessellation

        view_tessellation.attach_missing(doc)
        view_stage.attach_missing(doc)
    except Exception as exc:
        FreeCAD.Console.PrintWarning(f"Tessera: could not attach view providers in {name}: "
                                     f"{exc}\n")


def install() -> None:
    """Add the observer (idempotent)."""
    if not _INSTALLED:
        observer = TesseraDocumentObserver()
        FreeCAD.addDocumentObserver(observer)
        _INSTALLED.append(observer)
