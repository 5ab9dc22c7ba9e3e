"""Tessera's FreeCAD workbench.

The repository root is the addon folder: FreeCAD finds ``package.xml``, ``Init.py`` and
``InitGui.py`` there and puts the root on ``sys.path``, which makes this package (and ``core``)
importable inside FreeCAD.

Layout, following FreeCAD's Draft module (grow it along these lines):

- ``freecad_workbench.paths``: file locations (icons, ``package.xml``); no FreeCAD needed.
- ``freecad_workbench.freecad_import``: import FreeCAD from a plain interpreter (tests, scripts).
- ``freecad_workbench.install_addon``: link the checkout into the user's ``Mod`` folder.
- ``freecad_workbench.api``: headless ``make_*()`` functions that create document objects
  (``make_tessellation``) and edit them (``apply_edits``); usable from ``freecadcmd``, macros
  and plain Python. They attach view providers only when ``FreeCAD.GuiUp``.
- ``freecad_workbench.features``: FeaturePython proxies (state in properties, never renamed once
  documents exist); they call into ``core`` and never import ``FreeCADGui``.
- ``freecad_workbench.gui``: GUI-only code (commands, view providers, task panels, a document
  observer). Imported only from ``InitGui.py`` or behind ``if FreeCAD.GuiUp:``, because headless
  ``FreeCADGui`` has no ``addCommand``.

See ``docs/freecad.md`` for the user's side.

Importing this package is cheap and needs neither FreeCAD nor numpy.
"""

from __future__ import annotations

import importlib
import importlib.util
import platform
import sys
from typing import List, Tuple

#: Addon version; kept equal to ``package.xml`` and ``core.__version__`` (a test checks both).
__version__ = "0.1.0"

#: Workbench identity used by ``package.xml``, ``InitGui.py`` and the tests.
WORKBENCH_NAME = "Tessera"
WORKBENCH_CLASSNAME = "TesseraWorkbench"


def _installed(module: str) -> bool:
    """True when ``module`` can be found, without importing it."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _version_of(module: str) -> str:
    try:
        return str(getattr(importlib.import_module(module), "__version__", "installed"))
    except Exception as exc:  # a broken install must not break the About box
        return f"not usable ({type(exc).__name__}: {exc})"


def _opencl_status() -> Tuple[bool, str]:
    """Whether pyopencl imports and sees at least one device, with a one-line detail."""
    if not _installed("pyopencl"):
        return False, "pyopencl not installed (pip install pyopencl; plus an OpenCL driver)"
    try:
        import pyopencl  # noqa: PLC0415 - optional, probed on demand only

        devices = []
        for plat in pyopencl.get_platforms():
            for dev in plat.get_devices():
                devices.append(f"{dev.name.strip()} ({plat.name.strip()})")
    except Exception as exc:  # no ICD loader, no platform, driver crash reported as error
        return False, f"pyopencl present but unusable: {type(exc).__name__}: {exc}"
    if not devices:
        return False, "pyopencl present but no OpenCL device found"
    return True, "; ".join(devices)


def backend_status() -> List[Tuple[str, bool, str]]:
    """Compute backends and optional pieces, as ``(name, available, detail)`` rows.

    numpy is the reference backend and always required; OpenCL is the fast path. cadquery is
    reported without importing it (about 1.5 s); pymeshlab is reported but must never be
    imported inside FreeCAD (its bundled Qt clashes with FreeCAD's).
    """
    rows: List[Tuple[str, bool, str]] = []
    numpy_ok = _installed("numpy")
    rows.append(("numpy backend", numpy_ok,
                 _version_of("numpy") if numpy_ok else "numpy not installed (required)"))
    rows.append(("OpenCL backend",) + _opencl_status())
    for module, role in (("scipy", "required"), ("trimesh", "required"),
                         ("cadquery", "optional: CAD parts"),
                         ("pymeshlab", "optional: outside FreeCAD only")):
        ok = _installed(module)
        rows.append((module, ok, ("installed" if ok else "not installed") + f" ({role})"))
    return rows


def about_text() -> str:
    """Plain-text summary for the About command: versions and available backends."""
    lines = [f"Tessera {__version__}"]
    freecad = sys.modules.get("FreeCAD")
    if freecad is not None:
        try:
            lines.append("FreeCAD " + ".".join(str(part) for part in freecad.Version()[:3]))
        except Exception:  # pragma: no cover - defensive only
            pass
    lines.append(f"Python {platform.python_version()} ({sys.executable})")
    lines.append("")
    for name, ok, detail in backend_status():
        lines.append(f"{name}: {'yes' if ok else 'no'} - {detail}")
    return "\n".join(lines)


__all__ = ["__version__", "WORKBENCH_NAME", "WORKBENCH_CLASSNAME", "backend_status", "about_text"]
