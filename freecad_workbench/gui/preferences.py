"""Tessera's preferences: the page *Edit > Preferences > Tessera* and :func:`defaults`.

The values live in FreeCAD's parameter group :data:`PARAM_PATH`
(``User parameter:BaseApp/Preferences/Mod/Tessera``):

===================================  ==========  ==============================================
``BuildVolumeX/Y/Z``                 float, mm   printer build volume (Fabricate)
``ShellThickness``                   float, mm   shell thickness (Decompose ``shell``)
``Clearance``                        float, mm   gap shell/skeleton (Decompose ``clearance``)
``Connector``                        string      ``snap``, ``bolt:M3``, ``pin``, ``none``, ...
``Backend``                          string      ``auto``, ``opencl``, ``numpy`` (Tessellate)
===================================  ==========  ==============================================

:func:`defaults` reads them with the engine's defaults as fallbacks. It is headless-safe: it
never imports FreeCAD itself, it reads the parameter group only when FreeCAD is already loaded
(``freecadcmd``, a macro, the GUI) and otherwise returns the engine's defaults. The headless API
(``api.make_decomposition``, ``api.make_fabrication``) does not read preferences; the GUI
commands pass :func:`defaults` to it. Only :class:`TesseraPreferencePage` needs the GUI (Qt is
imported when FreeCAD builds the page).
"""

from __future__ import annotations

import sys
from typing import Dict, Optional

PARAM_PATH = "User parameter:BaseApp/Preferences/Mod/Tessera"

#: Backends a tessellation can use (mirrors ``features.tessellation.BACKENDS``).
BACKENDS = ("auto", "opencl", "numpy")

#: Connector choices the page offers (the field is editable: any ``tessera fabricate
#: --connector`` value works).
CONNECTORS = ("snap", "bolt:M3", "bolt:M4", "pin", "none")


def core_defaults() -> Dict[str, object]:
    """The engine's defaults (``core.decomposition.parts.DecomposeParams``, ``core.fabrication.fabricate.FabricateParams``)."""
    import dataclasses

    from core.fabrication.fabricate import FabricateParams
    from core.decomposition.parts import DecomposeParams

    def field_defaults(cls) -> dict:  # the declared defaults, without running __post_init__
        return {f.name: f.default for f in dataclasses.fields(cls)
                if f.default is not dataclasses.MISSING}

    dec, fab = field_defaults(DecomposeParams), field_defaults(FabricateParams)
    return {"build_volume": tuple(float(v) for v in fab["build_volume"]),
            "shell": float(dec["shell"]), "clearance": float(dec["clearance"]),
            "connector": str(fab["connector"]), "backend": "auto"}


def _group():
    """The parameter group, or ``None`` when FreeCAD is not loaded in this process."""
    app = sys.modules.get("FreeCAD")
    if app is None or not hasattr(app, "ParamGet"):
        return None
    return app.ParamGet(PARAM_PATH)


def _valid_connector(text: str) -> bool:
    try:
        from core.fabrication.connectors import parse_connector

        parse_connector(text)
        return True
    except Exception:
        return False


def defaults(group=None) -> Dict[str, object]:
    """Tessera's defaults as set in the preferences, each with the engine's value as fallback.

    Returns ``{"build_volume": (x, y, z) mm, "shell": mm, "clearance": mm, "connector": str,
    "backend": str}``. An unset or invalid value (<= 0 mm, unknown backend or connector) falls
    back to the engine's default. ``group`` : a parameter group to read instead of
    :data:`PARAM_PATH` (tests).
    """
    out = core_defaults()
    group = _group() if group is None else group
    if group is None:
        return out
    volume = []
    for axis, fallback in zip("XYZ", out["build_volume"]):
        value = float(group.GetFloat(f"BuildVolume{axis}", 0.0))
        volume.append(value if value > 0 else fallback)
    out["build_volume"] = tuple(volume)
    shell = float(group.GetFloat("ShellThickness", 0.0))
    if shell > 0:
        out["shell"] = shell
    # 0 is a valid clearance: a negative sentinel marks "unset"
    clearance = float(group.GetFloat("Clearance", -1.0))
    if clearance >= 0:
        out["clearance"] = clearance
    connector = group.GetString("Connector", "").strip()
    if connector and _valid_connector(connector):
        out["connector"] = connector
    backend = group.GetString("Backend", "").strip()
    if backend in BACKENDS:
        out["backend"] = backend
    return out


def store(values: Dict[str, object], group=None) -> None:
    """Write ``values`` (keys as :func:`defaults` returns; any subset) to the parameter group."""
    group = _group() if group is None else group
    if group is None:
        raise RuntimeError("FreeCAD is not loaded: no parameter group to write")
    if "build_volume" in values:
        for axis, value in zip("XYZ", values["build_volume"]):
            group.SetFloat(f"BuildVolume{axis}", float(value))
    if "shell" in values:
        group.SetFloat("ShellThickness", float(values["shell"]))
    if "clearance" in values:
        group.SetFloat("Clearance", float(values["clearance"]))
    if "connector" in values:
        group.SetString("Connector", str(values["connector"]))
    if "backend" in values:
        group.SetString("Backend", str(values["backend"]))


class TesseraPreferencePage:
    """The page *Edit > Preferences > Tessera* (FreeCAD calls ``loadSettings`` when it opens and
    ``saveSettings`` on OK/Apply). Widgets are built in code."""

    #: Pages built in this process (diagnostics: tests check FreeCAD builds the page).
    built = 0

    def __init__(self, parent=None) -> None:
        from PySide import QtGui

        TesseraPreferencePage.built += 1

        self.form = QtGui.QWidget(parent)
        self.form.setWindowTitle("Tessera")
        outer = QtGui.QVBoxLayout(self.form)

        box = QtGui.QGroupBox("Printer build volume")
        form = QtGui.QFormLayout(box)
        self.volume = []
        for axis in "XYZ":
            spin = self._length(1.0, 100000.0)
            spin.setToolTip(f"Build volume {axis} (Fabricate's BuildVolume)")
            form.addRow(axis, spin)
            self.volume.append(spin)
        outer.addWidget(box)

        box = QtGui.QGroupBox("Material")
        form = QtGui.QFormLayout(box)
        self.shell = self._length(0.01, 1000.0)
        self.shell.setToolTip("Shell thickness of new Decompositions (Shell)")
        form.addRow("Shell thickness", self.shell)
        self.clearance = self._length(0.0, 100.0)
        self.clearance.setToolTip("Gap between shells and skeleton of new Decompositions "
                                  "(Clearance; MJF PA12: >= 0.4 mm)")
        form.addRow("Clearance", self.clearance)
        outer.addWidget(box)

        box = QtGui.QGroupBox("Defaults")
        form = QtGui.QFormLayout(box)
        self.connector = QtGui.QComboBox()
        self.connector.setEditable(True)
        self.connector.addItems(list(CONNECTORS))
        self.connector.setToolTip("Connector of new Fabrications: snap, bolt:M3, bolt:M4:loose, "
                                  "pin, pin:3:separate, none, ...")
        form.addRow("Connector", self.connector)
        self.backend = QtGui.QComboBox()
        self.backend.addItems(list(BACKENDS))
        self.backend.setToolTip("Backend of new Tessellations: auto (OpenCL when a device "
                                "works, else numpy), opencl, numpy")
        form.addRow("Backend", self.backend)
        outer.addWidget(box)
        outer.addStretch(1)

    @staticmethod
    def _length(low: float, high: float):
        from PySide import QtGui

        spin = QtGui.QDoubleSpinBox()
        spin.setRange(low, high)
        spin.setDecimals(2)
        spin.setSuffix(" mm")
        return spin

    def values(self) -> Dict[str, object]:
        return {"build_volume": tuple(s.value() for s in self.volume),
                "shell": self.shell.value(), "clearance": self.clearance.value(),
                "connector": self.connector.currentText().strip(),
                "backend": self.backend.currentText()}

    def set_values(self, values: Dict[str, object]) -> None:
        for spin, value in zip(self.volume, values["build_volume"]):
            spin.setValue(float(value))
        self.shell.setValue(float(values["shell"]))
        self.clearance.setValue(float(values["clearance"]))
        self.connector.setEditText(str(values["connector"]))
        self.backend.setCurrentIndex(BACKENDS.index(values["backend"])
                                     if values["backend"] in BACKENDS else 0)

    def loadSettings(self) -> None:
        self.set_values(defaults())

    def saveSettings(self) -> None:
        import FreeCAD

        values = self.values()
        if not _valid_connector(values["connector"]):
            FreeCAD.Console.PrintError(f"Tessera: connector {values['connector']!r} is not "
                                       "valid (e.g. snap, bolt:M3, pin, none); kept the old one\n")
            del values["connector"]
        store(values)


_REGISTERED: Optional[bool] = None


def register() -> bool:
    """Add the page to *Edit > Preferences* under "Tessera" once (GUI only)."""
    global _REGISTERED
    if _REGISTERED:
        return True
    import FreeCADGui

    FreeCADGui.addPreferencePage(TesseraPreferencePage, "Tessera")
    _REGISTERED = True
    return True
