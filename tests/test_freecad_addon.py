"""The FreeCAD addon skeleton: metadata, start-up files, installer, and loading in FreeCAD.

FreeCAD itself is only ever run in subprocesses (``python`` with ``import_freecad``,
``freecadcmd``, the ``freecad`` GUI under Xvfb), each with ``HOME`` pointed at a temporary
folder. Importing FreeCAD into the pytest process would load the system's Qt, after which
``import pymeshlab`` fails for every later test in the session.

Tests that need FreeCAD, ``freecadcmd``, ``freecad`` or ``xvfb-run`` skip, saying which is
missing; everything else always runs.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import tokenize
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import freecad_workbench  # noqa: E402
from freecad_workbench import install_addon, paths  # noqa: E402
from freecad_workbench.freecad_import import find_freecad_lib  # noqa: E402

NS = {"p": "https://wiki.freecad.org/Package_Metadata"}
SUBPROCESS_TIMEOUT = 120  # seconds; FreeCAD normally starts in well under 10


# --------------------------------------------------------------------------- helpers


def _version_tuple(text: str) -> Tuple[int, ...]:
    return tuple(int(part) for part in re.findall(r"\d+", text)[:3])


def _isolated_env(home: Path, **extra: str) -> Dict[str, str]:
    """This environment with HOME (and XDG folders) moved into ``home``."""
    env = dict(os.environ)
    for var in ("XDG_DATA_HOME", "XDG_CONFIG_HOME", "XDG_CACHE_HOME", "TESSERA_VENV"):
        env.pop(var, None)
    env["HOME"] = str(home)
    env["QTWEBENGINE_DISABLE_SANDBOX"] = "1"  # QtWebEngine refuses to run as root otherwise
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # no __pycache__ written into the checkout
    env.update(extra)
    return env


def _run(cmd: List[str], env: Dict[str, str], cwd: Path,
         timeout: float = SUBPROCESS_TIMEOUT) -> subprocess.CompletedProcess:
    """Run ``cmd`` in its own process group; kill the whole group if it hangs."""
    proc = subprocess.Popen(cmd, env=env, cwd=str(cwd), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"{cmd[0]} did not finish within {timeout} s (killed); output:\n{out}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, None)


def _tessera_errors(output: str) -> List[str]:
    """FreeCAD start-up errors and tracebacks in ``output`` that involve Tessera."""
    problems = [line for line in output.splitlines()
                if "During initialization the error" in line and "Tessera" in line]
    for block in output.split("Traceback (most recent call last)")[1:]:
        block = block.split("\n\n")[0]
        if "Tessera" in block or "freecad_workbench" in block:
            problems.append("Traceback" + block)
    return problems


def _user_mod_dir(home: Path) -> Path:
    """The user Mod folder FreeCAD will use with ``HOME=home`` (asks freecadcmd if present)."""
    found = None
    if shutil.which("freecadcmd"):
        found = install_addon.mod_dir_from_freecadcmd(env=_isolated_env(home))
    if found is None:  # FreeCAD 0.20/1.0 layout on Linux
        found = str(home / ".local" / "share" / "FreeCAD" / "Mod")
    return Path(found)


@pytest.fixture
def linked_home(tmp_path: Path) -> Tuple[Path, Path]:
    """A fresh HOME whose FreeCAD user Mod folder has ``Tessera`` -> this checkout."""
    home = tmp_path / "home"
    home.mkdir()
    mod_dir = _user_mod_dir(home)
    link, changed = install_addon.install(mod_dir=str(mod_dir))
    assert changed and os.path.islink(link)
    return home, Path(link)


def _fake_venv(root: Path, version: str) -> Path:
    """A folder laid out like a venv for Python ``version`` ("3.11"); returns site-packages."""
    site = root / "lib" / f"python{version}" / "site-packages"
    site.mkdir(parents=True)
    return site


def _skip_unless(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.skip(f"`{tool}` is not on PATH (Debian: apt-get install "
                    f"{'xvfb' if tool == 'xvfb-run' else 'freecad-python3'})")
    return path


# --------------------------------------------------------------------------- (b) XML, always


def _package_root() -> ET.Element:
    root = ET.parse(paths.PACKAGE_XML).getroot()
    assert root.tag == "{%s}package" % NS["p"], "package.xml needs the Package_Metadata namespace"
    return root


def test_package_xml_required_fields():
    root = _package_root()
    assert root.get("format") == "1"
    text = {tag: (root.findtext(f"p:{tag}", namespaces=NS) or "").strip()
            for tag in ("name", "description", "version", "date", "license", "icon")}
    assert text["name"] == "Tessera"
    assert text["description"]
    assert text["version"] == freecad_workbench.__version__
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", text["date"])
    assert text["license"] == "LGPL-2.1-or-later"
    assert (ROOT / text["icon"]).is_file()

    maintainer = root.find("p:maintainer", NS)
    assert maintainer is not None and maintainer.text.strip() and "@" in maintainer.get("email")
    urls = root.findall("p:url", NS)
    repo = [u for u in urls if u.get("type") == "repository"]
    assert repo and repo[0].get("branch") == "main" and repo[0].text.strip().startswith("https://")

    pkg_min = root.findtext("p:freecadmin", namespaces=NS)
    if pkg_min:
        assert _version_tuple(pkg_min) <= (0, 20, 0)

    workbenches = root.findall("p:content/p:workbench", NS)
    assert len(workbenches) == 1
    wb = workbenches[0]
    assert wb.findtext("p:classname", namespaces=NS) == freecad_workbench.WORKBENCH_CLASSNAME
    assert wb.findtext("p:subdirectory", namespaces=NS) == "./"
    wb_min = wb.findtext("p:freecadmin", namespaces=NS)
    assert wb_min and _version_tuple(wb_min) <= (0, 20, 0), \
        "a freecadmin newer than the running FreeCAD makes it skip the addon silently"
    wb_icon = wb.findtext("p:icon", namespaces=NS)
    assert wb_icon and (ROOT / wb_icon).is_file()  # relative to <subdirectory>, here the root

    depends = {d.text.strip(): d.get("optional") == "true"
               for d in root.findall("p:depend", NS) if d.get("type") == "python"}
    for required in ("numpy", "scipy", "trimesh"):
        assert depends.get(required) is False, f"{required} must be a required python depend"
    for optional in ("pyopencl", "cadquery"):
        assert depends.get(optional) is True, f"{optional} must be an optional python depend"
    assert "pymeshlab" not in depends, "pymeshlab must not be installed into FreeCAD's Python"


def test_versions_agree():
    import core

    assert core.__version__ == freecad_workbench.__version__


# --------------------------------------------------------------------------- start-up files


def _names_used(path: Path) -> set:
    with open(path, "rb") as fh:
        return {tok.string for tok in tokenize.tokenize(fh.readline) if tok.type == tokenize.NAME}


def _top_level_imports(path: Path) -> set:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in tree.body:  # top level only: imports inside methods are the lazy ones
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add((node.module or "").split(".")[0])
    return names


def test_init_files_are_headless_safe():
    init, init_gui = ROOT / "Init.py", ROOT / "InitGui.py"
    for path in (init, init_gui):
        compile(path.read_text(encoding="utf-8"), str(path), "exec")
        assert "__file__" not in _names_used(path), f"FreeCAD runs {path.name} without __file__"
    assert _top_level_imports(init) <= {"os", "sys"}, "Init.py runs on every `import FreeCAD`"
    assert _top_level_imports(init_gui) <= {"FreeCAD", "FreeCADGui"}, \
        "InitGui.py must import Tessera's modules lazily (inside the workbench's methods)"
    tree = ast.parse(init_gui.read_text(encoding="utf-8"))
    classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    assert freecad_workbench.WORKBENCH_CLASSNAME in classes


def test_package_imports_without_freecad_and_icon_is_svg(tmp_path: Path):
    code = textwrap.dedent("""
        import sys
        import freecad_workbench, freecad_workbench.paths, freecad_workbench.install_addon
        import freecad_workbench.freecad_import
        heavy = {"FreeCAD", "FreeCADGui", "numpy", "pymeshlab", "cadquery"}
        heavy = sorted(heavy & set(sys.modules))
        print("HEAVY", heavy)
    """)
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                            text=True, timeout=60, env=_isolated_env(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "HEAVY []" in result.stdout
    svg = ET.parse(paths.ICON_PATH).getroot()
    assert svg.tag == "{http://www.w3.org/2000/svg}svg" and svg.get("viewBox")
    assert paths.icon("Tessera") == paths.ICON_PATH


# --------------------------------------------------------------------------- installer


def test_install_addon_is_idempotent_and_careful(tmp_path: Path):
    mod_dir = tmp_path / "Mod"
    link, changed = install_addon.install(mod_dir=str(mod_dir))
    assert changed and os.path.islink(link)
    assert os.path.realpath(link) == os.path.realpath(ROOT)
    assert (Path(link) / "package.xml").is_file()
    assert install_addon.install(mod_dir=str(mod_dir)) == (link, False)

    other = tmp_path / "other"
    other.mkdir()
    with pytest.raises(FileExistsError):
        install_addon.install(mod_dir=str(mod_dir), source=str(other))
    assert install_addon.install(mod_dir=str(mod_dir), source=str(other), force=True)[1]
    assert os.path.realpath(link) == str(other.resolve())
    with pytest.raises(FileExistsError):  # a link to elsewhere is not removed without force
        install_addon.uninstall(mod_dir=str(mod_dir))
    assert install_addon.uninstall(mod_dir=str(mod_dir), force=True)[1]
    assert not os.path.lexists(link)

    real = mod_dir / "Tessera"
    real.mkdir()
    with pytest.raises(FileExistsError):  # a real folder is never replaced
        install_addon.install(mod_dir=str(mod_dir), force=True)
    assert real.is_dir() and not real.is_symlink()

    cli = subprocess.run(
        [sys.executable, "-m", "freecad_workbench.install_addon", "--mod-dir",
         str(tmp_path / "Mod2")], cwd=ROOT, capture_output=True, text=True, timeout=60,
        env=_isolated_env(tmp_path))
    assert cli.returncode == 0, cli.stderr
    assert os.path.realpath(tmp_path / "Mod2" / "Tessera") == os.path.realpath(ROOT)


# --------------------------------------------------------------------------- (a) FreeCAD.Metadata


def test_package_xml_parses_with_freecad_metadata(tmp_path: Path):
    if find_freecad_lib() is None and shutil.which("freecadcmd") is None:
        pytest.skip("FreeCAD is not installed (Debian: apt-get install freecad-python3), "
                    "or set FREECAD_LIB to the folder holding FreeCAD.so")
    code = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(ROOT)!r})
        from freecad_workbench.freecad_import import import_freecad
        try:
            App = import_freecad()
        except ImportError as exc:
            print("NO_FREECAD", exc)
            raise SystemExit(0)
        meta = App.Metadata({paths.PACKAGE_XML!r})
        wbs = meta.Content.get("workbench", [])
        print("RESULT", json.dumps({{
            "name": meta.Name, "version": meta.Version, "freecadmin": meta.FreeCADMin,
            "supported": meta.supportsCurrentFreeCAD(),
            "freecad": ".".join(App.Version()[:3]),
            "workbenches": [{{"name": w.Name, "classname": w.Classname,
                              "subdirectory": w.Subdirectory, "icon": w.Icon,
                              "freecadmin": w.FreeCADMin,
                              "supported": w.supportsCurrentFreeCAD()}} for w in wbs],
        }}))
    """)
    result = _run([sys.executable, "-c", code], _isolated_env(tmp_path), ROOT)
    assert result.returncode == 0, result.stdout
    if "NO_FREECAD" in result.stdout:
        pytest.skip("FreeCAD found but not importable here: " + result.stdout.strip())
    data = json.loads(result.stdout.split("RESULT ", 1)[1])
    assert data["name"] == "Tessera"
    assert data["version"] == freecad_workbench.__version__
    assert data["supported"], f"package.xml rejects FreeCAD {data['freecad']}"
    [wb] = data["workbenches"]
    assert wb["classname"] == "TesseraWorkbench"
    assert wb["subdirectory"] == "./"
    assert wb["supported"], f"workbench entry rejects FreeCAD {data['freecad']}"
    assert _version_tuple(wb["freecadmin"]) <= (0, 20, 0)
    assert (ROOT / wb["icon"]).is_file()


# --------------------------------------------------------------------------- (c) freecadcmd


FREECADCMD_PROBE = """
import json, os, sys
import FreeCAD
import freecad_workbench
result = {
    "python": "%d.%d" % sys.version_info[:2],
    "mod_dirs": list(FreeCAD.__ModDirs__),
    "sys_path": list(sys.path),
    "package": os.path.abspath(freecad_workbench.__file__),
    "gui_up": bool(FreeCAD.GuiUp),
}
with open(RESULT_PATH, "w") as fh:
    json.dump(result, fh)
"""


def _freecadcmd_probe(freecadcmd: str, home: Path, workdir: Path,
                      **env_extra: str) -> Tuple[dict, str]:
    result_path = workdir / f"probe_{len(list(workdir.glob('probe_*')))}.json"
    script = workdir / "probe.py"
    script.write_text(f"RESULT_PATH = {str(result_path)!r}\n" + FREECADCMD_PROBE)
    run = _run([freecadcmd, str(script)], _isolated_env(home, **env_extra), workdir)
    assert run.returncode == 0, run.stdout
    assert result_path.is_file(), f"probe script did not run; output:\n{run.stdout}"
    assert not _tessera_errors(run.stdout), "\n".join(_tessera_errors(run.stdout))
    return json.loads(result_path.read_text()), run.stdout


def test_freecadcmd_loads_addon_through_symlink(linked_home, tmp_path: Path):
    freecadcmd = _skip_unless("freecadcmd")
    home, link = linked_home
    work = tmp_path / "work"
    work.mkdir()

    # 1. Plain start: the link is one of FreeCAD's Mod dirs and on sys.path; the package loads
    #    from there.
    probe, _ = _freecadcmd_probe(freecadcmd, home, work)
    assert str(link) in probe["mod_dirs"]
    on_path = {os.path.normpath(p) for p in probe["sys_path"]}
    assert str(link) in on_path
    assert probe["package"].startswith(str(link) + os.sep)
    assert not probe["gui_up"]

    # 2. Init.py ran: TESSERA_VENV moves that venv's site-packages to the front of sys.path.
    site = _fake_venv(tmp_path / "venv", probe["python"])
    probe, _ = _freecadcmd_probe(freecadcmd, home, work, TESSERA_VENV=str(tmp_path / "venv"))
    assert os.path.normpath(probe["sys_path"][0]) == str(site)

    # 3. A wrong TESSERA_VENV gives a warning, not an error.
    missing = tmp_path / "no-such-venv"
    probe, out = _freecadcmd_probe(freecadcmd, home, work, TESSERA_VENV=str(missing))
    assert f"Tessera: TESSERA_VENV={missing}" in out
    assert str(missing) not in " ".join(probe["sys_path"])


def test_plain_python_import_runs_init_through_symlink(linked_home, tmp_path: Path):
    if find_freecad_lib() is None:
        pytest.skip("FreeCAD's Python modules are not installed (Debian: apt-get install "
                    "freecad-python3), or set FREECAD_LIB")
    home, link = linked_home
    site = _fake_venv(tmp_path / "venv", "%d.%d" % sys.version_info[:2])
    code = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(ROOT)!r})
        from freecad_workbench.freecad_import import import_freecad
        App = import_freecad()
        print("RESULT", json.dumps({{"first": sys.path[0], "mod_dirs": App.__ModDirs__}}))
    """)
    run = _run([sys.executable, "-c", code],
               _isolated_env(home, TESSERA_VENV=str(tmp_path / "venv")), tmp_path)
    assert run.returncode == 0, run.stdout
    assert not _tessera_errors(run.stdout), run.stdout
    data = json.loads(run.stdout.split("RESULT ", 1)[1])
    assert str(link) in data["mod_dirs"]
    assert data["first"] == str(site), "Tessera's Init.py did not run on `import FreeCAD`"


# --------------------------------------------------------------------------- (d) GUI under Xvfb


GUI_MACRO = """
import json, os, threading, traceback
import FreeCAD, FreeCADGui
from PySide import QtCore, QtGui

result = {"dialogs": []}


def save():
    with open(RESULT_PATH, "w") as fh:
        json.dump(result, fh)


def watchdog():  # last resort if the GUI blocks: leave a result and exit non-zero
    result["error"] = "watchdog: macro still running after %d s" % WATCHDOG_S
    save()
    os._exit(3)


guard = threading.Timer(WATCHDOG_S, watchdog)
guard.daemon = True  # must not keep FreeCAD alive at exit
guard.start()


def close_dialogs():
    # Any modal dialog (the About box, or an error box FreeCAD raises) is recorded and closed,
    # so that nothing can block the run.
    box = QtGui.QApplication.activeModalWidget()
    if box is not None:
        text = box.text() if hasattr(box, "text") else ""
        result["dialogs"].append([box.windowTitle(), text])
        box.reject()


closer = QtCore.QTimer(FreeCADGui.getMainWindow())  # parented: outlives the macro
closer.timeout.connect(close_dialogs)
closer.start(200)

try:
    result["listed"] = "TesseraWorkbench" in FreeCADGui.listWorkbenches()
    FreeCADGui.activateWorkbench("TesseraWorkbench")
    wb = FreeCADGui.activeWorkbench()
    result["active"] = wb.name()
    result["menu_text"] = wb.MenuText
    result["icon"] = wb.Icon
    result["has_about"] = "Tessera_About" in FreeCADGui.listCommands()
    FreeCADGui.runCommand("Tessera_About")  # modal; closed by close_dialogs
    result["ran_about"] = True
except Exception:
    result["error"] = traceback.format_exc()
finally:
    save()
    # The macro runs before FreeCAD's event loop starts: close the window once it runs.
    QtCore.QTimer.singleShot(0, FreeCADGui.getMainWindow().close)
"""


def test_gui_activates_workbench_under_xvfb(linked_home, tmp_path: Path):
    freecad = _skip_unless("freecad")
    xvfb_run = _skip_unless("xvfb-run")
    home, link = linked_home
    result_path = tmp_path / "gui_result.json"
    macro = tmp_path / "tessera_gui_check.py"
    macro.write_text(f"RESULT_PATH = {str(result_path)!r}\nWATCHDOG_S = 60\n" + GUI_MACRO)

    run = _run([xvfb_run, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(macro)],
               _isolated_env(home), tmp_path)
    assert result_path.is_file(), f"macro did not run (rc={run.returncode}):\n{run.stdout}"
    result = json.loads(result_path.read_text())
    assert "error" not in result, result["error"]
    assert run.returncode == 0, f"FreeCAD exited with {run.returncode}:\n{run.stdout}"
    assert result["listed"] and result["active"] == "TesseraWorkbench", (result, run.stdout)
    assert result["menu_text"] == "Tessera"
    assert result["has_about"] and result["ran_about"]
    assert [title for title, _ in result["dialogs"]] == ["About Tessera"], result["dialogs"]
    assert f"Tessera {freecad_workbench.__version__}" in result["dialogs"][0][1]
    assert os.path.isfile(result["icon"]) and result["icon"].endswith("Tessera.svg")
    assert f"Tessera {freecad_workbench.__version__}" in run.stdout  # About text on the console
    assert not _tessera_errors(run.stdout), "\n".join(_tessera_errors(run.stdout))


def test_import_freecad_explains_a_wrong_FREECAD_LIB(tmp_path: Path, monkeypatch):
    from freecad_workbench import freecad_import

    if "FreeCAD" in sys.modules:
        pytest.skip("FreeCAD is already imported in this process")
    monkeypatch.setenv("FREECAD_LIB", str(tmp_path))
    assert freecad_import.find_freecad_lib() is None
    with pytest.raises(ImportError, match="FREECAD_LIB=.*does not contain FreeCAD"):
        freecad_import.import_freecad()
    assert "FreeCAD" not in sys.modules
