# Tessera workbench: GUI start-up, run by FreeCAD once the GUI is up.
#
# FreeCAD runs this file through exec() inside a function, without __file__. Names defined
# here at top level are NOT visible from inside the methods below (they are locals of
# FreeCAD's loader, not globals), so every method imports what it uses. The addon folder is
# on sys.path, which is how `freecad_workbench` is found (and its paths module knows where
# the icons are). Keep start-up cheap: commands are imported in Initialize(), i.e. when the
# user first activates the workbench.

import FreeCADGui


class TesseraWorkbench(FreeCADGui.Workbench):
    """Tessera: Voronoi-like cellular structures on surface meshes."""

    MenuText = "Tessera"
    ToolTip = "Tessera: grow Voronoi-like cellular structures on surface meshes"

    def __init__(self):
        # The icon path is only known through an importable module (no __file__ here).
        # package.xml's workbench <icon> replaces this one when FreeCAD loads the addon
        # from a Mod folder; this keeps the icon when it is registered any other way.
        from freecad_workbench import paths
        from freecad_workbench.gui import observer

        self.__class__.Icon = paths.ICON_PATH
        # Documents made headless get their view providers when opened (cheap: FreeCAD only).
        try:
            observer.install()
        except Exception as exc:  # never block the workbench from loading
            import FreeCAD

            FreeCAD.Console.PrintWarning(f"Tessera: document observer not installed: {exc}\n")
        # Esc cancels long runs (features import no GUI, so the GUI hands them the watch).
        try:
            from freecad_workbench.gui import cancel

            cancel.install()
        except Exception as exc:
            import FreeCAD

            FreeCAD.Console.PrintWarning(f"Tessera: Esc will not cancel long runs: {exc}\n")
        # View providers for objects the api makes (it imports no GUI module itself).
        try:
            from freecad_workbench.gui import views

            views.register()
        except Exception as exc:
            import FreeCAD

            FreeCAD.Console.PrintWarning(f"Tessera: objects will show without their view providers: {exc}\n")
        # Edit > Preferences > Tessera, available before the workbench is first activated.
        try:
            from freecad_workbench.gui import preferences

            preferences.register()
        except Exception as exc:
            import FreeCAD

            FreeCAD.Console.PrintWarning(f"Tessera: preferences page not added: {exc}\n")

    def Initialize(self):
        """Register commands, toolbars and menus (runs on first activation)."""
        from freecad_workbench.gui import commands

        commands.register()
        self.appendToolbar("Tessera", commands.TOOLBAR)
        self.appendMenu("Tessera", commands.MENU)

    def Activated(self):
        pass

    def Deactivated(self):
        pass

    def ContextMenu(self, recipient):
        pass

    def GetClassName(self):
        return "Gui::PythonWorkbench"


FreeCADGui.addWorkbench(TesseraWorkbench())
