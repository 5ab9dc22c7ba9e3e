"""Where the workbench's files live.

FreeCAD runs ``Init.py`` and ``InitGui.py`` through ``exec`` without ``__file__``, so those files
cannot locate their own folder. Regular modules such as this one can: every path the workbench
needs (icons, ``package.xml``, later ``.ui`` files) is computed here from this module's location.

Paths are kept as given by the import system, not resolved through symlinks, so a checkout
linked into FreeCAD's ``Mod`` folder reports paths below the link.

This module imports only the standard library and is safe to import anywhere (plain Python,
``freecadcmd``, the FreeCAD GUI).
"""

from __future__ import annotations

import os

#: ``freecad_workbench/`` itself.
PACKAGE_DIR: str = os.path.dirname(os.path.abspath(__file__))

#: The addon root: the repository root, which holds ``package.xml``, ``Init.py``, ``InitGui.py``.
ADDON_DIR: str = os.path.dirname(PACKAGE_DIR)

#: The addon's metadata file, read by FreeCAD and the Addon Manager.
PACKAGE_XML: str = os.path.join(ADDON_DIR, "package.xml")

RESOURCES_DIR: str = os.path.join(PACKAGE_DIR, "resources")
ICONS_DIR: str = os.path.join(RESOURCES_DIR, "icons")
UI_DIR: str = os.path.join(RESOURCES_DIR, "ui")

#: The workbench icon (also named in ``package.xml``).
ICON_PATH: str = os.path.join(ICONS_DIR, "Tessera.svg")


def icon(name: str) -> str:
    """Absolute path of the icon file ``name`` in the icons folder.

    ``name`` may omit the extension, in which case ``.svg`` is assumed. The file is not required
    to exist: FreeCAD shows a placeholder for a missing pixmap, and a test can check
    ``os.path.isfile`` on the result.
    """
    if not os.path.splitext(name)[1]:
        name += ".svg"
    return os.path.join(ICONS_DIR, name)


def ui_file(name: str) -> str:
    """Absolute path of the Qt Designer file ``name`` (``.ui`` assumed) for task panels."""
    if not os.path.splitext(name)[1]:
        name += ".ui"
    return os.path.join(UI_DIR, name)
