"""Import FreeCAD's Python modules from a plain Python interpreter.

Distributions install FreeCAD's compiled modules (``FreeCAD.so``, ``Part.so``, ``Mesh.so``, ...)
in a private folder that is not on ``sys.path``. Tests and scripts that run outside FreeCAD call
:func:`import_freecad`, which finds that folder, appends it to ``sys.path`` and imports
``FreeCAD``; afterwards ``import Part`` and ``import Mesh`` work as usual.

The folder is looked for, in order:

1. in the environment variable ``FREECAD_LIB`` (when set, only there);
2. in common install locations (Debian/Ubuntu packages, ``/usr/local`` builds, AppImage-style
   trees under ``/opt``);
3. in the file lists of installed Debian packages whose name contains ``freecad``
   (``dpkg-query`` / ``dpkg -L``).

The compiled modules only load into the Python version FreeCAD was built for (on Debian:
``/usr/bin/python3``). A venv made from that interpreter works; one made from another Python
fails with an ``ImportError`` that says so.

Side effects of importing FreeCAD, worth knowing before doing it in a long-lived process:

- it runs the ``Init.py`` of every addon in the user's ``Mod`` folder, and creates
  configuration files under ``$HOME`` (tests point ``HOME`` at a temporary folder first);
  FreeCAD's console output, including errors raised by those ``Init.py`` files, is not printed
  in this mode;
- it loads the system's Qt libraries, after which ``import pymeshlab`` fails in the same process
  (pymeshlab bundles its own Qt); import pymeshlab first, or use FreeCAD in a subprocess.
"""

from __future__ import annotations

import glob
import importlib
import os
import shutil
import subprocess
import sys
from types import ModuleType
from typing import Iterable, List, Optional

#: Environment variable naming the folder that holds FreeCAD's compiled ``FreeCAD`` module.
ENV_VAR = "FREECAD_LIB"

#: Folders tried when ``FREECAD_LIB`` is not set; globs are expanded, newest name first.
CANDIDATE_DIRS = (
    "/usr/lib/freecad-python3/lib",  # Debian/Ubuntu freecad-python3
    "/usr/lib/freecad/lib",  # Debian/Ubuntu (newer layouts), Arch
    "/usr/lib/freecad-daily-python3/lib",  # Ubuntu freecad-daily PPA
    "/usr/lib/freecad-daily/lib",
    "/usr/lib64/freecad/lib64",  # Fedora
    "/usr/lib64/freecad/lib",
    "/usr/local/lib/freecad/lib",  # make install from source
    "/opt/freecad*/lib",  # unpacked AppImages / bundles
    "/opt/freecad*/usr/lib",
)

#: File names of the compiled ``FreeCAD`` module on the supported platforms.
_MODULE_FILES = ("FreeCAD.so", "FreeCAD.pyd", "FreeCAD.dylib")

_INSTALL_HINT = (
    "Install FreeCAD's Python modules (Debian/Ubuntu: `apt-get install freecad-python3`, "
    "or `apt-get install freecad` for the GUI too), or set FREECAD_LIB to the folder that "
    "contains FreeCAD.so."
)


def _has_module(folder: str) -> bool:
    return any(os.path.isfile(os.path.join(folder, name)) for name in _MODULE_FILES)


def _expand(patterns: Iterable[str]) -> List[str]:
    folders: List[str] = []
    for pattern in patterns:
        if any(ch in pattern for ch in "*?["):
            folders.extend(sorted(glob.glob(pattern), reverse=True))
        else:
            folders.append(pattern)
    return folders


def _dpkg_candidates() -> List[str]:
    """Folders holding ``FreeCAD.so`` according to installed Debian packages (may be empty)."""
    if shutil.which("dpkg-query") is None or shutil.which("dpkg") is None:
        return []
    try:
        listing = subprocess.run(
            ["dpkg-query", "-W", "-f", "${Package} ${Status}\n", "*freecad*"],
            capture_output=True, text=True, timeout=20, check=False,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    packages = [
        line.split()[0] for line in listing.splitlines()
        if line.rstrip().endswith(" installed")
    ]
    folders: List[str] = []
    for package in packages:
        try:
            files = subprocess.run(
                ["dpkg", "-L", package], capture_output=True, text=True, timeout=20, check=False,
            ).stdout
        except (OSError, subprocess.SubprocessError):
            continue
        for path in files.splitlines():
            if os.path.basename(path) in _MODULE_FILES:
                folder = os.path.dirname(path)
                if folder not in folders:
                    folders.append(folder)
    return folders


def find_freecad_lib(use_dpkg: bool = True) -> Optional[str]:
    """Return the folder holding FreeCAD's compiled ``FreeCAD`` module, or ``None``.

    ``FREECAD_LIB`` wins when set (even when it is wrong: it is returned if it holds the module,
    otherwise ``None``), then :data:`CANDIDATE_DIRS`, then the Debian package database when
    ``use_dpkg`` is true.
    """
    override = os.environ.get(ENV_VAR, "").strip()
    if override:
        return override if _has_module(override) else None
    for folder in _expand(CANDIDATE_DIRS):
        if _has_module(folder):
            return folder
    if use_dpkg:
        for folder in _dpkg_candidates():
            if _has_module(folder):
                return folder
    return None


def import_freecad() -> ModuleType:
    """Import and return the ``FreeCAD`` module, extending ``sys.path`` as needed.

    Works inside FreeCAD (returns the already loaded module) and in a plain interpreter.

    Raises:
        ImportError: FreeCAD is not installed, ``FREECAD_LIB`` points at the wrong folder, or
            the modules were built for another Python version. The message says what to do.
    """
    loaded = sys.modules.get("FreeCAD")
    if loaded is not None:
        return loaded
    override = os.environ.get(ENV_VAR, "").strip()
    if not override:
        # Already importable (inside freecadcmd, or a path set up by the caller)?
        try:
            return importlib.import_module("FreeCAD")
        except ImportError:
            pass

    folder = find_freecad_lib()
    if folder is None:
        if override:
            raise ImportError(
                f"{ENV_VAR}={override!r} does not contain FreeCAD's compiled module "
                f"({' or '.join(_MODULE_FILES)}). Point it at the folder holding FreeCAD.so "
                "(Debian: `dpkg -L libfreecad-python3-0.20 | grep FreeCAD.so`, adjusting the "
                "version), or unset it to search the usual places."
            )
        raise ImportError(
            "FreeCAD's Python module was not found (looked in "
            + ", ".join(CANDIDATE_DIRS) + " and the Debian package lists). " + _INSTALL_HINT
        )

    if folder not in sys.path:
        sys.path.append(folder)
    try:
        return importlib.import_module("FreeCAD")
    except ImportError as exc:
        version = "%d.%d" % sys.version_info[:2]
        raise ImportError(
            f"FreeCAD was found in {folder} but could not be imported into Python {version} "
            f"({sys.executable}): {exc}. FreeCAD's modules load only into the Python version "
            "they were built for; on Debian build the venv from /usr/bin/python3."
        ) from exc


__all__ = ["ENV_VAR", "CANDIDATE_DIRS", "find_freecad_lib", "import_freecad"]
