"""Which view provider a new Tessera object gets when the GUI is up: a registry the GUI fills.

The features and ``freecad_workbench.api`` import no GUI module (they run in ``freecadcmd`` and
in plain Python). ``InitGui.py`` registers the view providers of ``freecad_workbench.gui`` here at
GUI start-up (``freecad_workbench.gui.views.register``), and ``attach`` gives a new object its own.
Headless, objects keep FreeCAD's default view object; the GUI's document observer attaches
Tessera's when such a document is opened.
"""

from __future__ import annotations

from typing import Callable

import FreeCAD

_FACTORIES: dict[str, Callable[[object], object]] = {}


def register(kind: str, factory: Callable[[object], object]) -> None:
    """The view provider for objects of ``kind`` ('tessellation' or 'stage'): ``factory(vobj)``."""
    _FACTORIES[kind] = factory


def attach(obj, kind: str) -> bool:
    """Give ``obj`` the registered view provider of ``kind`` when the GUI is up; True if it did."""
    vobj = getattr(obj, "ViewObject", None) if FreeCAD.GuiUp else None
    factory = _FACTORIES.get(kind)
    if vobj is None or factory is None:
        return False
    factory(vobj)
    return True
