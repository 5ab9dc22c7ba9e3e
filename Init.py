# Tessera workbench: headless start-up, run by FreeCAD on every `import FreeCAD`
# (freecadcmd, the GUI, and plain Python scripts that import FreeCAD alike).
#
# FreeCAD runs this file through exec() inside a function, without __file__: keep it tiny,
# import nothing heavy, define no functions, and never raise. Everything else is imported
# lazily by InitGui.py or by the code that needs it.
#
# Optional: set TESSERA_VENV to a virtual environment (built from the Python FreeCAD uses,
# on Debian `/usr/bin/python3 -m venv`) to put its site-packages at the FRONT of sys.path,
# so that FreeCAD finds Tessera's numpy/scipy/trimesh/pyopencl/cadquery ahead of older
# system packages (an old system pyparsing breaks cadquery, for instance).

import os as _tessera_os
import sys as _tessera_sys

_tessera_venv = _tessera_os.environ.get("TESSERA_VENV", "").strip()
if _tessera_venv:
    _tessera_site = None
    for _tessera_candidate in (
        _tessera_os.path.join(_tessera_venv, "lib",
                              "python%d.%d" % _tessera_sys.version_info[:2], "site-packages"),
        _tessera_os.path.join(_tessera_venv, "Lib", "site-packages"),  # Windows layout
    ):
        if _tessera_os.path.isdir(_tessera_candidate):
            _tessera_site = _tessera_candidate
            break
    if _tessera_site is None:
        _tessera_message = (
            "Tessera: TESSERA_VENV=%s has no site-packages for Python %d.%d, the Python this "
            "FreeCAD runs; ignoring it.\n" % ((_tessera_venv,) + _tessera_sys.version_info[:2]))
        try:
            FreeCAD.Console.PrintWarning(_tessera_message)  # noqa: F821 - FreeCAD's init globals
        except Exception:
            _tessera_sys.stderr.write(_tessera_message)
    elif _tessera_site not in _tessera_sys.path:
        _tessera_sys.path.insert(0, _tessera_site)
