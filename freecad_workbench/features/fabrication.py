"""The Fabrication feature: a decomposition becomes numbered, connected parts packed in builds.

An ``App::DocumentObjectGroupPython`` whose proxy is :class:`Fabrication`. It links to a
Decomposition object (``Decomposition``, an ``App::PropertyLink``), runs
``core.fabrication.fabricate.fabricate`` on that decomposition and keeps its results as generated children,
four groups of them:

=============  =================================================================================
``Parts``      one ``Mesh::Feature`` per part, labelled by its name (``shell_3``,
               ``junction_1-2-5``): connectors joined, numbers debossed
``CutPlanes``  one ``Part::Feature`` per enabled cut: the slab the cut removes (``CUT_GAP``
               thick, as wide and deep as the engine's cut), built with cadquery
``Connectors`` one ``Part::Feature`` per connector solid at each joined cut (``add_a``,
               ``cut_a``, ..., ``hardware:bolt``), from ``core.fabrication.connectors.connector_breps``; the
               ``cut_*`` solids (what the connector removes) are hidden; without steps (the
               mould variant) also each shell snap's ``nub``, ``slot`` and ``pocket``
               (``core.decomposition.shell_snaps.snap_breps``), slot and pocket hidden
``Builds``     one group per build volume (``build_1``, ...), holding a placed copy
               (``App::Link`` to the part in Parts, ``LinkPlacement`` from the packing; the mesh
               is stored once) of each part in it (:func:`placed_mesh`); build
               ``k`` is shifted by ``BuildOffset`` along x so that builds stand side by side next
               to the model
=============  =================================================================================

Parameters: ``BuildVolume`` (three lengths), ``Cuts`` (``all``, ``fit`` or ``file``, then
``CutsFile``), ``Connector`` (``snap``, ``bolt:M3``, ``pin``, ``none``, ...), ``Spacing``,
``Labels``. Results (read-only): ``PartCount``, ``ShellCount``, ``JunctionCount``,
``BuildCount``, ``CutCount``, ``ConnectorsJoined``, ``Density``, ``BuildDensities``, ``Report``
(JSON), ``Status``.

Like the Decomposition, ``execute`` fabricates only when its inputs changed (the decomposition's
``InputHash``, the parameters, the cuts file's content). The engine's ``Fabrication`` is a
run-time cache on the proxy; :func:`export` writes it with ``core.output.fabfiles.write_fabrication``,
computing it again first when there is none (after reopening a document).

Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
from typing import Dict

import FreeCAD

from freecad_workbench.features.base import (
    HIDDEN, READ_ONLY, PropertySpec, proxy_of,
)
from freecad_workbench.features.decomposition import (
    CachedStage, SHELL_COLOR, SKELETON_COLOR, StageProgress, file_digest, mesh_fill, mm, property_names,
    set_color, set_info, sync_children,
)

TYPE = "Tessera::Fabrication"
GROUP = "Fabrication"
RESULT_GROUP = "Fabrication Result"

#: ``Cuts`` choices: ``file`` means "read CutsFile".
CUT_MODES = ("all", "fit", "file")

_HASH_VERSION = 1
CUT_COLOR = (0.85, 0.25, 0.2)
CONNECTOR_COLOR = (0.95, 0.75, 0.2)
HARDWARE_COLOR = (0.55, 0.55, 0.6)

PROPERTIES = (
    PropertySpec("App::PropertyLink", "Decomposition", GROUP,
                 "The Tessera Decomposition whose parts are fabricated"),
    PropertySpec("App::PropertyVectorDistance", "BuildVolume", GROUP,
                 "Printer build volume x, y, z (default HP 5200: 380 x 284 x 380 mm)",
                 FreeCAD.Vector(380.0, 284.0, 380.0)),
    PropertySpec("App::PropertyEnumeration", "Cuts", GROUP,
                 "Where to cut the skeleton: all arms, only as needed to fit the build volume "
                 "(fit), or as in CutsFile (file)", "all", CUT_MODES),
    PropertySpec("App::PropertyFile", "CutsFile", GROUP,
                 "A cuts file (cuts.json, as written by an export) when Cuts is 'file'"),
    PropertySpec("App::PropertyStringList", "CutAdjustments", GROUP,
                 "Cuts moved by hand, one per line: 'A-B offset tilt on|off' (the two cells of the "
                 "arm, mm along it, degrees about the surface normal), e.g. '3-7 2.5 10 on'"),
    PropertySpec("App::PropertyString", "Connector", GROUP,
                 "Connector at each cut: bolt:M3, bolt:M3:insert, snap, pin, pin:3:separate, "
                 "none (see core.fabrication.connectors)", "snap"),
    PropertySpec("App::PropertyLength", "Spacing", GROUP, "Gap between packed parts", 3.0),
    PropertySpec("App::PropertyBool", "Labels", GROUP,
                 "Deboss each part's number on its inner surface", True),
    PropertySpec("App::PropertyLength", "BuildOffset", GROUP,
                 "Gap between the model and the first build, and between builds, in the tree's "
                 "Builds view (x)", 50.0),
    PropertySpec("App::PropertyString", "Status", RESULT_GROUP,
                 "Outcome of the last recompute", "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "PartCount", RESULT_GROUP, "Number of parts", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "ShellCount", RESULT_GROUP, "Number of shells", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "JunctionCount", RESULT_GROUP,
                 "Number of skeleton pieces (junctions)", 0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "CutCount", RESULT_GROUP, "Number of enabled cuts", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "ConnectorsJoined", RESULT_GROUP,
                 "Cuts whose connector was joined to both parts", 0, mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyInteger", "BuildCount", RESULT_GROUP, "Number of builds", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "Density", RESULT_GROUP,
                 "Parts' volume / the builds' whole volume", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloatList", "BuildDensities", RESULT_GROUP,
                 "Density of each build (parts' volume / build volume)", mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyString", "Report", RESULT_GROUP,
                 "The fabrication report (JSON): parts, cuts and connectors, builds, timings",
                 "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "Seconds", RESULT_GROUP,
                 "Time of the last fabrication, s", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "Runs", RESULT_GROUP,
                 "How many times the engine ran (diagnostics)", 0, mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "InputHash", RESULT_GROUP,
                 "Hash of the decomposition and parameters of the results", "", mode=HIDDEN,
                 output=True),
)

_OPTION_NAMES = (("--build-volume", "BuildVolume"), ("--spacing", "Spacing"),
                 ("--cuts", "Cuts"), ("--connector", "Connector"))


def _rename(message: str) -> str:
    return property_names(property_names(message, _OPTION_NAMES))


def cut_choice(obj) -> dict:
    """The cut fields of ``FabricateParams`` from an object's ``Cuts``, ``CutsFile``,
    ``CutAdjustments`` and ``BuildVolume`` (a Fabrication or a Cuts stage; raises ParameterError)."""
    from core.errors import ParameterError

    cuts = str(obj.Cuts)
    if cuts == "file":
        cuts = str(obj.CutsFile or "")
        if not cuts or not os.path.isfile(cuts):
            raise ParameterError(f"Cuts is 'file' but CutsFile {cuts!r} is not a file; choose a "
                                 "cuts file (cuts.json of an export) or set Cuts to all or fit")
    volume = obj.BuildVolume
    adjust = tuple(parse_adjustment(line) for line in getattr(obj, "CutAdjustments", []) if line.strip())
    return {"cuts": cuts, "adjust": adjust, "build_volume": (volume.x, volume.y, volume.z)}


def fabricate_params(obj):
    """The ``core.fabrication.fabricate.FabricateParams`` of a Fabrication object (raises ParameterError)."""
    from core.fabrication.fabricate import FabricateParams

    return FabricateParams(connector=str(obj.Connector).strip(), spacing=mm(obj.Spacing),
                           labels=bool(obj.Labels), **cut_choice(obj))


def parse_adjustment(line: str) -> dict:
    """'A-B offset tilt on|off' -> a core cut adjustment {cells, offset, tilt, enabled}."""
    from core.errors import ParameterError

    words = line.split()
    try:
        a, b = (int(c) for c in words[0].split("-"))
        offset = float(words[1]) if len(words) > 1 else 0.0
        tilt = float(words[2]) if len(words) > 2 else 0.0
        state = words[3].lower() if len(words) > 3 else "on"
        if state not in ("on", "off") or len(words) > 4:
            raise ValueError(state)
    except (ValueError, IndexError):
        raise ParameterError(f"CutAdjustments: {line!r} is not 'A-B offset tilt on|off' (cells A and B, mm, "
                             "degrees), e.g. '3-7 2.5 10 on'") from None
    return {"cells": [min(a, b), max(a, b)], "offset": offset, "tilt": tilt, "enabled": state == "on"}


def format_adjustment(cells, offset: float = 0.0, tilt: float = 0.0, enabled: bool = True) -> str:
    a, b = sorted(int(c) for c in cells)
    return f"{a}-{b} {offset:g} {tilt:g} {'on' if enabled else 'off'}"


def upstream(obj):
    """The Decomposition a Fabrication links to (raises TesseraError if none or failing)."""
    from core.errors import TesseraError

    from freecad_workbench.features.decomposition import is_decomposition

    dec = obj.Decomposition
    if dec is None:
        raise TesseraError("no decomposition: set Decomposition to a Tessera Decomposition")
    if not is_decomposition(dec):
        raise TesseraError(f"{dec.Label!r} is not a Tessera Decomposition")
    if not dec.InputHash:
        raise TesseraError(f"{dec.Label} has no parts yet ({dec.Status or 'not computed'}); "
                           "recompute it first")
    if dec.Status.startswith("error"):
        raise TesseraError(f"{dec.Label} failed ({dec.Status[7:]}); fix it first")
    return dec


def input_hash(obj, dec_key: str) -> str:
    from dataclasses import asdict

    params = asdict(fabricate_params(obj))
    if params["cuts"] not in ("all", "fit"):
        params["cuts"] = "file:" + file_digest(params["cuts"])
    payload = {"v": _HASH_VERSION, "dec": dec_key, "params": params,
               "offset": mm(obj.BuildOffset)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()


class Fabrication(CachedStage):
    """Proxy of a Tessera fabrication (``App::DocumentObjectGroupPython``). State: properties
    and child objects only; the engine's result is a run-time cache (:meth:`core`)."""

    Type = TYPE
    PROPERTIES = PROPERTIES
    TOGGLE = "Cuts"

    def __init__(self, obj) -> None:
        super().__init__(obj)
        self.onChanged(obj, "Cuts")

    def input_key(self, obj, current: bool) -> str:
        from freecad_workbench.features import decomposition as _dec

        dec_obj = upstream(obj)
        return input_hash(obj, _dec.input_hash(dec_obj) if current else dec_obj.InputHash)

    def status_text(self, obj) -> str:
        return ok_status(obj)

    rename = staticmethod(_rename)

    def onChanged(self, obj, prop: str) -> None:
        if prop == "Cuts" and "CutsFile" in obj.PropertiesList:
            obj.setEditorMode("CutsFile", 0 if obj.Cuts == "file" else READ_ONLY)

    def children_present(self, obj) -> bool:
        groups = {getattr(c, "TesseraKey", None): c for c in obj.Group}
        parts = groups.get("parts")
        return parts is not None and len(parts.Group) == obj.PartCount > 0

    def compute(self, obj, key: str, publish_results: bool):
        from core.fabrication.fabricate import fabricate

        from freecad_workbench.features.feedback import install_console_logging

        install_console_logging()
        params = fabricate_params(obj)
        dec_obj = upstream(obj)
        dec = dec_obj.Proxy.core(dec_obj)
        t0 = time.perf_counter()
        with StageProgress(f"Tessera: fabricating {dec_obj.Label}") as progress:
            fab = fabricate(dec, params, progress=progress)
        obj.Runs = obj.Runs + 1
        self._core = (key, fab)
        if publish_results:
            publish(obj, fab, time.perf_counter() - t0)
            obj.InputHash = key
            FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        return fab


def ok_status(obj) -> str:
    return (f"ok: {obj.ShellCount} shells + {obj.JunctionCount} junctions, "
            f"{obj.ConnectorsJoined} of {obj.CutCount} cuts joined, {obj.BuildCount} "
            f"build{'s' * (obj.BuildCount != 1)} ({100 * obj.Density:.1f}% dense)")


# --------------------------------------------------------------------------- geometry


def _brep_shape(text: str):
    import Part

    shape = Part.Shape()
    shape.importBrepFromString(text)
    return shape


def cut_slab_brep(frame, half_width: float, depth: float, gap: float) -> str:
    """BREP text of the slab a cut removes: ``2 half_width`` across the arm (frame x), from 2 mm
    above the surface to 2 mm below ``depth`` (frame y is the outward normal), ``gap`` thick
    along the arm (frame z), centred on the cut plane; built with cadquery."""
    import cadquery as cq
    from OCP.gp import gp_Trsf

    box = cq.Solid.makeBox(2 * half_width, depth + 4.0, gap,
                           pnt=cq.Vector(-half_width, -depth - 2.0, -gap / 2))
    trsf = gp_Trsf()
    trsf.SetValues(*[float(x) for x in frame[:3].ravel()])
    buf = io.BytesIO()
    box.moved(cq.Location(trsf)).exportBrep(buf)
    return buf.getvalue().decode("utf-8")


def connector_frames(records) -> Dict[int, object]:
    """The (4, 4) frame of the connector at each joined cut, by cut index (the engine's seat).
    records : the ``CutRecord`` list of a fabrication (``fab.cuts``)."""
    return {i: rec.connector_frame for i, rec in enumerate(records)
            if rec.connector == "joined" and rec.connector_frame is not None}


def _matrix(transform):
    import numpy as np

    values = [float(x) for x in np.asarray(transform, dtype=np.float64).reshape(16)]
    return FreeCAD.Matrix(*values)


# --------------------------------------------------------------------------- publishing


def _group_spec(key: str, label: str, children, prefix: str):
    def fill(group) -> None:
        sync_children(group, children, prefix)

    return (key, "App::DocumentObjectGroup", label, fill)


def _shape_fill(text: str, info: dict, rgb, visible=None):
    def fill(child) -> None:
        child.Shape = _brep_shape(text)
        set_info(child, **info)
        set_color(child, rgb, visible)

    return fill


def report_of(fab) -> dict:
    """The fabrication report (``report.json`` of an export, without files and previews) plus
    the parts list (``parts.json``)."""
    from core.output.fabfiles import fabrication_report, part_rows

    report = fabrication_report(fab)
    report["part_rows"] = part_rows(fab)
    return report


def part_children(parts, labels, kinds, found: Dict[str, object]) -> list:
    """Child specs of the parts (``Mesh::Feature``, labelled by name); each filled child is
    recorded in ``found`` by part name (the builds link to them)."""
    kind_color = {"shell": SHELL_COLOR, "junction": SKELETON_COLOR}
    return [(p.name, "Mesh::Feature", p.name,
             _then_color(_remembered(mesh_fill(p, PartKind=kind, PartLabel=label), found, p.name),
                         kind_color[kind]))
            for p, label, kind in zip(parts, labels, kinds)]


def cut_plane_children(records, half_width: float, depth: float) -> list:
    """Child specs of the enabled cuts' slabs (``Part::Feature``, cadquery BREP), with the
    cut's index, cells, outcome, parts and frame (``CutFrame``, 16 floats, row-major)."""
    from core.fabrication.cuts import CUT_GAP

    out = []
    for i, rec in enumerate(records):
        if not rec.plane.enabled:
            continue
        frame = rec.plane.frame()
        width, gap = rec.slab or (half_width, CUT_GAP)   # (a cut made again wider has its own)
        text = cut_slab_brep(frame, width, depth, gap)
        info = {"CutIndex": int(i), "Cells": f"{rec.plane.cells[0]}-{rec.plane.cells[1]}",
                "Outcome": rec.connector or "cut",
                "Parts": " ".join(str(p) for p in (rec.parts or ())),
                "CutFrame": [float(x) for x in frame.ravel()]}
        out.append((f"cut_{i:03d}", "Part::Feature", f"cut_{i:03d}", _shape_fill(text, info, CUT_COLOR)))
    return out


def connector_children(records, connector: str, names=None) -> list:
    """Child specs of the connector solids at each joined cut (``Part::Feature``); the
    ``cut_*`` solids (what a connector removes) hidden. names : part names by index, for
    records that name their parts by index (before labelling)."""
    from core.fabrication.connectors import connector_breps

    out = []
    for i, frame in sorted(connector_frames(records).items()):
        rec = records[i]
        parts = [names[p] if names is not None and isinstance(p, int) else str(p) for p in rec.parts]
        for name, text in connector_breps(connector, frame).items():
            clean = name.replace(":", "_")
            info = {"CutIndex": int(i), "Solid": name, "Parts": " ".join(parts)}
            rgb = HARDWARE_COLOR if name.startswith("hardware") else CONNECTOR_COLOR
            out.append((f"cut_{i:03d}_{clean}", "Part::Feature", f"connector_{i:03d}_{clean}",
                        _shape_fill(text, info, rgb, visible=False if name.startswith("cut_") else None)))
    return out


def shell_snap_children(dec, snaps, shells, pieces) -> list:
    """Child specs of the solids of each shell snap (``Part::Feature``; the slot cut from the
    shell and the pocket cut from the skeleton hidden), where the skeleton has no steps.
    dec : the Decomposition; snaps : its ``shell_snaps.ShellSnap`` list; shells, pieces : the
    shell and skeleton Parts they name (by cell, by index)."""
    from core.decomposition.shell_snaps import snap_breps

    name_of = {p.cell: p.name for p in shells}
    out = []
    for k, snap in enumerate(snaps):
        texts = snap_breps(dec.params.shell, snap.gap, dec.params.clearance, snap.frame)
        for name, text in texts.items():
            info = {"Shell": name_of[snap.cell], "Solid": name,
                    "Parts": f"{name_of[snap.cell]} {pieces[snap.piece].name}"}
            out.append((f"snap_{k:03d}_{name}", "Part::Feature", f"shell_snap_{k:03d}_{name}",
                        _shape_fill(text, info, CONNECTOR_COLOR, visible=False if name != "nub" else None)))
    return out


def _shells_and_pieces(fab) -> tuple[list, list]:
    return ([p for p, kind in zip(fab.parts, fab.kinds) if kind == "shell"],
            [p for p, kind in zip(fab.parts, fab.kinds) if kind == "junction"])


def build_children(packing, parts, found: Dict[str, object], build_volume, first_x: float,
                   gap: float, prefix: str) -> list:
    """Child specs of the builds: one group per build, holding an ``App::Link`` to each part in
    it (``found``: part name -> its Mesh feature) placed by the packing; build ``k`` is shifted
    along x to ``first_x + gap + k (x + gap)``, so that builds stand side by side."""
    import numpy as np

    bx = float(build_volume[0])
    out = []
    for k, build in enumerate(packing.builds):
        shift = np.eye(4)
        shift[0, 3] = first_x + gap + k * (bx + gap)
        copies = []
        for index, transform in build.placements:
            part = parts[index]
            placement = FreeCAD.Placement(_matrix(shift @ np.asarray(transform)))
            copies.append((part.name, "App::Link", f"b{k + 1}_{part.name}",
                           _link_fill(part, found, placement)))
        out.append(_group_spec(f"build_{k + 1}", f"build_{k + 1}", copies, f"{prefix}_b{k + 1}"))
    return out


def set_build_results(obj, fab) -> None:
    """The packing's results: ``BuildCount``, ``Density``, ``BuildDensities``."""
    bx, by, bz = fab.params.build_volume
    n_builds = len(fab.packing.builds)
    total = float(sum(p.volume for p in fab.parts))
    obj.BuildCount = n_builds
    obj.Density = total / (n_builds * bx * by * bz) if n_builds else 0.0
    obj.BuildDensities = [float(b.density) for b in fab.packing.builds]


def publish(obj, fab, seconds: float) -> None:
    """Write a fabrication's parts, cut planes, connectors and builds (children) and results
    (properties) into ``obj``."""
    import numpy as np

    prefix = obj.Name
    dec = fab.decomposition
    found: Dict[str, object] = {}  # part name -> its Mesh feature, for the builds' links
    first_x = float(np.max(dec.layout.vertices[:, 0]))
    groups = [
        _group_spec("parts", "Parts", part_children(fab.parts, fab.labels, fab.kinds, found), f"{prefix}_p"),
        _group_spec("cuts", "CutPlanes", cut_plane_children(fab.cuts, fab.cut_half_width, dec.params.depth),
                    f"{prefix}_c"),
        _group_spec("connectors", "Connectors", connector_children(fab.cuts, fab.params.connector)
                    + shell_snap_children(dec, fab.shell_snaps, *_shells_and_pieces(fab)), f"{prefix}_k"),
        _group_spec("builds", "Builds", build_children(fab.packing, fab.parts, found, fab.params.build_volume,
                                                       first_x, mm(obj.BuildOffset), prefix), f"{prefix}_b"),
    ]
    sync_children(obj, groups, prefix)

    report = report_of(fab)
    obj.PartCount = len(fab.parts)
    obj.ShellCount = fab.kinds.count("shell")
    obj.JunctionCount = fab.kinds.count("junction")
    obj.CutCount = sum(1 for rec in fab.cuts if rec.plane.enabled)
    obj.ConnectorsJoined = report["connectors_joined"]
    set_build_results(obj, fab)
    obj.Report = json.dumps(report, default=float)
    obj.Seconds = float(seconds)
    obj.Status = ok_status(obj) + f", in {seconds:.1f} s"


def _then_color(fill, rgb):
    def run(child) -> None:
        fill(child)
        set_color(child, rgb)

    return run


def _remembered(fill, found: Dict[str, object], name: str):
    """``fill``, which also records the filled child in ``found[name]``."""
    def run(child) -> None:
        fill(child)
        found[name] = child

    return run


def _link_fill(part, part_objects: Dict[str, object], placement):
    """A placed copy in a build: an ``App::Link`` to the part's Mesh feature (the mesh is stored
    once, in Parts), with the packing's placement and the part's info properties."""
    def run(child) -> None:
        target = part_objects[part.name]
        if child.LinkedObject is not target:
            child.LinkedObject = target
        child.LinkPlacement = placement
        set_info(child, PartName=str(part.name), PartCell=int(part.cell), PartVolume=float(part.volume))

    return run


def placed_mesh(copy):
    """The mesh of a build's placed copy (``App::Link``) in document coordinates."""
    mesh = copy.LinkedObject.Mesh.copy()
    mesh.transform(copy.LinkPlacement.toMatrix())
    return mesh


def export(obj, folder: str) -> dict:
    """Write the fabrication as ``tessera fabricate`` does (parts/*.stl, builds/*.3mf,
    parts.csv, parts.json, assembly.md, cuts.json, report.json, previews) into ``folder``;
    returns the report. Computes the fabrication first when it is not cached (after reopening
    a document, or when the inputs changed since the last recompute)."""
    from core.output.fabfiles import write_fabrication

    fab = obj.Proxy.core(obj)
    return write_fabrication(fab, folder)


def is_fabrication(obj) -> bool:
    return proxy_of(obj, TYPE) is not None


__all__ = ["TYPE", "Fabrication", "PROPERTIES", "CUT_MODES", "cut_choice", "fabricate_params", "export",
           "is_fabrication", "report_of", "connector_frames", "cut_slab_brep", "placed_mesh"]
