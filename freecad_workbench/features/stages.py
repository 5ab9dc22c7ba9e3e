"""Fabrication stage by stage: Cuts -> Connectors -> Labels -> Build, one feature each.

The one-object :mod:`~freecad_workbench.features.fabrication` runs the whole fabrication at
once. These four features run the same engine stages (``core.fabrication.fabricate.cut_skeleton``,
``join_connectors``, ``label_parts``, ``pack_parts``) one per object, each linked to the one
before, so a change recomputes only from its stage on: a new ``Spacing`` repacks without cutting
again, a new ``Connector`` joins, numbers and packs again but keeps the cuts.

=============  ==============================  =================================================
Feature        Parameters                      Children (generated)
=============  ==============================  =================================================
Cuts           Decomposition (link), Cuts,     the slab of each enabled cut (``Part::Feature``,
               CutsFile, CutAdjustments,       cadquery BREP, ``CutFrame``)
               BuildVolume (for ``fit``)
Connectors     Cuts (link), Connector          the connector solids at each joined cut
Labels         Connectors (link), Labels,      the parts (``Mesh::Feature``), connectors joined
               LabelHeight                     and numbers debossed
Build          Labels (link), BuildVolume,     one group per build of ``App::Link`` copies of
               Spacing, BuildOffset            the Labels' parts, placed by the packing
=============  ==============================  =================================================

Each is an ``App::DocumentObjectGroupPython`` with a :class:`Stage` proxy (a ``CachedStage``:
an unchanged recompute does not run the engine; the engine's result is a run-time cache,
computed again on demand after reopening). A stage's parameters merge into its upstream's
(``params``), so the Build's ``core`` is a whole ``core.fabrication.fabricate.Fabrication`` (export it with
``api.export_fabrication``).

Do not rename this module or the classes: saved documents name them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from typing import Dict, Sequence

import FreeCAD

from freecad_workbench.features.base import HIDDEN, READ_ONLY, PropertySpec, proxy_of
from freecad_workbench.features.decomposition import CachedStage, StageProgress, file_digest, mm, sync_children
from freecad_workbench.features.fabrication import (
    CUT_MODES, _rename, build_children, connector_children, cut_choice, cut_plane_children, part_children,
    report_of, set_build_results, shell_snap_children,
)

_HASH_VERSION = 1
GROUP = "Fabrication"
RESULT_GROUP = "Fabrication Result"


def _results(*specs: PropertySpec) -> tuple:
    """Every stage's result properties (Status, Report, Seconds, Runs, InputHash) plus ``specs``."""
    return (
        PropertySpec("App::PropertyString", "Status", RESULT_GROUP, "Outcome of the last recompute", "",
                     mode=READ_ONLY, output=True),
    ) + specs + (
        PropertySpec("App::PropertyString", "Report", RESULT_GROUP, "What this stage made (JSON)", "",
                     mode=READ_ONLY, output=True),
        PropertySpec("App::PropertyFloat", "Seconds", RESULT_GROUP, "Time of the last run, s", 0.0,
                     mode=READ_ONLY, output=True),
        PropertySpec("App::PropertyInteger", "Runs", RESULT_GROUP, "How many times the engine ran (diagnostics)",
                     0, mode=HIDDEN, output=True),
        PropertySpec("App::PropertyString", "InputHash", RESULT_GROUP,
                     "Hash of the upstream results and parameters of the results", "", mode=HIDDEN, output=True),
    )


def _count(name: str, doc: str) -> PropertySpec:
    return PropertySpec("App::PropertyInteger", name, RESULT_GROUP, doc, 0, mode=READ_ONLY, output=True)


def _build_volume(doc: str) -> PropertySpec:
    return PropertySpec("App::PropertyVectorDistance", "BuildVolume", GROUP, doc, FreeCAD.Vector(380.0, 284.0, 380.0))


class Stage(CachedStage):
    """A fabrication stage: links to its upstream (``LINK``, a feature of ``UPSTREAM``), runs
    one engine stage on the upstream's result (``run``) and publishes it (``publish``)."""

    LINK = ""
    UPSTREAM: Sequence[str] = ()
    WHAT = ""  # for messages: "cutting", ...

    rename = staticmethod(_rename)

    def own_params(self, obj) -> dict:
        """This stage's fields of ``core.fabrication.fabricate.FabricateParams``."""
        return {}

    def params(self, obj):
        """The ``FabricateParams`` so far: the upstream's, with this stage's fields (checked)."""
        up = self.upstream(obj, check=False)
        return dataclasses.replace(up.Proxy.params(up), **self.own_params(obj))

    def upstream(self, obj, check: bool = True):
        """The linked upstream feature (raises TesseraError when missing, of another kind, not
        computed or failed)."""
        from core.errors import TesseraError

        up = getattr(obj, self.LINK)
        if up is None or proxy_of(up) is None or up.Proxy.Type not in self.UPSTREAM:
            kinds = " or ".join(t.split("::")[1] for t in self.UPSTREAM)
            raise TesseraError(f"no {kinds.lower()}: set {self.LINK} to a Tessera {kinds}")
        if check and not up.InputHash:
            raise TesseraError(f"{up.Label} has no results yet ({up.Status or 'not computed'}); recompute it first")
        if check and up.Status.startswith("error"):
            raise TesseraError(f"{up.Label} failed ({up.Status[7:]}); fix it first")
        return up

    def input_key(self, obj, current: bool) -> str:
        up = self.upstream(obj)
        up_key = up.Proxy.input_key(up, True) if current else up.InputHash
        own = self.own_params(obj)
        if own.get("cuts") not in (None, "all", "fit"):
            own["cuts"] = "file:" + file_digest(own["cuts"])
        payload = {"v": _HASH_VERSION, "type": self.Type, "up": up_key, "params": own, "extra": self.extra_key(obj)}
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()

    def extra_key(self, obj):
        """What else the published children depend on (e.g. the builds' offset in the view)."""
        return None

    def children_present(self, obj) -> bool:
        return any(getattr(c, "TesseraKey", None) for c in obj.Group) or self.expects_no_children(obj)

    def expects_no_children(self, obj) -> bool:
        return False

    def status_text(self, obj) -> str:
        return "ok"

    def compute(self, obj, key: str, publish_results: bool):
        from freecad_workbench.features.feedback import install_console_logging

        install_console_logging()
        params = self.params(obj)
        up = self.upstream(obj)
        upstream_result = up.Proxy.core(up)
        t0 = time.perf_counter()
        with StageProgress(f"Tessera: {self.WHAT} {up.Label}") as progress:
            progress(0.0, self.WHAT)
            result = self.run(upstream_result, params)
        obj.Runs = obj.Runs + 1
        self._core = (key, result)
        if publish_results:
            seconds = time.perf_counter() - t0
            self.publish(obj, result, params)
            obj.Seconds = float(seconds)
            obj.Status = self.status_text(obj) + f", in {seconds:.1f} s"
            obj.InputHash = key
            FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        return result

    def run(self, upstream_result, params):
        raise NotImplementedError

    def publish(self, obj, result, params) -> None:
        raise NotImplementedError


# --------------------------------------------------------------------------- Cuts


def _cuts_report(records) -> list:
    return [{"index": i, "cells": list(rec.plane.cells), "enabled": bool(rec.plane.enabled),
             "outcome": rec.connector or "cut"} for i, rec in enumerate(records)]


class Cuts(Stage):
    """Cut planes across the skeleton's arms and the skeleton split at them."""

    Type = "Tessera::Cuts"
    LINK = "Decomposition"
    UPSTREAM = ("Tessera::Decomposition",)
    WHAT = "cutting"
    TOGGLE = "Cuts"
    PROPERTIES = (
        PropertySpec("App::PropertyLink", "Decomposition", GROUP, "The Tessera Decomposition whose skeleton is cut"),
        PropertySpec("App::PropertyEnumeration", "Cuts", GROUP,
                     "Where to cut the skeleton: all arms, only as needed to fit BuildVolume (fit), or as in "
                     "CutsFile (file)", "all", CUT_MODES),
        PropertySpec("App::PropertyFile", "CutsFile", GROUP, "A cuts file (cuts.json of an export) when Cuts is 'file'"),
        PropertySpec("App::PropertyStringList", "CutAdjustments", GROUP,
                     "Cuts moved by hand, one per line: 'A-B offset tilt on|off' (the two cells of the arm, mm "
                     "along it, degrees about the surface normal), e.g. '3-7 2.5 10 on'"),
        _build_volume("The build volume every piece must fit when Cuts is 'fit' (x, y, z)"),
    ) + _results(_count("CutCount", "Number of enabled cuts"), _count("PieceCount", "Number of skeleton pieces"))

    def __init__(self, obj) -> None:
        super().__init__(obj)
        self.onChanged(obj, "Cuts")

    def onChanged(self, obj, prop: str) -> None:
        if prop == "Cuts" and "CutsFile" in obj.PropertiesList:
            obj.setEditorMode("CutsFile", 0 if obj.Cuts == "file" else READ_ONLY)

    def own_params(self, obj) -> dict:
        return cut_choice(obj)

    def params(self, obj):
        from core.fabrication.fabricate import FabricateParams

        return FabricateParams(**self.own_params(obj))

    def run(self, dec, params):
        from core.fabrication.fabricate import cut_skeleton

        return cut_skeleton(dec, params)

    def publish(self, obj, cut, params) -> None:
        dec = cut.decomposition
        sync_children(obj, cut_plane_children(cut.cuts, cut.cut_half_width, dec.params.depth), obj.Name)
        obj.CutCount = sum(1 for rec in cut.cuts if rec.plane.enabled)
        obj.PieceCount = len(cut.pieces)
        obj.Report = json.dumps({"cuts": _cuts_report(cut.cuts), "timings_s": cut.timings}, default=float)

    def expects_no_children(self, obj) -> bool:
        return obj.InputHash != "" and obj.CutCount == 0

    def status_text(self, obj) -> str:
        return f"ok: {obj.CutCount} cuts, {obj.PieceCount} skeleton pieces"


# --------------------------------------------------------------------------- Connectors


class Connectors(Stage):
    """The connector of ``Connector`` joined across every enabled cut."""

    Type = "Tessera::Connectors"
    LINK = "Cuts"
    UPSTREAM = ("Tessera::Cuts",)
    WHAT = "joining connectors on"
    PROPERTIES = (
        PropertySpec("App::PropertyLink", "Cuts", GROUP, "The Tessera Cuts whose pieces are joined"),
        PropertySpec("App::PropertyString", "Connector", GROUP,
                     "Connector at each cut: bolt:M3, bolt:M3:insert, snap, pin, pin:3:separate, none "
                     "(see core.fabrication.connectors)", "snap"),
    ) + _results(_count("CutCount", "Number of enabled cuts"),
                 _count("ConnectorsJoined", "Cuts whose connector was joined to both pieces"))

    def own_params(self, obj) -> dict:
        from core.fabrication.connectors import parse_connector

        connector = str(obj.Connector).strip()
        parse_connector(connector)
        return {"connector": connector}

    def run(self, cut, params):
        from core.fabrication.fabricate import join_connectors

        return join_connectors(cut, params)

    def publish(self, obj, connected, params) -> None:
        names = [p.name for p in connected.pieces]
        snaps = shell_snap_children(connected.decomposition, connected.shell_snaps, connected.shells or [],
                                    connected.pieces)
        sync_children(obj, connector_children(connected.cuts, params.connector, names) + snaps, obj.Name)
        obj.CutCount = sum(1 for rec in connected.cuts if rec.plane.enabled)
        obj.ConnectorsJoined = sum(1 for rec in connected.cuts if rec.connector == "joined")
        obj.Report = json.dumps({"cuts": _cuts_report(connected.cuts)}, default=float)

    def expects_no_children(self, obj) -> bool:
        return obj.InputHash != "" and obj.ConnectorsJoined == 0

    def status_text(self, obj) -> str:
        return f"ok: {obj.ConnectorsJoined} of {obj.CutCount} cuts joined"


# --------------------------------------------------------------------------- Labels


class Labels(Stage):
    """Shells and skeleton pieces numbered (Fiedler order), the numbers debossed."""

    Type = "Tessera::Labels"
    LINK = "Connectors"
    UPSTREAM = ("Tessera::Connectors",)
    WHAT = "numbering the parts of"
    PROPERTIES = (
        PropertySpec("App::PropertyLink", "Connectors", GROUP, "The Tessera Connectors whose parts are numbered"),
        PropertySpec("App::PropertyBool", "Labels", GROUP, "Deboss each part's number on its inner surface", True),
        PropertySpec("App::PropertyLength", "LabelHeight", GROUP, "Height of the debossed numbers (>= 3 mm)", 4.0),
    ) + _results(_count("PartCount", "Number of parts"), _count("ShellCount", "Number of shells"),
                 _count("JunctionCount", "Number of skeleton pieces (junctions)"))

    def own_params(self, obj) -> dict:
        return {"labels": bool(obj.Labels), "label_height": mm(obj.LabelHeight)}

    def run(self, connected, params):
        from core.fabrication.fabricate import label_parts

        return label_parts(connected, params)

    def publish(self, obj, labelled, params) -> None:
        sync_children(obj, part_children(labelled.parts, labelled.labels, labelled.kinds, {}), obj.Name)
        obj.PartCount = len(labelled.parts)
        obj.ShellCount = labelled.kinds.count("shell")
        obj.JunctionCount = labelled.kinds.count("junction")
        obj.Report = json.dumps({"labels": labelled.labels, "kinds": labelled.kinds,
                                 "neighbours": labelled.neighbours, "label_notes": labelled.label_notes,
                                 "assembly_wavefront": labelled.order_comparison}, default=float)

    def children_present(self, obj) -> bool:
        return sum(1 for c in obj.Group if getattr(c, "TesseraKey", None)) == obj.PartCount > 0

    def status_text(self, obj) -> str:
        return f"ok: {obj.ShellCount} shells + {obj.JunctionCount} junctions"


def part_objects(labels_obj) -> Dict[str, object]:
    """Part name -> its Mesh feature among a Labels object's children."""
    return {c.PartName: c for c in labels_obj.Group if "PartName" in c.PropertiesList}


# --------------------------------------------------------------------------- Build


class Build(Stage):
    """The parts packed into build volumes; placed copies (links) per build."""

    Type = "Tessera::Build"
    LINK = "Labels"
    UPSTREAM = ("Tessera::Labels",)
    WHAT = "packing the parts of"
    PROPERTIES = (
        PropertySpec("App::PropertyLink", "Labels", GROUP, "The Tessera Labels whose parts are packed"),
        _build_volume("Printer build volume x, y, z (default HP 5200: 380 x 284 x 380 mm)"),
        PropertySpec("App::PropertyLength", "Spacing", GROUP, "Gap between packed parts", 3.0),
        PropertySpec("App::PropertyLength", "BuildOffset", GROUP,
                     "Gap between the model and the first build, and between builds, in the 3D view (x)", 50.0),
    ) + _results(_count("PartCount", "Number of parts"), _count("BuildCount", "Number of builds"),
                 PropertySpec("App::PropertyFloat", "Density", RESULT_GROUP,
                              "Parts' volume / the builds' whole volume", 0.0, mode=READ_ONLY, output=True),
                 PropertySpec("App::PropertyFloatList", "BuildDensities", RESULT_GROUP,
                              "Density of each build (parts' volume / build volume)", mode=READ_ONLY, output=True))

    def own_params(self, obj) -> dict:
        v = obj.BuildVolume
        return {"build_volume": (v.x, v.y, v.z), "spacing": mm(obj.Spacing)}

    def extra_key(self, obj):
        return mm(obj.BuildOffset)

    def run(self, labelled, params):
        from core.fabrication.fabricate import pack_parts

        return pack_parts(labelled, params)

    def publish(self, obj, fab, params) -> None:
        import numpy as np

        labels_obj = self.upstream(obj)
        first_x = float(np.max(fab.decomposition.layout.vertices[:, 0]))
        sync_children(obj, build_children(fab.packing, fab.parts, part_objects(labels_obj), params.build_volume,
                                          first_x, mm(obj.BuildOffset), obj.Name), obj.Name)
        obj.PartCount = len(fab.parts)
        set_build_results(obj, fab)
        obj.Report = json.dumps(report_of(fab), default=float)

    def children_present(self, obj) -> bool:
        return sum(1 for c in obj.Group if getattr(c, "TesseraKey", None)) == obj.BuildCount > 0

    def status_text(self, obj) -> str:
        return (f"ok: {obj.PartCount} parts in {obj.BuildCount} build{'s' * (obj.BuildCount != 1)} "
                f"({100 * obj.Density:.1f}% dense)")


STAGES = {cls.Type: cls for cls in (Cuts, Connectors, Labels, Build)}


def is_stage(obj, type_name: str | None = None) -> bool:
    """True for a fabrication stage feature (of ``type_name``, e.g. ``"Tessera::Build"``)."""
    proxy = proxy_of(obj)
    return isinstance(proxy, Stage) and (type_name is None or proxy.Type == type_name)


__all__ = ["Stage", "Cuts", "Connectors", "Labels", "Build", "STAGES", "is_stage", "part_objects"]
