"""GUI-only part of the Tessera workbench: commands, view providers, task panels.

Import this package only from ``InitGui.py`` or behind ``if FreeCAD.GuiUp:``. Headless
``FreeCADGui`` (``freecadcmd``, a plain ``import FreeCAD``) has no ``addCommand``, so nothing
outside this package may import it at module level.
"""
