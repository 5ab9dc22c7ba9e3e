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

def _parameter_error(message: str):
    from core.errors import ParameterError

    return ParameterError(message)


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
    if FreeCAD.GuiUp:
        from freecad_workbench.gui.view_tessellation import ViewProviderTessellation

        ViewProviderTessellation(obj.ViewObject)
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
    """The ``core.editor.TessellationEditor`` of a computed Tessellation object (shared, cached:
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


__all__ = ["make_tessellation", "apply_edits", "tessellation_editor", "is_tessellation",
           "find_tessellations"]
