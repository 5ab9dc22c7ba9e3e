"""View provider of the Tessellation feature (GUI only).

A Tessellation is a ``Mesh::FeaturePython``; its view object is FreeCAD's mesh view provider
(``MeshGui::ViewProviderPython``), which can colour a mesh from the first
``App::PropertyColorList`` of its document object when the view property ``Coloring`` is on: one
colour per point (``PER_VERTEX_INDEXED``) or, as here, per facet (``PER_FACE``). The feature
writes ``FaceColors`` (a colour per facet, by its cell); this proxy switches ``Coloring`` on and
re-applies it whenever ``FaceColors`` changes, because FreeCAD itself re-reads the colours only
when ``Coloring`` changes.

No state on the proxy: ``dumps``/``loads`` and ``__getstate__``/``__setstate__`` give ``None``.
Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import FreeCAD
import FreeCADGui

from freecad_workbench import paths
from freecad_workbench.features.base import Stateless


class ViewProviderTessellation(Stateless):
    """Per-cell colours, the source mesh as child in the tree, double-click to edit."""

    def __init__(self, vobj) -> None:
        vobj.Proxy = self

    # -- FreeCAD hooks ----------------------------------------------------------------------
    def attach(self, vobj) -> None:
        self.ViewObject = vobj  # a reference, not state (not saved)
        self.Object = vobj.Object
        self.apply_colors(vobj)

    def updateData(self, obj, prop: str) -> None:
        if prop in ("FaceColors", "Mesh"):
            vobj = getattr(obj, "ViewObject", None)
            if vobj is not None:
                self.apply_colors(vobj)

    def onChanged(self, vobj, prop: str) -> None:
        pass

    def finishRestoring(self, *args) -> None:
        """After a GUI document is read: FreeCAD restores ``Coloring`` before ``ShapeColor``,
        whose change repaints the mesh in one colour, so the colours are applied again."""
        vobj = getattr(self, "ViewObject", None)
        if vobj is not None:
            self.apply_colors(vobj)

    def getIcon(self) -> str:
        return paths.icon("Tessera_Tessellate")

    def claimChildren(self) -> list:
        obj = getattr(self, "Object", None)
        src = getattr(obj, "Source", None) if obj is not None else None
        return [src] if src is not None else []

    def doubleClicked(self, vobj) -> bool:
        from freecad_workbench.gui import task_tessellate

        return task_tessellate.show(obj=vobj.Object)

    def setupContextMenu(self, vobj, menu) -> None:
        from PySide import QtGui

        action = QtGui.QAction("Edit tessellation parameters", menu)
        action.triggered.connect(lambda: self.doubleClicked(vobj))
        menu.addAction(action)

    # -- colours ----------------------------------------------------------------------------
    @staticmethod
    def apply_colors(vobj) -> bool:
        """Show ``FaceColors`` when it has one colour per facet; return whether it does."""
        obj = vobj.Object
        if "Coloring" not in vobj.PropertiesList or "FaceColors" not in obj.PropertiesList:
            return False
        try:
            matches = len(obj.FaceColors) == obj.Mesh.CountFacets > 0
        except Exception:
            return False
        if matches:
            vobj.Coloring = False  # FreeCAD re-reads the colour list only on a change
            vobj.Coloring = True
        return matches



def attach_missing(doc=None) -> int:
    """Give Tessellation objects without a view provider proxy this one (documents written
    headless); returns how many were attached."""
    from freecad_workbench import api

    doc = doc or FreeCAD.ActiveDocument
    count = 0
    for obj in api.find_tessellations(doc):
        vobj = getattr(obj, "ViewObject", None)
        if vobj is not None and not isinstance(getattr(vobj, "Proxy", None),
                                               ViewProviderTessellation):
            ViewProviderTessellation(vobj)
            count += 1
    if count:
        FreeCADGui.updateGui()
    return count
