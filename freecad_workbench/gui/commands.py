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

            if task_tessellate.show(source=meshes[0]):
                panel = task_tessellate.current()
                if panel is not None:
                    panel.set_values(backend=preference_defaults()["backend"])
        except Exception as exc:  # never an exception dialog: one line in the Report view
            FreeCAD.Console.PrintError(f"Tessera: Tessellate failed: {type(exc).__name__}: "
                                       f"{' '.join(str(exc).split())}\n")


def _icon(name: str) -> str:
    """The command's own icon if the workbench has one, else the workbench icon."""
    import os

    path = paths.icon(name)
    return path if os.path.isfile(path) else paths.ICON_PATH


def preference_defaults() -> dict:
    """Defaults from *Edit > Preferences > Tessera* (engine defaults where unset); the headless
    API never reads them, the commands pass them on."""
    from freecad_workbench.gui.preferences import defaults

    return defaults()


def _report_failure(what: str, exc: Exception) -> None:
    """One line in the Report view, never an exception dialog."""
    from core.errors import TesseraError

    text = " ".join(str(exc).split())
    if not isinstance(exc, TesseraError):
        text = f"{type(exc).__name__}: {text}"
    FreeCAD.Console.PrintError(f"Tessera: {what} failed: {text}\n")


def _selected(test) -> List:
    return [obj for obj in FreeCADGui.Selection.getSelection() if test(obj)]


def _recompute_in_transaction(doc, title: str, make) -> None:
    """``make()`` (adds objects) and a recompute as one undoable step."""
    doc.openTransaction(title)
    try:
        obj = make()
        doc.recompute()
    except Exception:
        doc.abortTransaction()
        raise
    doc.commitTransaction()
    FreeCADGui.Selection.clearSelection()
    FreeCADGui.Selection.addSelection(obj)


def _editable(obj) -> bool:
    from freecad_workbench import api

    return api.is_tessellation(obj) and obj.Proxy.has_state(obj)


class EditCommand:
    """Edit the selected Tessellation's cells by picking in the 3D view (the Edit task panel)."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": _icon("Tessera_Edit"),
            "MenuText": "Edit cells",
            "ToolTip": "Insert, remove, move, merge, freeze, seed, paint and relax cells of the "
                       "selected Tessellation by clicking on it (undo/redo in the panel)",
        }

    def IsActive(self) -> bool:
        try:
            return (FreeCAD.ActiveDocument is not None
                    and not FreeCADGui.Control.activeDialog() and bool(_selected(_editable)))
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            found = _selected(_editable)
            if not found:
                FreeCAD.Console.PrintError("Tessera: select a computed Tessellation to edit\n")
                return
            from freecad_workbench.gui import task_edit

            task_edit.show(found[0])
        except Exception as exc:
            _report_failure("Edit", exc)


class _MakeOnSelection:
    """A command that makes a Tessera feature from the selected object: subclasses name the icon,
    menu text, tool tip, what the selection must be (``accepts``), the hint shown when nothing
    fits, and ``make(obj)``; the feature is recomputed in one undoable transaction."""

    icon = menu = tooltip = hint = ""
    title = ""   # the undo entry's name after "Tessera " (default: the menu text)

    def accepts(self, obj) -> bool:
        raise NotImplementedError

    def make(self, obj):
        raise NotImplementedError

    def GetResources(self) -> Dict[str, str]:
        return {"Pixmap": _icon(self.icon), "MenuText": self.menu, "ToolTip": self.tooltip}

    def IsActive(self) -> bool:
        try:
            return FreeCAD.ActiveDocument is not None and bool(_selected(self.accepts))
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            found = _selected(self.accepts)
            if not found:
                FreeCAD.Console.PrintError(f"Tessera: {self.hint}\n")
                return
            _recompute_in_transaction(found[0].Document, f"Tessera {self.title or self.menu}",
                                      lambda: self.make(found[0]))
        except Exception as exc:
            _report_failure(self.menu, exc)


class DecomposeCommand(_MakeOnSelection):
    """Decompose the selected Tessellation into a staircase skeleton and one shell per cell."""

    icon, menu, hint = "Tessera_Decompose", "Decompose", "select a Tessellation to decompose"
    tooltip = ("Turn the selected Tessellation into a staircase skeleton and one shell per cell (parameters: "
               "Border, Shell, Steps, ... in the property editor)")

    def accepts(self, obj) -> bool:
        from freecad_workbench import api

        return api.is_tessellation(obj)

    def make(self, tess):
        from freecad_workbench import api

        prefs = preference_defaults()
        return api.make_decomposition(tess, shell=prefs["shell"], clearance=prefs["clearance"])


class _OnDecomposition(_MakeOnSelection):
    """A command on the selected Decomposition."""

    def accepts(self, obj) -> bool:
        from freecad_workbench import api

        return api.is_decomposition(obj)


class FabricateCommand(_OnDecomposition):
    """Cut, connect, number and pack the parts of the selected Decomposition."""

    icon, menu, hint = "Tessera_Fabricate", "Fabricate", "select a Decomposition to fabricate"
    tooltip = ("Cut the selected Decomposition's skeleton, join connectors, number the parts and pack them into "
               "build volumes")

    def make(self, dec):
        from freecad_workbench import api

        prefs = preference_defaults()
        return api.make_fabrication(dec, build_volume=prefs["build_volume"], connector=prefs["connector"])


class AnalyseCommand(_OnDecomposition):
    """Solve the selected Decomposition (FEM, CalculiX) and add a standard FEM Analysis."""

    icon, menu, hint, title = "Tessera_Analyse", "Analyse (FEM)", "select a Decomposition to analyse", "Analyse"
    tooltip = ("Solve the selected Decomposition's parts (shells bonded to the skeleton) under 10 N on its top, "
               "held 1 mm above its base, and add a FEM Analysis (mesh, PA12, constraints, CalculiX solver, "
               "results) to inspect and re-run with the FEM workbench")

    def make(self, dec):
        from freecad_workbench import api

        return api.make_analysis(dec)


class PathsCommand(_MakeOnSelection):
    """Slice nonplanar print paths over the selected mesh or Decomposition."""

    icon, menu, hint = "Tessera_Paths", "Print paths", "select a mesh or a Decomposition to slice print paths on"
    tooltip = ("Slice nonplanar print paths (layers of wires) over the selected mesh or Decomposition; move the "
               "objects in its Targets group and recompute to steer the layers (Surface, LayerHeight, ... in the "
               "property editor)")

    def accepts(self, obj) -> bool:
        from freecad_workbench import api

        return api.is_decomposition(obj) or _plain_mesh(obj)

    def make(self, source):
        from freecad_workbench import api

        return api.make_paths(source)


def _plain_mesh(obj) -> bool:
    """A mesh object that is not a Tessellation."""
    from freecad_workbench import api

    return obj.isDerivedFrom("Mesh::Feature") and not api.is_tessellation(obj)


class PartitionCommand(_MakeOnSelection):
    """Split the selected closed mesh into parts that print without support."""

    icon, menu, hint, title = "Tessera_Partition", "Support-free partition", "select a closed mesh to partition", "Partition"
    tooltip = ("Split the selected closed mesh into parts that each print without support (Part solids with "
               "their print direction); move a plane in its CutPlanes group and recompute to cut again there")

    def accepts(self, obj) -> bool:
        return _plain_mesh(obj)

    def make(self, mesh):
        from freecad_workbench import api

        return api.make_partition(mesh, build_volume=preference_defaults()["build_volume"])


def is_partition_plane(obj) -> bool:
    """A cut plane of a Tessera Partition (a ``Part::Plane`` in its CutPlanes group)."""
    from freecad_workbench import api

    return obj is not None and obj.TypeId == "Part::Plane" and any(
        api.is_partition(g) for parent in obj.InList for g in [parent, *parent.InList])


class MovePartitionPlaneCommand:
    """Drag the selected partition cut plane with FreeCAD's transform dragger; recompute cuts again."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": _icon("Tessera_MoveCut"),
            "MenuText": "Move partition plane",
            "ToolTip": "Move or turn the selected cut plane of a Partition with the transform dragger; then "
                       "Recompute (Ctrl+R) cuts the model again along the planes as they are",
        }

    def IsActive(self) -> bool:
        try:
            return FreeCAD.ActiveDocument is not None and bool(_selected(is_partition_plane)) and \
                FreeCADGui.Control.activeDialog() is False
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            found = _selected(is_partition_plane)
            if not found:
                FreeCAD.Console.PrintError("Tessera: select a cut plane (under a Partition's CutPlanes) to move\n")
                return
            FreeCADGui.ActiveDocument.setEdit(found[0].Name, 1)   # 1: FreeCAD's transform dragger
            FreeCAD.Console.PrintMessage(f"Tessera: drag {found[0].Label}, close the dialog, then Recompute: the "
                                         "model is cut again along the planes as they are\n")
        except Exception as exc:
            _report_failure("Move partition plane", exc)


class MoveCutCommand:
    """Drag the selected cut plane along its arm (the Move cut plane task panel)."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": _icon("Tessera_MoveCut"),
            "MenuText": "Move cut plane",
            "ToolTip": "Slide the selected cut plane (under a Fabrication's CutPlanes or a Cuts object) along "
                       "its arm by dragging it in the 3D view, tilt it or switch it off; the parts follow",
        }

    def IsActive(self) -> bool:
        try:
            from freecad_workbench.gui.task_cut import is_cut_slab

            return FreeCAD.ActiveDocument is not None and bool(_selected(is_cut_slab)) and \
                FreeCADGui.Control.activeDialog() is False
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            from freecad_workbench.gui import task_cut

            found = _selected(task_cut.is_cut_slab)
            if not found:
                FreeCAD.Console.PrintError("Tessera: select a cut plane (under CutPlanes) to move\n")
                return
            task_cut.show(found[0])
        except Exception as exc:
            _report_failure("Move cut plane", exc)


class ExportPartsCommand:
    """Write the selected Fabrication's files (STL parts, 3MF builds, lists) into a folder."""

    def GetResources(self) -> Dict[str, str]:
        return {
            "Pixmap": _icon("Tessera_ExportParts"),
            "MenuText": "Export parts...",
            "ToolTip": "Write the selected Fabrication as tessera fabricate does: parts/*.stl, "
                       "builds/*.3mf, parts.csv, assembly.md, cuts.json, report.json",
        }

    def IsActive(self) -> bool:
        try:
            from freecad_workbench import api

            return FreeCAD.ActiveDocument is not None and bool(_selected(api.is_fabrication))
        except Exception:
            return False

    def Activated(self) -> None:
        try:
            from freecad_workbench import api

            found = _selected(api.is_fabrication)
            if not found:
                FreeCAD.Console.PrintError("Tessera: select a Fabrication to export\n")
                return
            from PySide import QtGui

            folder = QtGui.QFileDialog.getExistingDirectory(
                FreeCADGui.getMainWindow(), f"Export {found[0].Label} into folder")
            if not folder:
                return
            report = api.export_fabrication(found[0], folder)
            FreeCAD.Console.PrintMessage(
                f"Tessera: {found[0].Label}: {report['parts']} parts in "
                f"{len(report['builds'])} build(s) written to {folder}\n")
        except Exception as exc:
            _report_failure("Export parts", exc)


#: Command name -> command class. Names are public API (macros, toolbars): never rename one.
COMMANDS: Dict[str, type] = {
    "Tessera_Tessellate": TessellateCommand,
    "Tessera_Edit": EditCommand,
    "Tessera_Decompose": DecomposeCommand,
    "Tessera_Fabricate": FabricateCommand,
    "Tessera_ExportParts": ExportPartsCommand,
    "Tessera_MoveCut": MoveCutCommand,
    "Tessera_Analyse": AnalyseCommand,
    "Tessera_Paths": PathsCommand,
    "Tessera_Partition": PartitionCommand,
    "Tessera_MovePartitionPlane": MovePartitionPlaneCommand,
    "Tessera_About": AboutCommand,
}

#: Commands shown in the workbench toolbar and menu, in order (``"Separator"`` allowed).
TOOLBAR: List[str] = ["Tessera_Tessellate", "Tessera_Edit", "Tessera_Decompose",
                      "Tessera_Fabricate", "Tessera_MoveCut", "Tessera_ExportParts", "Separator",
                      "Tessera_Analyse", "Tessera_Paths", "Tessera_Partition", "Tessera_MovePartitionPlane",
                      "Separator", "Tessera_About"]
MENU: List[str] = ["Tessera_Tessellate", "Tessera_Edit", "Tessera_Decompose",
                   "Tessera_Fabricate", "Tessera_MoveCut", "Tessera_ExportParts", "Separator",
                   "Tessera_Analyse", "Tessera_Paths", "Tessera_Partition", "Tessera_MovePartitionPlane",
                   "Separator", "Tessera_About"]


def register() -> List[str]:
    """Add every command in :data:`COMMANDS` to FreeCADGui (idempotent); return their names."""
    known = set(FreeCADGui.listCommands())
    for name, cls in COMMANDS.items():
        if name not in known:
            FreeCADGui.addCommand(name, cls())
    return list(COMMANDS)
