"""Tessera's headless FreeCAD API: make document objects, edit them. Works in ``freecadcmd``,
macros and plain Python (with :func:`freecad_workbench.freecad_import.import_freecad`).

Example (``freecadcmd script.py``)::

    import FreeCAD, Mesh
    from freecad_workbench import api

    doc = FreeCAD.newDocument("Demo")
    spot = doc.addObject("Mesh::Feature", "Spot")
    spot.Mesh = Mesh.Mesh("spot.obj")
    tess = api.make_tessellation(doc, spot, cells=20, backend="numpy")
    doc.recompute()
    print(tess.Status, tess.CellCount, len(tess.Labels))
    api.apply_edits(tess, [{"op": "insert", "vertex": 123}])
    dec = api.make_decomposition(tess, shell=1.0)       # skeleton + one shell per cell
    fab = api.make_fabrication(dec, connector="snap")  # cuts, connectors, labels, builds
    doc.recompute()
    api.export_fabrication(fab, "/tmp/demo_parts")
    doc.saveAs("/tmp/demo.FCStd")

View providers are attached only when ``FreeCAD.GuiUp``, so documents made here open in the GUI
and documents saved in the GUI reopen here.
"""

from __future__ import annotations

import json
import os
from typing import List, Union

import FreeCAD

from freecad_workbench.features import tessellation as _tess
from freecad_workbench.features import views

def _parameter_error(message: str):
    from core.errors import ParameterError

    return ParameterError(message)


def _checked(make):
    """Run ``make()`` (an engine parameter check); its errors name the API's arguments
    (``border``, ``build_volume``) instead of the command line's options (``--border``)."""
    import re

    from core.errors import ParameterError

    try:
        return make()
    except ParameterError as exc:
        text = re.sub(r"--([a-z][a-z-]*)", lambda m: m.group(1).replace("-", "_"), str(exc))
        raise ParameterError(text) from exc


def _check_int(name: str, value, minimum: int):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _parameter_error(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value > 2**31 - 1:
        raise _parameter_error(f"{name} must be below 2**31, got {value!r}")


def _check_choice(name: str, value, choices):
    if value not in choices:
        raise _parameter_error(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def make_tessellation(doc, source, cells: int = 50, placement: str = "random", seed: int = 0,
                      lloyd_iters: int = 5, backend: str = "auto", name: str = "Tessellation"):
    """Add a Tessellation object to ``doc`` (not yet computed: call ``doc.recompute()``).

    doc : a FreeCAD document (``None``: the active one)
    source : a mesh object of ``doc`` (a ``Mesh::Feature`` or anything with a ``Mesh``
        property), a ``Mesh.Mesh`` (added to ``doc`` as a Mesh feature first), or the path of a
        mesh file (OBJ, STL, PLY, OFF, 3MF, in mm), kept in ``SourceFile``
    cells, placement, seed, lloyd_iters, backend : as for ``tessera tessellate``
        (placement ``random``, ``voxel`` or ``lloyd``; backend ``auto``, ``opencl`` or
        ``numpy``); stored as ``Cells``, ``SeedPlacement``, ``Seed``, ``LloydIterations``,
        ``Backend``
    name : the object's internal name (FreeCAD makes it unique)

    Returns the new ``Mesh::FeaturePython`` object. Raises ``core.errors.ParameterError`` for a
    bad argument (nothing is added then). Errors while growing (on recompute) do not raise:
    they go to the object's ``Status`` and one line in the Report view.
    """
    doc = doc or FreeCAD.ActiveDocument
    if doc is None:
        raise _parameter_error("no document: pass one, or create one with FreeCAD.newDocument()")
    _check_int("cells", cells, 1)
    _check_int("seed", seed, 0)
    _check_int("lloyd_iters", lloyd_iters, 0)
    _check_choice("placement", placement, _tess.PLACEMENTS)
    _check_choice("backend", backend, _tess.BACKENDS)

    link, path = None, None
    if isinstance(source, (str, os.PathLike)):
        path = os.path.abspath(os.fspath(source))
        if not os.path.isfile(path):
            raise _parameter_error(f"{path}: no such mesh file")
    elif hasattr(source, "Topology") and hasattr(source, "CountFacets"):  # a Mesh.Mesh
        link = doc.addObject("Mesh::Feature", "TesseraSource")
        link.Mesh = source
    elif hasattr(source, "Mesh") and hasattr(source, "Document"):
        if source.Document.Name != doc.Name:
            raise _parameter_error(f"source {source.Label!r} belongs to document "
                                   f"{source.Document.Name!r}, not {doc.Name!r}")
        if not hasattr(source.Mesh, "Topology"):
            raise _parameter_error(f"source {source.Label!r} has a Mesh property that is not a "
                                   "mesh")
        link = source
    else:
        raise _parameter_error("source must be a mesh object, a Mesh.Mesh or a mesh file path, "
                               f"got {type(source).__name__}; a Part shape must be meshed first "
                               "(MeshPart.meshFromShape)")

    obj = doc.addObject("Mesh::FeaturePython", name)
    _tess.Tessellation(obj)
    if link is not None:
        obj.Source = link
    else:
        obj.SourceFile = path
    obj.Cells = cells
    obj.SeedPlacement = placement
    obj.Seed = seed
    obj.LloydIterations = lloyd_iters
    obj.Backend = backend
    views.attach(obj, "tessellation")
    return obj


def _tessellation(obj):
    if not _tess.is_tessellation(obj):
        label = getattr(obj, "Label", repr(obj))
        raise _parameter_error(f"{label} is not a Tessera tessellation")
    return obj


def apply_edits(obj, ops: Union[List[dict], dict, str]) -> List[dict]:
    """Apply editor ops to a computed Tessellation object and keep them in the document.

    ops : a list of edits as ``tessera edit`` takes them (``{"op": "insert", "vertex": 123}``,
        ``{"op": "remove", "cell": 4}``, ``{"op": "merge", "cells": [1, 2]}``, ...; see the
        README), one such dict, or the same as a JSON string
    Each edit regrows only its active area. Afterwards ``Labels``, ``CellIds``, ``Seeds``,
    ``CellCount``, ``Adjacency``, ``FaceColors``, ``TessFile`` and ``EditHistory`` hold the
    edited state (no recompute needed; it would restore the same state).

    Returns one report per edit (``op``, ``ms``, ``active_vertices``, ``active_cells``,
    ``cells_after``). Raises ``core.errors.TesseraError`` naming the failing edit's index; then
    none of the edits is kept, and the error is also in ``Status`` and the Report view.
    """
    _tessellation(obj)
    if isinstance(ops, str):
        try:
            ops = json.loads(ops)
        except json.JSONDecodeError as exc:
            raise _parameter_error(f"edits are not valid JSON ({exc})") from exc
    if isinstance(ops, dict):
        ops = ops["ops"] if isinstance(ops.get("ops"), list) else [ops]
    return _tess.apply_edits(obj, ops)


def tessellation_editor(obj):
    """The ``core.editing.editor.TessellationEditor`` of a computed Tessellation object (shared, cached:
    change it only through :func:`apply_edits`). For later stages and scripts that need the
    fields, e.g. ``tessellation_editor(obj).to_tessellation()``."""
    return _tessellation(obj).Proxy.editor(obj)


def is_tessellation(obj) -> bool:
    """True for a Tessera Tessellation object."""
    return _tess.is_tessellation(obj)


def find_tessellations(doc=None) -> list:
    """The Tessellation objects of ``doc`` (default: the active document)."""
    doc = doc or FreeCAD.ActiveDocument
    return [o for o in (doc.Objects if doc else []) if _tess.is_tessellation(o)]


# --------------------------------------------------------------------------- decomposition


def make_decomposition(tessellation_obj, border: float = 4.0, shell: float = 1.0, steps: int = 2,
                       rise: float = 1.0, inlay: float = 1.5, clearance: float = 0.4,
                       mould: bool = False, name: str = "Decomposition"):
    """Add a Decomposition of a Tessellation object to its document (not yet computed: call
    ``doc.recompute()``).

    tessellation_obj : a Tessera Tessellation (it links to it: a change of the cells marks the
        decomposition for recompute)
    border, shell, rise, inlay, clearance : mm, as for ``tessera decompose`` (``Border``,
        ``Shell``, ``Rise``, ``Inlay``, ``Clearance``); steps : staircase steps (``Steps``);
        mould : the mould-like variant without steps (``Mould``)
    name : the object's internal name (FreeCAD makes it unique)

    Returns the new ``App::DocumentObjectGroupPython``; after a recompute its ``Group`` holds
    the parts (``skeleton``, ``shell_000``, ... as ``Mesh::Feature``) and its read-only
    properties the volumes (``TotalVolume``, ``ShellVolume``, ``SkeletonVolume``,
    ``SolidSkinVolume``, mm^3) and the engine's ``Report`` (JSON). Raises
    ``core.errors.ParameterError`` for a bad argument (nothing is added then); errors while
    decomposing go to ``Status`` and the Report view. The tessellation is hidden.
    """
    from core.decomposition.parts import DecomposeParams

    from freecad_workbench.features import decomposition as _dec

    _tessellation(tessellation_obj)
    _check_int("steps", steps, 0)
    _checked(lambda: DecomposeParams(border=border, shell=shell, steps=steps, rise=rise,
                                     inlay=inlay, clearance=clearance, mould=bool(mould)))
    doc = tessellation_obj.Document
    obj = doc.addObject("App::DocumentObjectGroupPython", name)
    _dec.Decomposition(obj)
    obj.Tessellation = tessellation_obj
    obj.Border, obj.Shell, obj.Steps = float(border), float(shell), int(steps)
    obj.Rise, obj.Inlay, obj.Clearance = float(rise), float(inlay), float(clearance)
    obj.Mould = bool(mould)
    tessellation_obj.Visibility = False
    _stage_view(obj)
    return obj


def _stage_view(obj) -> None:
    """The stage's view provider (icon, delete with its parts), when the GUI is up."""
    views.attach(obj, "stage")


def is_decomposition(obj) -> bool:
    """True for a Tessera Decomposition object."""
    from freecad_workbench.features.decomposition import is_decomposition as _is

    return _is(obj)


def decomposition(obj):
    """The engine's ``core.decomposition.decompose.Decomposition`` of a Decomposition object (cached; computed
    now after reopening a document). Raises ``core.errors.TesseraError`` if it cannot be made."""
    if not is_decomposition(obj):
        raise _parameter_error(f"{getattr(obj, 'Label', repr(obj))} is not a Tessera "
                               "decomposition")
    return obj.Proxy.core(obj)


# --------------------------------------------------------------------------- fabrication


def make_fabrication(decomposition_obj, build_volume=(380.0, 284.0, 380.0), cuts: str = "all",
                     connector: str = "snap", spacing: float = 3.0, labels: bool = True,
                     name: str = "Fabrication"):
    """Add a Fabrication of a Decomposition object to its document (not yet computed: call
    ``doc.recompute()``).

    decomposition_obj : a Tessera Decomposition (linked, like the decomposition's tessellation)
    build_volume : x, y, z mm (``BuildVolume``); cuts : ``all``, ``fit`` or the path of a cuts
        file (``Cuts`` all/fit/file and ``CutsFile``); connector : ``bolt:M3``, ``snap``,
        ``pin``, ``none``, ... (``Connector``); spacing : mm between packed parts
        (``Spacing``); labels : deboss the numbers (``Labels``), as for ``tessera fabricate``
    name : the object's internal name

    Returns the new ``App::DocumentObjectGroupPython``; after a recompute its ``Group`` holds
    the groups ``Parts`` (one ``Mesh::Feature`` per part, labelled by name), ``CutPlanes`` and
    ``Connectors`` (``Part::Feature`` solids) and ``Builds`` (placed copies per build), and its
    read-only properties ``PartCount``, ``BuildCount``, ``Density``, ``Report`` (JSON), ...
    Raises ``core.errors.ParameterError`` for a bad argument (nothing is added then). The
    decomposition's parts are hidden.
    """
    from core.fabrication.fabricate import FabricateParams

    from freecad_workbench.features import fabrication as _fab

    if not is_decomposition(decomposition_obj):
        raise _parameter_error(f"{getattr(decomposition_obj, 'Label', repr(decomposition_obj))} "
                               "is not a Tessera decomposition")
    volume = _volume(build_volume)
    cuts = _cuts_choice(cuts)
    _checked(lambda: FabricateParams(build_volume=volume, cuts=cuts, connector=connector,
                                     spacing=spacing, labels=bool(labels)))
    doc = decomposition_obj.Document
    obj = doc.addObject("App::DocumentObjectGroupPython", name)
    _fab.Fabrication(obj)
    obj.Decomposition = decomposition_obj
    obj.BuildVolume = FreeCAD.Vector(*volume)
    _set_cuts(obj, cuts)
    obj.Connector = str(connector)
    obj.Spacing = float(spacing)
    obj.Labels = bool(labels)
    for child in decomposition_obj.Group:
        child.Visibility = False
    _stage_view(obj)
    return obj


def _volume(build_volume) -> tuple:
    try:
        volume = tuple(float(v) for v in build_volume)
    except (TypeError, ValueError):
        raise _parameter_error(f"build_volume must be three sizes in mm, got {build_volume!r}")
    return volume


def _cuts_choice(cuts) -> str:
    """'all', 'fit' or the absolute path of an existing cuts file."""
    cuts = os.fspath(cuts) if isinstance(cuts, os.PathLike) else cuts
    if not isinstance(cuts, str) or not cuts:
        raise _parameter_error(f"cuts must be 'all', 'fit' or a cuts file path, got {cuts!r}")
    if cuts not in ("all", "fit"):
        cuts = os.path.abspath(cuts)
        if not os.path.isfile(cuts):
            raise _parameter_error(f"cuts: {cuts} is not 'all', 'fit' or an existing cuts file")
    return cuts


def _set_cuts(obj, cuts: str) -> None:
    if cuts in ("all", "fit"):
        obj.Cuts = cuts
    else:
        obj.Cuts = "file"
        obj.CutsFile = cuts


# --------------------------------------------------------------------------- stage by stage


def _stage(upstream_obj, type_name: str, upstream_kind: str, name: str, **values):
    """Add a fabrication stage feature linked to ``upstream_obj`` and set its properties."""
    from freecad_workbench.features import stages as _stages

    cls = _stages.STAGES[type_name]
    ok = is_decomposition(upstream_obj) if cls.LINK == "Decomposition" else \
        _stages.is_stage(upstream_obj, cls.UPSTREAM[0])
    if not ok:
        raise _parameter_error(f"{getattr(upstream_obj, 'Label', repr(upstream_obj))} is not a Tessera "
                               f"{upstream_kind}")
    obj = upstream_obj.Document.addObject("App::DocumentObjectGroupPython", name)
    cls(obj)
    setattr(obj, cls.LINK, upstream_obj)
    for prop, value in values.items():
        setattr(obj, prop, value)
    for child in upstream_obj.Group:  # the upstream's results are shown by this stage now
        child.Visibility = False
    _stage_view(obj)
    return obj


def make_cuts(decomposition_obj, cuts: str = "all", build_volume=(380.0, 284.0, 380.0), adjustments=(),
              name: str = "Cuts"):
    """Add the first fabrication stage: cut planes across the skeleton's arms of a Decomposition
    (not yet computed: ``doc.recompute()``).

    cuts : ``all``, ``fit`` (as few as fit ``build_volume``, x, y, z mm) or a cuts file path
    adjustments : cuts moved by hand, ``"A-B offset tilt on|off"`` lines (``CutAdjustments``;
        see :func:`adjust_cut`)

    Returns an ``App::DocumentObjectGroupPython`` (``CutCount``, ``PieceCount``, the cut slabs
    as children). Raises ``core.errors.ParameterError`` for a bad argument (nothing added).
    """
    from core.fabrication.fabricate import FabricateParams

    from freecad_workbench.features.fabrication import parse_adjustment

    volume = _volume(build_volume)
    cuts = _cuts_choice(cuts)
    lines = [str(line) for line in adjustments]
    adjust = tuple(parse_adjustment(line) for line in lines if line.strip())
    _checked(lambda: FabricateParams(build_volume=volume, cuts=cuts, adjust=adjust))
    obj = _stage(decomposition_obj, "Tessera::Cuts", "decomposition", name,
                 BuildVolume=FreeCAD.Vector(*volume), CutAdjustments=lines)
    _set_cuts(obj, cuts)
    return obj


def make_connectors(cuts_obj, connector: str = "snap", name: str = "Connectors"):
    """Add the connector stage after a Cuts object: ``connector`` (``snap``, ``bolt:M3``,
    ``pin``, ``none``, ...) joined across every enabled cut (``ConnectorsJoined``; the
    connector solids as children)."""
    from core.fabrication.connectors import parse_connector

    _checked(lambda: parse_connector(str(connector)))
    return _stage(cuts_obj, "Tessera::Connectors", "cuts object (api.make_cuts)", name, Connector=str(connector))


def make_labels(connectors_obj, labels: bool = True, label_height: float = 4.0, name: str = "Labels"):
    """Add the numbering stage after a Connectors object: shells in the Fiedler order, skeleton
    pieces by the shells they border, numbers ``label_height`` mm high debossed when ``labels``.
    Its children are the finished parts (``Mesh::Feature``)."""
    from core.fabrication.fabricate import FabricateParams

    _checked(lambda: FabricateParams(labels=bool(labels), label_height=float(label_height)))
    return _stage(connectors_obj, "Tessera::Labels", "connectors object (api.make_connectors)", name,
                  Labels=bool(labels), LabelHeight=float(label_height))


def make_build(labels_obj, build_volume=(380.0, 284.0, 380.0), spacing: float = 3.0, name: str = "Build"):
    """Add the packing stage after a Labels object: the parts packed into builds of
    ``build_volume`` (x, y, z mm) ``spacing`` mm apart; children: one group per build of
    ``App::Link`` copies. Its engine result is the whole fabrication (:func:`fabrication`,
    :func:`export_fabrication`)."""
    from core.fabrication.fabricate import FabricateParams

    volume = _volume(build_volume)
    _checked(lambda: FabricateParams(build_volume=volume, spacing=spacing))
    return _stage(labels_obj, "Tessera::Build", "labels object (api.make_labels)", name,
                  BuildVolume=FreeCAD.Vector(*volume), Spacing=float(spacing))


def is_fabrication(obj) -> bool:
    """True for a Tessera Fabrication object."""
    from freecad_workbench.features.fabrication import is_fabrication as _is

    return _is(obj)


def fabrication(obj):
    """The engine's ``core.fabrication.fabricate.Fabrication`` of a Fabrication object (cached; computed now
    after reopening a document). Raises ``core.errors.TesseraError`` if it cannot be made."""
    if not _exportable(obj):
        raise _parameter_error(f"{getattr(obj, 'Label', repr(obj))} is not a Tessera fabrication or build")
    return obj.Proxy.core(obj)


def _exportable(obj) -> bool:
    """A Fabrication or a Build: their engine result is a whole ``core.fabrication.fabricate.Fabrication``."""
    from freecad_workbench.features.stages import is_stage

    return is_fabrication(obj) or is_stage(obj, "Tessera::Build")


def export_fabrication(fab_obj, folder) -> dict:
    """Write what ``tessera fabricate`` writes into ``folder``: ``parts/*.stl``,
    ``builds/build_K.3mf``, ``parts.csv``, ``parts.json``, ``assembly.md``, ``cuts.json``,
    ``report.json`` and previews (``core.output.fabfiles.write_fabrication``). Returns the report.

    Uses the fabrication cached by the last recompute; after reopening a document (or when the
    inputs changed since) it decomposes and fabricates again first. Raises
    ``core.errors.TesseraError`` when that fails (the message is also in the Report view).
    """
    from freecad_workbench.features import fabrication as _fab

    if not _exportable(fab_obj):
        raise _parameter_error(f"{getattr(fab_obj, 'Label', repr(fab_obj))} is not a Tessera "
                               "fabrication or build")
    folder = os.path.abspath(os.fspath(folder))
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise _parameter_error(f"{folder}: exists and is not a folder; give a folder for the parts")
    try:
        return _fab.export(fab_obj, folder)
    except Exception as exc:
        from core.errors import TesseraError

        if isinstance(exc, TesseraError):
            from freecad_workbench.features.base import one_line

            FreeCAD.Console.PrintError(f"Tessera: {fab_obj.Label}: export failed: "
                                       f"{one_line(str(exc))}\n")
        raise


def find_decompositions(doc=None) -> list:
    """The Decomposition objects of ``doc`` (default: the active document)."""
    doc = doc or FreeCAD.ActiveDocument
    return [o for o in (doc.Objects if doc else []) if is_decomposition(o)]


def find_fabrications(doc=None) -> list:
    """The Fabrication objects of ``doc`` (default: the active document)."""
    doc = doc or FreeCAD.ActiveDocument
    return [o for o in (doc.Objects if doc else []) if is_fabrication(o)]


def remove(obj) -> List[str]:
    """Delete a Tessera feature with everything it generated (parts, cut planes, connectors,
    builds) and the Tessera features made from it (a Fabrication of a deleted Decomposition could
    not compute); objects the user put into its groups, and a Tessellation's source mesh (shown
    again), stay. Returns the labels of the features removed. The GUI's Delete does the same
    for the generated children."""
    from freecad_workbench.features.decomposition import remove_tree

    from freecad_workbench.features.stages import is_stage

    def tessera(o) -> bool:
        return (is_tessellation(o) or is_decomposition(o) or is_fabrication(o) or is_stage(o) or is_paths(o)
                or is_partition(o))

    if not tessera(obj):
        raise _parameter_error(f"{getattr(obj, 'Label', repr(obj))} is not a Tessera feature")
    removed: List[str] = []
    for user in list(obj.InList):
        linked = [getattr(user, p, None) for p in ("Tessellation", "Decomposition", "Cuts", "Connectors", "Labels",
                                                   "Source")]
        if user.Name != obj.Name and tessera(user) and obj in linked:
            removed += remove(user)
    source = getattr(obj, "Source", None) if is_tessellation(obj) or is_partition(obj) else None
    removed.append(obj.Label)
    remove_tree(obj)
    if source is not None:
        source.Visibility = True
    return removed


__all__ = ["remove", "adjust_cut", "make_cuts", "make_connectors", "make_labels", "make_build", "make_tessellation", "apply_edits", "tessellation_editor", "is_tessellation",
           "find_tessellations", "make_decomposition", "is_decomposition", "decomposition",
           "find_decompositions", "make_fabrication", "is_fabrication", "fabrication",
           "export_fabrication", "find_fabrications"]


def adjust_cut(fab_obj, cells, offset: float = 0.0, tilt: float = 0.0, enabled: bool = True) -> None:
    """Move the cut across the arm between ``cells`` (two cell indices) by ``offset`` mm along it,
    tilt it ``tilt`` degrees about the surface normal, or switch it off; the fabrication and its
    parts recompute. The adjustment is kept in the ``CutAdjustments`` property of ``fab_obj``
    (a Fabrication or a Cuts object)."""
    if "CutAdjustments" not in getattr(fab_obj, "PropertiesList", ()):
        raise _parameter_error(f"{getattr(fab_obj, 'Label', repr(fab_obj))} is not a Tessera fabrication or cuts "
                               "object")
    from freecad_workbench.features.fabrication import format_adjustment, parse_adjustment

    line = format_adjustment(cells, offset, tilt, enabled)
    key = parse_adjustment(line)["cells"]
    lines = [x for x in fab_obj.CutAdjustments if x.strip() and parse_adjustment(x)["cells"] != key]
    fab_obj.CutAdjustments = lines + [line]
    fab_obj.Document.recompute()


# --------------------------------------------------------------------------- analysis (FEM)


def make_analysis(decomposition_obj, fix_below=None, load: float = 10.0, at=None, radius: float = 10.0,
                  direction=(0.0, 0.0, -1.0), element_size: float = 2.5, skin=None, workdir=None,
                  name: str = "Analysis"):
    """Solve a Decomposition's parts (shells bonded to the skeleton) or, with ``skin`` (mm), a
    solid skin of its model, and add a standard FreeCAD FEM Analysis around the result: solver
    (``WorkingDir`` = ``workdir``, default a new temporary folder, holding Tessera's
    ``analysis.inp``/``.frd``), PA12 material, the C3D10 FEM mesh, fixed and force constraints on
    Part solids of the meshed bodies, and the results (``Tessera_Results``). Solved now, not on
    recompute.

    fix_below : mm, every node at z <= it is held (None: 1 mm above the lowest point);
    load : N; at : (x, y, z) mm on the surface (None: the highest point); radius : mm of the
    loaded patch; direction : of the force; element_size : mm of the tetrahedra.

    Returns the ``Fem::FemAnalysis``; its ``Status``, ``Report`` (JSON: the result, what FreeCAD's
    own re-run reproduces), ``MaxDisplacement`` (mm), ``MaxVonMises`` (MPa) say what came out.
    Raises ``core.errors.ParameterError`` / ``TesseraError`` (one line also in the Report view);
    then nothing is added.
    """
    from freecad_workbench.features import analysis as _analysis
    from freecad_workbench.features.base import one_line

    if not is_decomposition(decomposition_obj):
        raise _parameter_error(f"{getattr(decomposition_obj, 'Label', repr(decomposition_obj))} is not a "
                               "Tessera decomposition")
    try:
        direction = tuple(float(c) for c in direction)
        at = None if at is None else tuple(float(c) for c in at)
    except (TypeError, ValueError):
        raise _parameter_error("at and direction must be three numbers each") from None
    try:
        return _checked(lambda: _analysis.make(decomposition_obj, fix_below, load, at, radius, direction,
                                               element_size, skin, workdir, name))
    except Exception as exc:
        from core.errors import TesseraError

        if isinstance(exc, TesseraError):
            FreeCAD.Console.PrintError(f"Tessera: analysing {decomposition_obj.Label} failed: "
                                       f"{one_line(str(exc))}\n")
        raise


def solve_with_freecad(analysis_obj, folder=None):
    """Re-solve an analysis with FreeCAD's own CalculiX tools (``femtools.ccxtools``): FreeCAD
    writes the deck from the document's objects into ``folder`` (default
    ``<WorkingDir>/freecad``); returns its new ``Fem::FemResultObject``. Reproduces a single
    body (a skin); not the decomposition's bonded shells (see the analysis' Report)."""
    from freecad_workbench.features import analysis as _analysis

    if getattr(analysis_obj, "TypeId", "") != "Fem::FemAnalysis":
        raise _parameter_error(f"{getattr(analysis_obj, 'Label', repr(analysis_obj))} is not an FEM analysis")
    return _analysis.solve_with_freecad(analysis_obj, folder)


def is_analysis(obj) -> bool:
    """True for an FEM analysis made by :func:`make_analysis`."""
    from freecad_workbench.features.analysis import is_analysis as _is

    return _is(obj)


__all__ += ["make_analysis", "solve_with_freecad", "is_analysis"]


# --------------------------------------------------------------------------- paths (nonplanar print paths)


def _target_shapes(targets) -> list:
    """Part shapes of targets given as a list: each an [x, y, z] point or a list of them (a
    polyline), mm. Raises ParameterError."""
    import numpy as np
    import Part

    form = "a list of targets, each an [x, y, z] point or a list of such points (a polyline), in mm"
    if not isinstance(targets, (list, tuple)) or not targets:
        raise _parameter_error(f"targets must be None, a targets file or {form}; got {targets!r}")
    shapes = []
    for i, item in enumerate(targets):
        try:
            pts = np.asarray(item, dtype=np.float64)
        except (TypeError, ValueError):
            raise _parameter_error(f"targets[{i}] is not a point or a list of points; give {form}") from None
        pts = pts[None] if pts.ndim == 1 else pts
        if pts.ndim != 2 or pts.shape[1] != 3 or not len(pts) or not np.isfinite(pts).all():
            raise _parameter_error(f"targets[{i}] must be [x, y, z] numbers (mm) or a list of them; give {form}")
        vectors = [FreeCAD.Vector(*p) for p in pts.tolist()]
        shapes.append(Part.Vertex(vectors[0]) if len(vectors) == 1 else Part.makePolygon(vectors))
    return shapes


def make_paths(source, surface: str = "input", base: str = "auto", layer_height: float = 1.4,
               min_height: float = 0.6, max_height: float = 2.0, union: str = "min", radius=None,
               partition_saddles: bool = False, targets=None, name: str = "Paths"):
    """Add nonplanar print paths over a mesh object or a Decomposition (not yet computed: call
    ``doc.recompute()``), as ``tessera paths`` makes them.

    source : a mesh object (``Mesh::Feature``) or a Tessera Decomposition (linked: a change
        recomputes the paths)
    surface : ``input`` (the mesh, or the decomposed surface), ``shells`` (each shell's outer
        face) or ``skeleton-top`` (the skeleton's band); the last two need a Decomposition
    base : ``auto``, ``zmin`` or a JSON file; layer_height, min_height, max_height : mm;
        union : ``min``, ``smooth``, ``chamfer``, ``stairs``; radius : mm or None (the engine's
        default); partition_saddles : cut at the saddles into parts printed one after another
    targets : None (suggested by the engine), a targets JSON file, or a list of [x, y, z] points
        and polylines (lists of points), mm; they become objects in the ``Targets`` group,
        which the user may move: a recompute slices with them as they are then

    Returns the ``App::DocumentObjectGroupPython``; after a recompute its ``Layers`` group holds
    one Part compound of wires per layer, ``Targets`` the targets, and ``Status``,
    ``LayerCount``, ``PathLength``, ``LayerHeightMin/Mean/Max``, ``Warnings``, ``Report`` say
    what came out. Raises ``core.errors.ParameterError`` for a bad argument (nothing is added).
    """
    from core.paths.slicer import PathsOptions

    from freecad_workbench.features import paths as _paths
    from freecad_workbench.features.decomposition import sync_children

    dec = is_decomposition(source)
    if not dec and not (hasattr(source, "Document") and hasattr(getattr(source, "Mesh", None), "Topology")):
        raise _parameter_error(f"source must be a mesh object or a Tessera decomposition, got "
                               f"{getattr(source, 'Label', type(source).__name__)!r}")
    _check_choice("surface", surface, _paths.SURFACES)
    if surface != "input" and not dec:
        raise _parameter_error(f"surface {surface!r} needs a Tessera decomposition as source; "
                               f"{source.Label} is a mesh (use surface='input')")
    if not isinstance(base, str) or not (base in ("auto", "zmin") or os.path.isfile(base)):
        raise _parameter_error(f"base must be 'auto', 'zmin' or an existing JSON file, got {base!r}")
    if radius is not None and not (isinstance(radius, (int, float)) and radius > 0):
        raise _parameter_error(f"radius must be None or a number of mm > 0, got {radius!r}")
    _checked(lambda: PathsOptions(base=base, layer_height=layer_height, min_height=min_height,
                                  max_height=max_height, union=union, radius=radius,
                                  partition_saddles=bool(partition_saddles)).check())
    targets_file, shapes = "", None
    if isinstance(targets, (str, os.PathLike)):
        targets_file = os.path.abspath(os.fspath(targets))
        if not os.path.isfile(targets_file):
            raise _parameter_error(f"targets: {targets_file} is not a file; give a targets JSON file or a list "
                                   "of points")
    elif targets is not None:
        if surface == "shells":
            raise _parameter_error("targets with surface 'shells': each shell is sliced on its own; leave targets out "
                                   "(each shell's are suggested, then movable) or slice surface 'input'")
        shapes = _target_shapes(targets)
    doc = source.Document
    obj = doc.addObject("App::DocumentObjectGroupPython", name)
    _paths.Paths(obj)
    obj.Source = source
    obj.Surface = surface
    obj.Base = base
    obj.LayerHeight, obj.MinHeight, obj.MaxHeight = float(layer_height), float(min_height), float(max_height)
    obj.Union = union
    obj.Radius = float(radius or 0.0)
    obj.PartitionSaddles = bool(partition_saddles)
    obj.TargetsFile = targets_file
    if shapes:
        given = {("input" if surface == "input" else "skeleton_top"): shapes}
        sync_children(obj, [_paths.publish_targets(obj, [], given)], obj.Name)
    _stage_view(obj)
    return obj


def is_paths(obj) -> bool:
    """True for a Tessera Paths object."""
    from freecad_workbench.features.paths import is_paths as _is

    return _is(obj)


def paths_results(obj) -> list:
    """The engine's ``(core.paths.sources.PathSurface, core.paths.slicer.PathsResult)`` pairs of
    a Paths object, one per surface (cached; sliced now after reopening a document)."""
    if not is_paths(obj):
        raise _parameter_error(f"{getattr(obj, 'Label', repr(obj))} is not a Tessera paths object")
    return obj.Proxy.core(obj)


__all__ += ["make_paths", "is_paths", "paths_results"]


def is_partition(obj) -> bool:
    """True for a Tessera Partition object."""
    try:
        from freecad_workbench.features.partition import is_partition as _is
    except ImportError:
        return False
    return _is(obj)


# --------------------------------------------------------------------------- partition (support-free parts)


def make_partition(mesh_obj, overhang: float = 45.0, build_volume=None, runs: int = 200, seed: int = 0,
                   connector: str = "none", name: str = "Partition"):
    """Add a support-free partition of a closed mesh object (not yet computed: call
    ``doc.recompute()``), as ``tessera partition`` makes it.

    mesh_obj : a closed mesh object (``Mesh::Feature``; linked, and hidden)
    overhang : degrees (0 < overhang < 90); build_volume : None or x, y, z mm every part must fit;
    runs, seed : the Monte Carlo runs of the skeleton decomposition and their seed; connector :
    ``none``, ``pin``, ``snap``, ``bolt:M3``, ... across each cut

    Returns the ``App::DocumentObjectGroupPython``; after a recompute its groups hold the parts
    (``Parts``: Part solids in model position, each with ``PrintDirection``, ``SupportArea``,
    ``PartVolume``), the cut planes (``CutPlanes``: a ``Part::Plane`` per cut; move one and
    recompute, and the model is cut again along the planes as they are) and an arrow per part
    (``PrintDirections``). Raises ``core.errors.ParameterError`` for a bad argument (nothing is
    added); errors while partitioning go to ``Status`` and the Report view.
    """
    from core.partition.params import PartitionParams

    from freecad_workbench.features import partition as _part

    if not (hasattr(mesh_obj, "Document") and hasattr(getattr(mesh_obj, "Mesh", None), "Topology")):
        label = getattr(mesh_obj, "Label", type(mesh_obj).__name__)
        raise _parameter_error(f"mesh_obj must be a mesh object, got {label!r}; a Part shape must be meshed first "
                               "(MeshPart.meshFromShape)")
    _check_int("runs", runs, 1)
    _check_int("seed", seed, 0)
    volume = None if build_volume is None else _volume(build_volume)
    params = _checked(lambda: PartitionParams(overhang=overhang, build_volume=volume, runs=runs, seed=seed,
                                              connector=str(connector)))
    obj = mesh_obj.Document.addObject("App::DocumentObjectGroupPython", name)
    _part.Partition(obj)
    obj.Source = mesh_obj
    obj.Overhang = float(overhang)
    obj.BuildVolume = FreeCAD.Vector(*(volume or (0.0, 0.0, 0.0)))
    obj.Runs, obj.Seed, obj.Connector = int(runs), int(seed), params.connector
    mesh_obj.Visibility = False
    _stage_view(obj)
    return obj


__all__ += ["make_partition", "is_partition"]
