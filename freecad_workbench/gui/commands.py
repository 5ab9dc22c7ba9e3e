"""GUI commands of the Tessera workbench (GUI-only module).

Each command is a small class with ``GetResources``/``Activated``/``IsActive``; the actual work
belongs in headless functions (``freecad_workbench.api``, ``core``) so that macros and
``freecadcmd`` can do everything a button does. :func:`register` adds them to FreeCADGui once;
``InitGui.py`` calls it from the workbench's ``Initialize`` and places :data:`TOOLBAR` and
:data:`MENU` in the workbench.
"""

from __future__ import annotations

from typing import Dict, List

import FreeCAD
import FreeCADGui

from freecad_workbench import about_text, paths


class AboutCommand:
    """Show Tessera's version and which compute backends are available here."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": paths.ICON_PATH,
            "MenuText": "About Tessera",
            "ToolTip": "Show Tessera's version and which compute backends (numpy, OpenCL) "
                       "are available",
        }

    def IsActive(self) -> bool:
        return True

    def Activated(self) -> None:
        text = about_text()
        FreeCAD.Console.PrintMessage(text + "\n")
        from PySide import QtGui  # FreeCAD's Qt shim; QtGui also carries the widgets

        QtGui.QMessageBox.information(FreeCADGui.getMainWindow(), "About Tessera", text)


def selected_meshes() -> List:
    """Selected mesh objects (``Mesh::Feature`` and derived), Tessera's own results excluded."""
    from freecad_workbench import api

    found = []
    for obj in FreeCADGui.Selection.getSelection():
        if obj.isDerivedFrom("Mesh::Feature") and not api.is_tessellation(obj):
            found.append(obj)
    return found


class TessellateCommand:
    """Grow cells on the selected mesh: opens the Tessellate task panel."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": paths.icon("Tessera_Tessellate"),
            "MenuText": "Tessellate mesh",
            "ToolTip": "Grow Voronoi-like cells on the selected mesh object (select a mesh "
                       "first; Mesh Design can mesh a Part shape)",
        }

    def IsActive(self) -> bool:
        try:
            return FreeCAD.ActiveDocument is not None and bool(selected_meshes())
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            meshes = selected_meshes()
            if not meshes:
                FreeCAD.Console.PrintError("Tessera: select a mesh object to tessellate\n")
                return
            if len(meshes) > 1:
                FreeCAD.Console.PrintWarning(f"Tessera: {len(meshes)} meshes selected; "
                                             f"tessellating {meshes[0].Label}\n")
            from freecad_workbench.gui import task_tessellate

            task_tessellate.show(source=meshes[0])
        except Exception as exc:  # never an exception dialog: one line in the Report view
            FreeCAD.Console.PrintError(f"Tessera: Tessellate failed: {type(exc).__name__}: "
                                       f"{' '.join(str(exc).split())}\n")


#: Command name -> command class. Names are public API (macros, toolbars): never rename one.
COMMANDS: Dict[str, type] = {
    "Tessera_Tessellate": TessellateCommand,
    "Tessera_About": AboutCommand,
}

#: Commands shown in the workbench toolbar and menu, in order (``"Separator"`` allowed).
TOOLBAR: List[str] = ["Tessera_Tessellate", "Separator", "Tessera_About"]
MENU: List[str] = ["Tessera_Tessellate", "Separator", "Tessera_About"]


def register() -> List[str]:
    """Add every command in :data:`COMMANDS` to FreeCADGui (idempotent); return their names."""
    known = set(FreeCADGui.listCommands())
    for name, cls in COMMANDS.items():
        if name not in known:
            FreeCADGui.addCommand(name, cls())
    return list(COMMANDS)
