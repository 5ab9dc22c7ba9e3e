"""The Tessellation feature: cells grown on a source mesh, with their editing state.

A ``Mesh::FeaturePython`` whose proxy is :class:`Tessellation`. Its ``Mesh`` is the source mesh
as the engine uses it (cleaned and validated by ``core.mesh.intake``: for a clean mesh, the source's
points in the source's order), and its results are properties:

======================  ==========================================================================
``Labels``              cell id of each point of ``Mesh`` (stable ids: a removed cell's id is gone)
``CellIds``, ``Seeds``  the cell ids in order, and each cell's (first) seed point
``CellCount``           number of cells
``Adjacency``           neighbouring cell pairs, flat: ``[a0, b0, a1, b1, ...]``, ``a < b``
``FaceColors``          a colour per facet (neighbours differ); the view provider shows it
``TessFile``            the ``.tess`` editing state (fields, cells, edit history), kept inside the
                        ``.FCStd`` so that edits survive saving and reopening
``EditHistory``         the edits applied since the last growth, one JSON object each
``Status``              ``ok: ...``, ``restored: ...`` or ``error: ...`` (also in the Report view)
======================  ==========================================================================

``execute`` grows the cells only when the parameters or the source mesh changed: it compares a
hash of both with ``ParameterHash``. Otherwise (``touch()``, a document recompute) it republishes
the stored state from ``TessFile``, edits included, without regrowing. ``GrowthRuns`` counts full
growths, ``StateLoads`` reads of ``TessFile``. Growing anew discards the edits (with a warning).

Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from typing import Dict, List

import FreeCAD

from freecad_workbench.features.base import (
    HIDDEN, READ_ONLY, FeatureProxy, PropertySpec, one_line, rename_options, report_error, run_reporting,
)

TYPE = "Tessera::Tessellation"
GROUP = "Tessellation"
RESULT_GROUP = "Tessellation Result"

#: Mirrors of ``core.tessellation.seeds.PLACEMENTS``, ``core.fields.BACKENDS`` and
#: ``core.mesh.growth_mesh.GROWTH_MESHES`` (kept here so that adding the properties does not import
#: numpy; a test checks they agree).
PLACEMENTS = ("random", "voxel", "lloyd")
BACKENDS = ("auto", "opencl", "numpy")
GROWTH_MESHES = ("auto", "uniform", "input")

#: Version of the parameter hash's payload; bump it to make old documents regrow once.
_HASH_VERSION = 1

PROPERTIES = (
    PropertySpec("App::PropertyLink", "Source", GROUP,
                 "Mesh object to tessellate (wins over SourceFile)"),
    PropertySpec("App::PropertyFile", "SourceFile", GROUP,
                 "Mesh file to tessellate (OBJ, STL, PLY, OFF, 3MF; mm) when Source is empty"),
    PropertySpec("App::PropertyInteger", "Cells", GROUP, "Number of cells (>= 1)", 50),
    PropertySpec("App::PropertyEnumeration", "SeedPlacement", GROUP,
                 "Seed placement: random, voxel (even), lloyd (voxel, then Lloyd iterations)",
                 "random", PLACEMENTS),
    PropertySpec("App::PropertyInteger", "Seed", GROUP,
                 "Random seed of the 'random' placement (results are deterministic)", 0),
    PropertySpec("App::PropertyInteger", "LloydIterations", GROUP,
                 "Lloyd iterations of the 'lloyd' placement", 5),
    PropertySpec("App::PropertyEnumeration", "Backend", GROUP,
                 "Compute backend: auto (OpenCL if a device works, else numpy), opencl, numpy",
                 "auto", BACKENDS),
    PropertySpec("App::PropertyEnumeration", "GrowthMesh", GROUP,
                 "Where the fields grow: auto (a uniform remesh where the mesh's triangles are uneven), "
                 "uniform (always the remesh, cells carried back to this mesh), input (this mesh itself)",
                 "auto", GROWTH_MESHES),
    PropertySpec("App::PropertyString", "Status", RESULT_GROUP,
                 "Outcome of the last recompute or edit", "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "CellCount", RESULT_GROUP, "Number of cells", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyIntegerList", "Labels", RESULT_GROUP,
                 "Cell id of each mesh point", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyIntegerList", "CellIds", RESULT_GROUP,
                 "Cell ids, ascending (edits never reuse an id)", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyIntegerList", "Seeds", RESULT_GROUP,
                 "Seed point of each cell, in CellIds order", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyIntegerList", "Adjacency", RESULT_GROUP,
                 "Neighbouring cell pairs, flat: a0, b0, a1, b1, ...", mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyStringList", "EditHistory", RESULT_GROUP,
                 "Edits applied since the cells were last grown (JSON, one per line)",
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyString", "BackendUsed", RESULT_GROUP,
                 "Backend and device of the last growth", "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyString", "GrowthMeshUsed", RESULT_GROUP,
                 "Mesh the fields grew on in the last growth, and why", "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "GrowthSeconds", RESULT_GROUP,
                 "Time of the last growth (stepping only), s", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "GrowthRuns", RESULT_GROUP,
                 "How many times the cells were grown from scratch", 0, mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyFileIncluded", "TessFile", RESULT_GROUP,
                 "Editing state (.tess), stored inside the document", mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyColorList", "FaceColors", RESULT_GROUP,
                 "Colour of each facet (by its cell)", mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "ParameterHash", RESULT_GROUP,
                 "Hash of the parameters and source mesh of the stored state", "",
                 mode=HIDDEN, output=True),
    PropertySpec("App::PropertyInteger", "StateLoads", RESULT_GROUP,
                 "How many times TessFile was read (diagnostics)", 0, mode=HIDDEN, output=True),
)

#: Backends by name, built once per process (OpenCL compiles its kernels on creation).
_BACKENDS: Dict[str, object] = {}


def get_backend(name: str):
    """A ``core`` compute backend, cached per process."""
    if name not in _BACKENDS:
        from core.fields import get_backend as _get

        _BACKENDS[name] = _get(name)
    return _BACKENDS[name]


def source_mesh(obj):
    """The ``core.mesh.intake.SurfaceMesh`` a Tessellation object grows on (from Source or SourceFile).

    Raises TesseraError (MeshError) when there is none or it cannot be used.
    """
    from core.errors import TesseraError
    from core.mesh.intake import from_arrays, load_mesh

    from freecad_workbench.features.meshconv import mesh_arrays

    src = obj.Source
    if src is not None:
        mesh = getattr(src, "Mesh", None)
        if mesh is None or not hasattr(mesh, "Topology"):
            raise TesseraError(f"Source {src.Label!r} is not a mesh object; mesh a shape first "
                               "(Mesh Design workbench: Meshes > Create mesh from shape)")
        vertices, faces = mesh_arrays(mesh)
        if len(faces) == 0:
            raise TesseraError(f"Source {src.Label!r} has no facets")
        return from_arrays(vertices, faces, source=src.Label)
    if obj.SourceFile:
        return load_mesh(obj.SourceFile)
    raise TesseraError("no source: set Source (a mesh object) or SourceFile (a mesh file)")


def parameter_hash(obj, fingerprint: str) -> str:
    """Hash of everything the grown cells depend on: the parameters and the source mesh."""
    payload = {"v": _HASH_VERSION, "mesh": fingerprint, "cells": int(obj.Cells),
               "placement": str(obj.SeedPlacement), "seed": int(obj.Seed),
               "backend": str(obj.Backend)}
    if payload["placement"] == "lloyd":
        payload["lloyd_iters"] = int(obj.LloydIterations)
    growth_mesh = str(getattr(obj, "GrowthMesh", "auto"))
    if growth_mesh != "auto":   # documents made before the property keep their hash
        payload["growth_mesh"] = growth_mesh
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


#: The engine names parameters as the command line does; the Report view names properties.
_OPTION_NAMES = (("--cells", "Cells"), ("--placement", "SeedPlacement"),
                 ("--lloyd-iters", "LloydIterations"), ("--seed", "Seed"),
                 ("--backend", "Backend"), ("--growth-mesh", "GrowthMesh"))


def describe_growth_mesh(info: dict) -> str:
    """One line for a growth-mesh report (``Tessellation.summary()['growth_mesh']``)."""
    if info.get("kind") == "uniform":
        return (f"uniform remesh: {info['vertices']:,} vertices, edges {info['edge_mm']:.3g} mm "
                f"(remeshed in {info['seconds_remesh']:.1f} s)")
    return f"this mesh: {info.get('vertices', 0):,} vertices" + (f"; {info['note']}" if info.get("note") else "")


def property_names(message: str) -> str:
    """``message`` with the engine's option names (``--cells``) replaced by property names."""
    return rename_options(message, _OPTION_NAMES)


def _file_digest(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


class Tessellation(FeatureProxy):
    """Proxy of a Tessera tessellation (``Mesh::FeaturePython``). State: properties only.

    The proxy caches the ``core.editing.editor.TessellationEditor`` read from ``TessFile``, keyed by the
    file's content hash; the cache is never saved and is rebuilt on demand.
    """

    Type = TYPE
    PROPERTIES = PROPERTIES

    # -- cache -------------------------------------------------------------------------------
    def _cached(self, digest: str):
        cache = getattr(self, "_cache", None)
        return cache[1] if cache is not None and cache[0] == digest else None

    def drop_cache(self) -> None:
        self._cache = None

    def has_state(self, obj) -> bool:
        path = obj.TessFile
        return bool(path) and os.path.isfile(path)

    def editor(self, obj):
        """The editing state (a ``TessellationEditor``) stored in ``TessFile``.

        Raises TesseraError when the object has not been computed yet.
        """
        from core.errors import TesseraError
        from core.editing.tessfile import load_tess

        if not self.has_state(obj):
            raise TesseraError("no stored tessellation yet; recompute the object first")
        path = obj.TessFile
        digest = _file_digest(path)
        editor = self._cached(digest)
        if editor is None:
            editor = load_tess(path, get_backend(obj.Backend))
            self._cache = (digest, editor)
            obj.StateLoads = obj.StateLoads + 1
        return editor

    def store(self, obj, editor) -> None:
        """Write ``editor`` into ``TessFile`` (through a temporary file) and cache it."""
        from core.editing.tessfile import save_tess

        folder = tempfile.mkdtemp(prefix="tessera-")
        try:
            path = os.path.join(folder, f"{obj.Name}.tess")
            save_tess(editor, path)
            digest = _file_digest(path)
            obj.TessFile = path  # FreeCAD copies the file into the document's transient folder
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        self._cache = (digest, editor)
        obj.EditHistory = [json.dumps(op, sort_keys=True) for op in editor.history]

    # -- FreeCAD hooks -----------------------------------------------------------------------
    def onChanged(self, obj, prop: str) -> None:
        if prop == "SeedPlacement" and "LloydIterations" in obj.PropertiesList:
            obj.setEditorMode("LloydIterations", 0 if obj.SeedPlacement == "lloyd" else READ_ONLY)

    def onDocumentRestored(self, obj) -> None:
        super().onDocumentRestored(obj)
        self.drop_cache()

    def execute(self, obj) -> None:
        from freecad_workbench.features.feedback import install_console_logging

        install_console_logging()
        run_reporting(obj, self._execute, property_names)

    def _execute(self, obj) -> None:
        mesh = source_mesh(obj)
        key = parameter_hash(obj, mesh.fingerprint)
        if key == obj.ParameterHash and self.has_state(obj):
            from core.errors import TesseraError

            try:
                editor = self.editor(obj)
            except TesseraError as exc:  # a damaged TessFile: grow anew rather than fail
                FreeCAD.Console.PrintWarning(f"Tessera: {obj.Label}: stored state unusable "
                                             f"({one_line(str(exc), 200)}); growing anew\n")
                self._grow(obj, mesh, key)
                return
            publish(obj, editor, set_mesh=True)
            edits = len(editor.history)
            obj.Status = (f"restored: {len(editor.cells)} cells from the stored state"
                          + (f" ({edits} edit{'s' * (edits != 1)})" if edits else ""))
            return
        self._grow(obj, mesh, key)

    def _grow(self, obj, mesh, key: str) -> None:
        from core.editing.editor import TessellationEditor
        from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

        from freecad_workbench.features.feedback import GrowthProgress

        options = TessellationOptions(cells=int(obj.Cells), placement=str(obj.SeedPlacement),
                                      lloyd_iters=int(obj.LloydIterations), seed=int(obj.Seed),
                                      backend=str(obj.Backend), growth_mesh=str(obj.GrowthMesh))
        backend = get_backend(options.backend)
        for note in mesh.report.warnings:
            FreeCAD.Console.PrintLog(f"Tessera: {obj.Label}: mesh: {note}\n")
        context = MeshContext(mesh.vertices, mesh.faces)
        label = f"Tessera: growing {options.cells} cells on {obj.Label}"
        with GrowthProgress(label) as progress:
            tess = tessellate(context, options, backend=backend, progress=progress)
        editor = TessellationEditor.from_tessellation(tess, backend)
        discarded = len(obj.EditHistory)
        self.store(obj, editor)
        obj.ParameterHash = key
        obj.GrowthRuns = obj.GrowthRuns + 1
        obj.GrowthSeconds = float(tess.seconds_growth)
        obj.BackendUsed = f"{tess.backend} [{tess.device}]"
        obj.GrowthMeshUsed = describe_growth_mesh(tess.summary()["growth_mesh"])
        publish(obj, editor, set_mesh=True)
        obj.Status = (f"ok: {tess.n_cells} cells on {context.n_input} points, grown in "
                      f"{tess.seconds_growth:.2f} s ({tess.steps} steps, {tess.backend})")
        FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        if discarded:
            FreeCAD.Console.PrintWarning(
                f"Tessera: {obj.Label}: parameters or source changed, cells grown anew; "
                f"{discarded} earlier edit{'s' * (discarded != 1)} discarded\n")


def cell_palette(ids, pairs):
    """(c, 3) RGB in 0..1 of cells ``ids`` (ascending) with neighbouring id pairs (k, 2): the
    colours the Tessellation shows, and its Decomposition's shells take (cells renumbered
    0..c-1 in id order, as ``TessellationEditor.to_tessellation`` does, for the colouring)."""
    import numpy as np

    from core.output.colors import cell_colors

    ids = np.asarray(ids, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    compact = np.searchsorted(ids, pairs) if len(ids) else pairs
    return cell_colors(compact, len(ids)).astype(np.float64) / 255.0


def publish(obj, editor, set_mesh: bool) -> None:
    """Write the editor's results into the object's properties (``Mesh`` too if ``set_mesh``)."""
    import numpy as np

    from core.output.colors import UNLABELLED_COLOR

    from freecad_workbench.features.meshconv import freecad_mesh

    ctx = editor.context
    labels = np.asarray(editor.input_labels, dtype=np.int64)
    ids = np.asarray(editor.cell_ids, dtype=np.int64)
    seeds = [int(editor.cells[c].pins[0]) for c in ids.tolist()]
    pairs = np.asarray(editor.adjacency(), dtype=np.int64).reshape(-1, 2)
    palette = cell_palette(ids, pairs)
    faces = np.asarray(ctx.input_faces, dtype=np.int64)
    corner = labels[faces]  # (m, 3)
    face_label = np.where(corner[:, 1] == corner[:, 2], corner[:, 1], corner[:, 0])
    table = np.vstack([palette, np.asarray(UNLABELLED_COLOR, dtype=np.float64) / 255.0])
    known = np.isin(face_label, ids)
    index = np.where(known, np.searchsorted(ids, face_label), len(ids))
    colors = table[index]

    obj.Labels = labels.tolist()
    obj.CellIds = ids.tolist()
    obj.Seeds = seeds
    obj.CellCount = int(len(ids))
    obj.Adjacency = pairs.reshape(-1).tolist()
    if set_mesh:
        mesh = freecad_mesh(ctx.input_vertices, ctx.input_faces)
        if mesh.CountPoints != ctx.n_input or mesh.CountFacets != len(faces):
            from core.errors import TesseraError

            raise TesseraError(f"FreeCAD changed the mesh while building it ({ctx.n_input} "
                               f"points -> {mesh.CountPoints}, {len(faces)} facets -> "
                               f"{mesh.CountFacets}); Labels would not match its points")
        obj.Mesh = mesh
    obj.FaceColors = [tuple(c) for c in colors.tolist()]  # last: the view provider reacts to it


def apply_edits(obj, ops: List[dict]) -> List[dict]:
    """Apply editor ops to the stored state of a Tessellation object (see ``api.apply_edits``)."""
    from core.errors import ParameterError, TesseraError

    proxy = obj.Proxy
    if not isinstance(ops, list):
        raise ParameterError(f"edits must be a list of objects like {{'op': 'insert', "
                             f"'vertex': 12}}, got {type(ops).__name__}")
    try:
        editor = proxy.editor(obj)
    except TesseraError as exc:
        report_error(obj, str(exc))
        raise
    reports = []
    for k, op in enumerate(ops):
        try:
            reports.append(editor.apply(op).to_dict())
        except TesseraError as exc:
            proxy.drop_cache()  # the ops before this one are undone by reloading TessFile
            message = f"edit {k} ({one_line(json.dumps(op, default=str), 80)}): {exc}"
            report_error(obj, message + "; no edit was kept")
            raise TesseraError(message) from exc
    if ops:
        proxy.store(obj, editor)
        publish(obj, editor, set_mesh=False)
        if obj.InList:
            obj.touch()  # dependent features must see the new cells
    obj.Status = (f"ok: {len(editor.cells)} cells after {len(ops)} edit{'s' * (len(ops) != 1)} "
                  f"({len(editor.history)} in total)")
    return reports


def is_tessellation(obj) -> bool:
    return getattr(getattr(obj, "Proxy", None), "Type", None) == TYPE


__all__ = ["TYPE", "Tessellation", "PROPERTIES", "PLACEMENTS", "BACKENDS", "apply_edits",
           "publish", "source_mesh", "parameter_hash", "get_backend", "is_tessellation"]
