"""Link this checkout into FreeCAD's user ``Mod`` folder, so FreeCAD loads it as an addon.

Usage (from the repository root)::

    python -m freecad_workbench.install_addon            # link as <Mod>/Tessera
    python -m freecad_workbench.install_addon --print    # only show the Mod folder
    python -m freecad_workbench.install_addon --uninstall

The user ``Mod`` folder is ``FreeCAD.getUserAppDataDir() + "Mod"``: on FreeCAD 0.20 and 1.0 for
Linux that is ``~/.local/share/FreeCAD/Mod``; newer releases may use a versioned folder, which is
why the folder is asked from FreeCAD when possible (imported here, or through ``freecadcmd``),
and guessed from the platform only as a last resort.

Installing is idempotent: a link that already points at this checkout is left alone. A link to
somewhere else is replaced only with ``force``; a real folder of the same name is never touched.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from typing import Dict, List, Optional, Tuple

from freecad_workbench import WORKBENCH_NAME, paths

_MARKER = "TESSERA_USER_APP_DATA_DIR="


def _mod_dir_from_module() -> Optional[str]:
    try:
        from freecad_workbench.freecad_import import import_freecad

        app = import_freecad()
        return os.path.join(app.getUserAppDataDir(), "Mod")
    except Exception:  # not importable into this Python: try freecadcmd next
        return None


def mod_dir_from_freecadcmd(timeout: float = 60.0,
                             env: Optional[Dict[str, str]] = None) -> Optional[str]:
    """Ask ``freecadcmd`` (run with ``env``, default this environment) for its user Mod folder."""
    for exe in ("freecadcmd", "FreeCADCmd", "freecadcmd-daily"):
        path = shutil.which(exe)
        if path is None:
            continue
        code = f"import FreeCAD; print({_MARKER!r} + FreeCAD.getUserAppDataDir())"
        try:
            out = subprocess.run([path, "-c", code], capture_output=True, text=True, env=env,
                                 timeout=timeout, stdin=subprocess.DEVNULL, check=False).stdout
        except (OSError, subprocess.SubprocessError):
            continue
        for line in out.splitlines():
            if line.startswith(_MARKER):
                return os.path.join(line[len(_MARKER):].strip(), "Mod")
    return None


def default_mod_dir() -> str:
    """The platform's usual user Mod folder for FreeCAD 0.20/1.0 (no FreeCAD needed)."""
    home = os.path.expanduser("~")
    if sys.platform.startswith("win"):
        base = os.environ.get("APPDATA") or os.path.join(home, "AppData", "Roaming")
        return os.path.join(base, "FreeCAD", "Mod")
    if sys.platform == "darwin":
        return os.path.join(home, "Library", "Application Support", "FreeCAD", "Mod")
    data_home = os.environ.get("XDG_DATA_HOME") or os.path.join(home, ".local", "share")
    return os.path.join(data_home, "FreeCAD", "Mod")


def find_mod_dir(use_freecad: bool = True, in_process: bool = True) -> Tuple[str, str]:
    """Return ``(mod_dir, how)``: the user Mod folder and how it was found.

    ``how`` is ``"FreeCAD module"`` (FreeCAD imported into this process), ``"freecadcmd"``
    (asked in a subprocess) or ``"platform default"``. With ``in_process`` false FreeCAD is not
    imported here (importing it loads Qt, after which pymeshlab cannot be imported in this
    process); with ``use_freecad`` false FreeCAD is not consulted at all.
    """
    if use_freecad:
        found = _mod_dir_from_module() if in_process else None
        if not found:
            found = mod_dir_from_freecadcmd()
            how = "freecadcmd"
        else:
            how = "FreeCAD module"
        if found:
            return os.path.normpath(found), how
    return default_mod_dir(), "platform default"


def install(mod_dir: Optional[str] = None, name: str = WORKBENCH_NAME,
            source: Optional[str] = None, force: bool = False) -> Tuple[str, bool]:
    """Symlink ``source`` (default: this checkout) to ``<mod_dir>/<name>``.

    Returns ``(link_path, changed)``; ``changed`` is false when the link was already right.

    Raises:
        FileExistsError: ``<mod_dir>/<name>`` is a real file/folder, or (without ``force``) a
            link to somewhere else.
    """
    mod_dir = mod_dir or find_mod_dir()[0]
    target = os.path.realpath(source or paths.ADDON_DIR)
    link = os.path.join(mod_dir, name)
    if os.path.islink(link):
        if os.path.realpath(link) == target:
            return link, False
        if not force:
            raise FileExistsError(
                f"{link} already links to {os.readlink(link)}; pass force=True (--force) to "
                f"point it at {target}")
        os.unlink(link)
    elif os.path.exists(link):
        raise FileExistsError(
            f"{link} exists and is not a symlink (an installed copy?); remove it yourself "
            "if it should be replaced by a link to this checkout")
    os.makedirs(mod_dir, exist_ok=True)
    os.symlink(target, link, target_is_directory=True)
    return link, True


def uninstall(mod_dir: Optional[str] = None, name: str = WORKBENCH_NAME,
              source: Optional[str] = None, force: bool = False) -> Tuple[str, bool]:
    """Remove the ``<mod_dir>/<name>`` link made by :func:`install`; returns ``(path, removed)``.

    Only a symlink is ever removed, and only one pointing at ``source`` unless ``force``.
    """
    mod_dir = mod_dir or find_mod_dir()[0]
    target = os.path.realpath(source or paths.ADDON_DIR)
    link = os.path.join(mod_dir, name)
    if not os.path.islink(link):
        if os.path.exists(link):
            raise FileExistsError(f"{link} is not a symlink; not removing it")
        return link, False
    if os.path.realpath(link) != target and not force:
        raise FileExistsError(
            f"{link} links to {os.readlink(link)}, not to {target}; pass --force to remove it")
    os.unlink(link)
    return link, True


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m freecad_workbench.install_addon",
        description="Link this checkout into FreeCAD's user Mod folder as an addon.")
    parser.add_argument("--mod-dir", help="user Mod folder (default: ask FreeCAD)")
    parser.add_argument("--name", default=WORKBENCH_NAME,
                        help="folder name inside Mod (default: %(default)s)")
    parser.add_argument("--force", action="store_true",
                        help="replace (or remove) a link that points somewhere else")
    parser.add_argument("--uninstall", action="store_true", help="remove the link")
    parser.add_argument("--no-freecad", action="store_true",
                        help="do not start FreeCAD to find the Mod folder; use the default")
    parser.add_argument("--print", dest="print_only", action="store_true",
                        help="print the Mod folder and exit")
    args = parser.parse_args(argv)

    if args.mod_dir:
        mod_dir, how = os.path.abspath(os.path.expanduser(args.mod_dir)), "--mod-dir"
    else:
        mod_dir, how = find_mod_dir(use_freecad=not args.no_freecad)
    if args.print_only:
        print(mod_dir)
        return 0
    try:
        if args.uninstall:
            link, changed = uninstall(mod_dir, args.name, force=args.force)
            print(f"removed {link}" if changed else f"nothing to remove at {link}")
        else:
            link, changed = install(mod_dir, args.name, force=args.force)
            state = "linked" if changed else "already linked"
            print(f"{state}: {link} -> {os.path.realpath(link)} (Mod folder from {how})")
            if changed:
                print("Restart FreeCAD to load the Tessera workbench.")
    except (OSError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
