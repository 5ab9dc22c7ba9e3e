"""View provider of the Decomposition, Fabrication and fabrication-stage features (GUI only).

Both are ``App::DocumentObjectGroupPython`` whose children Tessera generates (parts, cut planes,
connectors, builds). This proxy gives them their icon and deletes what they generated with them
(the generated children are results: recomputing makes them again); objects the user put into
their groups are kept. A Fabrication's context menu offers *Move a cut plane*.

No state on the proxy. Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import FreeCAD
import FreeCADGui

from freecad_workbench import paths
from freecad_workbench.features.base import Stateless


class ViewProviderStage(Stateless):
    """Icon, delete with the generated children, context menu."""

    def __init__(self, vobj) -> None:
        vobj.Proxy = self

    def attach(self, vobj) -> None:
        self.ViewObject = vobj  # references, not state
        self.Object = vobj.Object

    def getIcon(self) -> str:
        from freecad_workbench import api

        obj = getattr(self, "Object", None)
        if obj is not None and api.is_decomposition(obj):
            return paths.icon("Tessera_Decompose")
        if obj is not None and api.is_paths(obj):
            return paths.icon("Tessera_Paths")
        if obj is not None and api.is_partition(obj):
            return paths.icon("Tessera_Partition")
        if obj is not None and "CutAdjustments" in obj.PropertiesList and not api.is_fabrication(obj):
            return paths.icon("Tessera_MoveCut")
        return paths.icon("Tessera_Fabricate")

    def onDelete(self, vobj, subelements) -> bool:
        """Delete the generated children first; FreeCAD then deletes the object itself."""
        from freecad_workbench.features.decomposition import remove_generated

        try:
            remove_generated(vobj.Object)
        except Exception as exc:  # never block the user's delete
            FreeCAD.Console.PrintWarning(f"Tessera: {vobj.Object.Label}: could not delete its "
                                         f"parts ({exc})\n")
        return True

    def setupContextMenu(self, vobj, menu) -> None:
        if "CutAdjustments" not in vobj.Object.PropertiesList:  # a Fabrication or Cuts
            return
        from PySide import QtGui

        action = QtGui.QAction("Move a cut plane (select one under CutPlanes)", menu)
        action.triggered.connect(lambda: FreeCADGui.runCommand("Tessera_MoveCut"))
        menu.addAction(action)


def attach_missing(doc=None) -> int:
    """Give Decomposition, Fabrication, stage, Paths and Partition objects without this proxy one
    (documents written headless or by an older Tessera); returns how many were attached."""
    from freecad_workbench import api

    doc = doc or FreeCAD.ActiveDocument
    count = 0
    from freecad_workbench.features.stages import is_stage

    stages = [o for o in (doc.Objects if doc else []) if is_stage(o) or api.is_paths(o) or api.is_partition(o)]
    for obj in api.find_decompositions(doc) + api.find_fabrications(doc) + stages:
        vobj = getattr(obj, "ViewObject", None)
        if vobj is not None and not isinstance(getattr(vobj, "Proxy", None), ViewProviderStage):
            ViewProviderStage(vobj)
            count += 1
    return count
