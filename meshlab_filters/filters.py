"""Tessera's filters for pymeshlab: ``f(ms: MeshSet, *, params) -> dict``.

MeshLab cannot load Python filters, so these are plain functions over a ``pymeshlab.MeshSet``
in the style of its own filters (keyword parameters, a dict back), to chain with native
filters (``ms.apply_filter``) in Python or in a JSON script (``python -m meshlab_filters run``).

What a filter writes. pymeshlab cannot change the colours or quality of an existing layer from
numpy, so results go into a *layer*: ``tessellate`` adds one, labelled ``<source>_cells``, with
the source's vertices and faces as Tessera validated them (identical to the source unless
intake merged, removed or flipped something: see the summary's ``mesh`` report), and makes it
current; the source layer is kept, hidden. The layer carries

- a per-vertex custom scalar attribute ``cell``: the vertex's cell id (a float, as pymeshlab
  stores scalars). Ids are the editor's stable ids, the ones ``edit`` ops take;
- vertex colours per cell (neighbouring cells never share a colour), alpha 1;
- vertex quality: the largest field value at the vertex (1 inside a cell, lower in the band).

``edit`` and ``relax`` replace the current Tessera layer with an updated one (same label, a new
layer id, which they return). Mesh objects fetched before a filter ran may refer to a deleted
layer: fetch ``ms.current_mesh()`` again.

State between filters. Every Tessera layer has an editing session (the fields, seeds, cell
bookkeeping and undo history: a ``core.editing.editor.TessellationEditor``) kept in memory for the
lifetime of its MeshSet, keyed by the MeshSet and the layer id. ``edit``/``relax`` use the
session of the current layer; ``tessellate(save=PATH)`` and ``edit(save=PATH)`` also write it
to a ``.tess`` file, and ``edit(tess=PATH)`` continues from such a file in any process (on the
same mesh: a different mesh is refused). A session is refused when its layer's vertices or
faces were changed by another filter since Tessera wrote it.
"""

from __future__ import annotations

import json
import os
import sys
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def _import_pymeshlab():
    if "FreeCAD" in sys.modules:
        raise ImportError("meshlab_filters cannot run in a process where FreeCAD is loaded: pymeshlab ships its "
                          "own Qt, which clashes with FreeCAD's. Run the filters in a separate process, e.g. "
                          "'python -m meshlab_filters run SCRIPT.json MESH -o OUT.ply'")
    try:
        import pymeshlab
    except ImportError as exc:
        raise ImportError(f"meshlab_filters needs pymeshlab ({exc}); install it with "
                          "\"pip install 'tessera[meshlab]'\" or 'pip install pymeshlab'") from exc
    return pymeshlab


pymeshlab = _import_pymeshlab()

from core.output.colors import cell_colors, label_colors  # noqa: E402
from core.editing.editor import EditError, TessellationEditor  # noqa: E402
from core.errors import MeshError, ParameterError, TesseraError  # noqa: E402
from core.fields import BACKENDS, get_backend  # noqa: E402
from core.mesh.growth_mesh import GROWTH_MESHES  # noqa: E402
from core.mesh.intake import SurfaceMesh, from_arrays, mesh_fingerprint  # noqa: E402
from core.tessellation.seeds import PLACEMENTS  # noqa: E402
from core.tessellation.tessellate import MeshContext, Tessellation, TessellationOptions  # noqa: E402
from core.tessellation.tessellate import tessellate as _core_tessellate  # noqa: E402

from .registry import FilterParameterError, Param, tessera_filter  # noqa: E402

#: label suffix of the layer tessellate adds
LAYER_SUFFIX = "_cells"
#: the per-vertex custom scalar attribute holding the cell id
CELL_ATTRIBUTE = "cell"
#: file suffixes dropped from a layer label to name the layers made from it
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".3mf", ".wrl", ".dae", ".ptx", ".vmi", ".gltf", ".glb")


@dataclass
class Session:
    """The editing state behind one Tessera layer.

    editor : fields, seeds, cells and undo history; fingerprint : of the layer's vertex and face
    matrices as written (to notice other filters changing them); source : the label of the
    layer it was made from; mesh_report : the intake report of that mesh (JSON-ready).
    """

    editor: TessellationEditor
    fingerprint: str
    source: str
    mesh_report: dict


_SESSIONS: "weakref.WeakKeyDictionary[pymeshlab.MeshSet, dict[int, Session]]" = weakref.WeakKeyDictionary()
_BACKENDS: dict[str, object] = {}


# ---------------------------------------------------------------------------------- filters
@tessera_filter(
    "Tessera: grow N cells on the current mesh as layered fields; adds a layer with a per-vertex "
    "'cell' attribute, colours per cell and the field value as quality",
    Param("cells", "int", "number of cells (at most the mesh's vertex count)", min=1),
    Param("placement", "str", "seed placement ('lloyd': voxel start, then Lloyd iterations)", choices=PLACEMENTS),
    Param("lloyd_iters", "int", "Lloyd iterations for placement 'lloyd'", min=0),
    Param("seed", "int", "random seed of placement 'random'; equal seeds give equal cells", min=0),
    Param("backend", "str", "compute backend ('auto': OpenCL when a device works, else numpy)", choices=BACKENDS),
    Param("growth_mesh", "str", "where the fields grow: 'uniform' (an isotropic remesh, cells carried back), "
          "'input' (the mesh itself), 'auto' (uniform where the triangles are uneven)", choices=GROWTH_MESHES),
    Param("save", "path", "also write the editing state to this .tess file", optional=True),
)
def tessellate(ms, *, cells=50, placement="random", lloyd_iters=5, seed=0, backend="auto", growth_mesh="auto",
               save=None) -> dict:
    """Tessellate the current mesh into ``cells`` cells; returns ``tessera tessellate --json``'s
    summary plus ``mesh`` (the intake report), ``layer`` (the new layer's id) and ``tess``.

    On a Tessera layer (its session intact) the layer is regrown with the new parameters and
    replaced; on any other layer a new layer ``<label>_cells`` is added and the source hidden."""
    _check_output(ms, "tessellate", "save", save)
    mesh = _current_surface(ms, "tessellate")
    if cells > len(mesh.vertices):
        raise FilterParameterError("tessellate", "cells", f"must be at most the mesh's {len(mesh.vertices)} vertices, "
                                   f"got {cells}")
    engine = _backend("tessellate", backend)
    try:
        options = TessellationOptions(cells=cells, placement=placement, lloyd_iters=lloyd_iters, seed=seed,
                                      backend=backend, growth_mesh=growth_mesh)
    except ParameterError as exc:  # the checks above make this unreachable; keep the parameter's name
        raise FilterParameterError("tessellate", _flag_name(str(exc)), str(exc)) from exc
    tess = _core_tessellate(MeshContext(mesh.vertices, mesh.faces), options, backend=engine)
    editor = TessellationEditor.from_tessellation(tess, engine)
    current = ms.current_mesh()
    sessions = _SESSIONS.setdefault(ms, {})
    previous = sessions.get(ms.current_mesh_id())
    if previous is not None and _layer_fingerprint(current) == previous.fingerprint:
        replace, source, label = ms.current_mesh_id(), previous.source, current.label()
    else:
        replace, source, label = None, current.label(), layer_stem(current.label()) + LAYER_SUFFIX
    hide = ms.current_mesh_id()
    layer = _write_layer(ms, editor, tess, label, replace=replace, matrix=current.transform_matrix())
    if replace is not None:
        sessions.pop(replace, None)
    else:
        ms.set_mesh_visibility(hide, False)
    sessions[layer] = Session(editor, _layer_fingerprint(ms.current_mesh()), source, mesh.report.to_dict())
    out = tess.summary()
    out["mesh"] = mesh.report.to_dict()
    out["layer"] = layer
    out["tess"] = _save(editor, save)
    return out


@tessera_filter(
    "Tessera: apply a list of edits (insert, remove, move, merge, freeze, seed_line, seed_ring, paint, "
    "relax, undo, redo; as 'tessera edit' takes them) to the current Tessera layer; each regrows only "
    "its active area",
    Param("ops", "ops", "the edits, applied in order; if one fails, none is kept"),
    Param("tess", "path", "continue from this .tess file instead of the current layer's session "
          "(the current mesh must be the one it was made on)", optional=True, suffix=None),
    Param("save", "path", "also write the edited state to this .tess file", optional=True),
    Param("backend", "str", "compute backend for a session loaded from 'tess'", choices=BACKENDS),
)
def edit(ms, *, ops, tess=None, save=None, backend="auto") -> dict:
    """Apply ``ops`` to the current layer's tessellation (or to ``tess``). Returns ``tessera edit
    --json``'s report: ``ops`` (one report per edit), ``cells``, ``cell_ids``; plus ``layer``."""
    return _run_edits(ms, "edit", ops, tess=tess, save=save, backend=backend, blame="ops")


@tessera_filter(
    "Tessera: Lloyd relaxation of the current Tessera layer: move seeds to their cells' centroids and "
    "regrow (all cells, or the given ones and their neighbourhood)",
    Param("iterations", "int", "relaxation iterations", min=1),
    Param("cells", "cells", "cells to relax (None: all of them)", optional=True),
)
def relax(ms, *, iterations=3, cells=None) -> dict:
    """Lloyd-relax the current layer's cells; returns the report of ``edit``."""
    op = {"op": "relax", "iterations": iterations} | ({} if cells is None else {"cells": cells})
    return _run_edits(ms, "relax", [op], tess=None, save=None, backend="auto", blame="cells")


# ---------------------------------------------------------------------------------- sessions
def session_of(ms, layer: int | None = None) -> Session:
    """The editing session of a Tessera layer (default: the current one); TesseraError if none."""
    if ms.mesh_number() == 0:
        raise TesseraError("the MeshSet holds no mesh; load one and run tessellate first")
    layer = ms.current_mesh_id() if layer is None else int(layer)
    sessions = _SESSIONS.get(ms, {})
    if layer not in sessions:
        known = [f"{i} '{ms.mesh(i).label()}'" for i in sorted(sessions) if ms.mesh_id_exists(i)]
        where = f"the Tessera layers here: {', '.join(known)}" if known else "no layer here has one yet"
        label = ms.mesh(layer).label() if ms.mesh_id_exists(layer) else "?"
        raise TesseraError(f"layer {layer} '{label}' holds no Tessera tessellation ({where}); run tessellate first, "
                           f"select a Tessera layer with ms.set_current_mesh(id), or pass tess=PATH")
    session = sessions[layer]
    if not ms.mesh_id_exists(layer) or _layer_fingerprint(ms.mesh(layer)) != session.fingerprint:
        raise TesseraError(f"layer {layer}'s vertices or faces changed since Tessera wrote it (another filter "
                           "edited it); run tessellate again on the mesh you want")
    return session


def editor_of(ms, layer: int | None = None) -> TessellationEditor:
    """The ``TessellationEditor`` behind a Tessera layer (default: the current one)."""
    return session_of(ms, layer).editor


def forget(ms) -> None:
    """Drop every editing session of this MeshSet (they also go when the MeshSet is freed)."""
    _SESSIONS.pop(ms, None)


def tessera_layers(ms) -> list[int]:
    """Ids of this MeshSet's layers that have an editing session."""
    return [i for i in sorted(_SESSIONS.get(ms, {})) if ms.mesh_id_exists(i)]


def _run_edits(ms, fname: str, ops: list, *, tess, save, backend: str, blame: str) -> dict:
    _check_output(ms, fname, "save", save)
    if tess is not None:
        mesh = _current_surface(ms, fname)
        editor = _load_tess(fname, tess, backend, mesh)
        sessions = _SESSIONS.get(ms, {})
        current = ms.current_mesh_id()
        replace = current if current in sessions else None
        source = sessions[current].source if replace is not None else ms.current_mesh().label()
        session = Session(editor, "", source, mesh.report.to_dict())
    else:
        session = session_of(ms)
        editor = session.editor
        replace = ms.current_mesh_id()
    if not ops and tess is None:
        return {"ops": [], "cells": len(editor.cells), "cell_ids": editor.cell_ids, "layer": replace,
                "tess": _save(editor, save)}
    try:
        reports = [r.to_dict() for r in editor.apply_all(ops)]
    except EditError as err:
        exc, k = err.cause, err.index
        shown = json.dumps(err.op, default=str)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        if isinstance(exc, ParameterError):
            detail = f"item {k} ({shown}): {exc}" if blame == "ops" else str(exc)
            raise FilterParameterError(fname, blame, detail + "; no edit was kept") from exc
        raise TesseraError(f"{fname}: edit {k} ({shown}) failed: {exc}; no edit was kept") from exc
    matrix = ms.current_mesh().transform_matrix()
    label = ms.current_mesh().label() if replace is not None else layer_stem(ms.current_mesh().label()) + LAYER_SUFFIX
    hide = None if replace is not None else ms.current_mesh_id()
    layer = _write_layer(ms, editor, editor.to_tessellation(), label, replace=replace, matrix=matrix)
    sessions = _SESSIONS.setdefault(ms, {})
    if replace is not None:
        sessions.pop(replace, None)
    session.fingerprint = _layer_fingerprint(ms.current_mesh())
    sessions[layer] = session
    if hide is not None:
        ms.set_mesh_visibility(hide, False)
    return {"ops": reports, "cells": len(editor.cells), "cell_ids": editor.cell_ids, "layer": layer,
            "tess": _save(editor, save)}


# ---------------------------------------------------------------------------------- layers
def _write_layer(ms, editor: TessellationEditor, tess: Tessellation, label: str, replace: int | None,
                 matrix: np.ndarray) -> int:
    """Add (or replace ``replace`` with) a layer showing the editor's cells. Returns its id."""
    ctx = editor.context
    n = ctx.n_input
    colors = label_colors(tess.input_labels, cell_colors(tess.adjacency, tess.n_cells))
    rgba = np.ones((n, 4), dtype=np.float64)
    rgba[:, :3] = colors / 255.0  # pymeshlab stores bytes: x/255 comes back as x exactly
    quality = np.ascontiguousarray(editor.state.vals[:n, 0], dtype=np.float64)
    mesh = pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(ctx.input_vertices, dtype=np.float64),
                          face_matrix=np.ascontiguousarray(ctx.input_faces, dtype=np.int32),
                          v_color_matrix=rgba, v_scalar_array=quality)
    if replace is not None:
        visible = ms.is_mesh_visible(replace)
        ms.set_current_mesh(replace)
        ms.delete_current_mesh()
    else:
        visible = True
    ms.add_mesh(mesh, label)
    layer = ms.current_mesh_id()
    # custom attributes go on the MeshSet's copy, after add_mesh (on a standalone Mesh they can crash later)
    ms.current_mesh().add_vertex_custom_scalar_attribute(editor.input_labels.astype(np.float64), CELL_ATTRIBUTE)
    matrix = np.asarray(matrix, dtype=np.float64)
    if not np.allclose(matrix, np.eye(4)):
        ms.set_matrix(transformmatrix=matrix, freeze=False)
    if not visible:
        ms.set_mesh_visibility(layer, False)
    return layer


def layer_stem(label: str) -> str:
    """A layer label without mesh-file suffixes: 'spot.obj' -> 'spot'."""
    stem = label
    while Path(stem).suffix.lower() in MESH_SUFFIXES and len(stem) > len(Path(stem).suffix):
        stem = stem[: -len(Path(stem).suffix)]
    return stem


def _layer_fingerprint(mesh) -> str:
    return mesh_fingerprint(mesh.vertex_matrix(), mesh.face_matrix())


def _current_surface(ms, fname: str) -> SurfaceMesh:
    """The current layer validated by core's intake (MeshError as ``tessera`` gives it)."""
    if ms.mesh_number() == 0:
        raise MeshError(f"{fname}: the MeshSet holds no mesh; load one first (ms.load_new_mesh(path))")
    mesh = ms.current_mesh()
    if not mesh.is_compact():
        mesh.compact()
    source = f"layer {ms.current_mesh_id()} '{mesh.label()}'"
    if mesh.face_number() == 0:
        raise MeshError(f"{source}: the mesh has no faces (a point cloud?); Tessera needs a triangle surface "
                        "(MeshLab: Filters > Remeshing > Surface Reconstruction)")
    return from_arrays(mesh.vertex_matrix(), mesh.face_matrix(), source=source)


def _backend(fname: str, name: str):
    if name not in _BACKENDS:
        try:
            _BACKENDS[name] = get_backend(name)
        except TesseraError as exc:
            raise FilterParameterError(fname, "backend", f"{name!r} cannot run here: {exc}") from exc
    return _BACKENDS[name]


def _load_tess(fname: str, path: str, backend: str, mesh: SurfaceMesh) -> TessellationEditor:
    from core.editing.tessfile import load_tess

    if not Path(path).is_file():
        raise FilterParameterError(fname, "tess", f"names no .tess file: {path}")
    return load_tess(path, _backend(fname, backend), mesh=mesh)


def _check_output(ms, fname: str, parameter: str, path: str | None) -> None:
    """Fail before any work when an output file cannot be written."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise FilterParameterError(fname, parameter, f"names a folder ({path}); give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not os.access(parent, os.W_OK):
        raise FilterParameterError(fname, parameter, f"cannot be written: no write access to {parent}")


def _save(editor: TessellationEditor, path: str | None) -> str | None:
    if path is None:
        return None
    from core.editing.tessfile import save_tess

    return str(save_tess(editor, path))


def _flag_name(message: str) -> str:
    """'--lloyd-iters must be ...' -> 'lloyd_iters' (core's messages name CLI flags)."""
    word = message.split()[0] if message.split() else "?"
    return word.lstrip("-").replace("-", "_")
