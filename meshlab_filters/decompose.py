"""Tessera's decomposition filter for pymeshlab: the current Tessera layer's cells become a staircase
skeleton and one shell per cell (``core.decomposition.decompose``), each added as a layer of the MeshSet.

    tf.tessellate(ms, cells=12, backend="numpy")
    report = decompose(ms, backend="numpy")      # layers 'skeleton', 'shell_000', ... 'shell_011'

Every part layer is a closed solid in the Tessera layer's own coordinates (mm) with its transform
matrix, coloured like its cell on the Tessera layer (the skeleton light grey), and carries the
per-vertex custom scalar attribute ``cell``: the editor's stable id of the shell's cell (the ids
``edit`` takes and the Tessera layer's ``cell`` attribute holds), -1 on the skeleton. The Tessera
layer stays current and is hidden (its surface coincides with the shells' tops). Running
``decompose`` again on the same Tessera layer replaces the part layers it made before.
"""

from __future__ import annotations

import re
import weakref

import numpy as np

from core.output.colors import cell_colors
from core.decomposition.decompose import decompose as _core_decompose
from core.errors import ParameterError, TesseraError
from core.fields import BACKENDS
from core.decomposition.parts import DecomposeParams
from core.geometry.part import Part

from .filters import CELL_ATTRIBUTE, _backend, pymeshlab, session_of, tessera_layers
from .registry import FilterParameterError, Param, tessera_filter

#: RGBA (0..1) of skeleton layers
SKELETON_COLOR = (200 / 255, 200 / 255, 200 / 255, 1.0)
_PARAMS = ("border", "shell", "steps", "rise", "inlay", "clearance", "mould")

# MeshSet -> {Tessera layer id: ids of the part layers decompose made from it}
_PART_LAYERS: "weakref.WeakKeyDictionary[pymeshlab.MeshSet, dict[int, list[int]]]" = weakref.WeakKeyDictionary()


@tessera_filter(
    "Tessera: decompose the current Tessera layer into a staircase skeleton and one shell per cell; "
    "adds one layer per part (skeleton, shell_000, ...) with a per-vertex 'cell' attribute",
    Param("border", "float", "skeleton width between two shells at the surface, in mm, > 0"),
    Param("shell", "float", "shell thickness, in mm, > 0"),
    Param("steps", "int", "staircase steps under the top layer (0: a flat, mould-like inlay)", min=0, max=10),
    Param("rise", "float", "thickness of each step, in mm, > 0"),
    Param("inlay", "float", "how much further each step reaches under the shell, in mm, > clearance + 0.02"),
    Param("clearance", "float", "gap between a shell and the skeleton, sideways and below, in mm", min=0),
    Param("mould", "bool", "no steps: the mould-like variant (fabricate holds its shells by snaps on their sides)"),
    Param("backend", "str", "compute backend of the border retraction ('auto': OpenCL when a device works, "
          "else numpy)", choices=BACKENDS),
    Param("strict", "bool", "refuse where one place lacks room instead of adapting the design there (the "
          "report's 'adaptations' lists each local change)"),
)
def decompose(ms, *, border=4.0, shell=1.0, steps=2, rise=1.0, inlay=1.5, clearance=0.4, mould=False,
              backend="auto", strict=False) -> dict:
    """Decompose the current Tessera layer's tessellation; returns ``tessera decompose --json``'s
    report (without file paths) plus ``layer`` (the Tessera layer, still current) and
    ``part_layers`` ([{"name", "layer", "cell_id"}, ...], in the report's ``parts`` order)."""
    try:  # every parameter is checked before any work (core's messages name CLI flags)
        params = DecomposeParams(border=border, shell=shell, steps=steps, rise=rise, inlay=inlay,
                                 clearance=clearance, mould=mould)
    except ParameterError as exc:
        raise _parameter_error(exc) from exc
    engine = _backend("decompose", backend)
    source = _tessera_layer(ms)
    editor = session_of(ms, source).editor
    tess = editor.to_tessellation()
    try:
        dec = _core_decompose(tess, params, engine, strict=strict)
        report = dec.report()  # before touching the MeshSet: a failure leaves it as it was
    except ParameterError as exc:  # cells too small for the border and steps
        raise _parameter_error(exc) from exc
    except TesseraError as exc:
        raise type(exc)(f"decompose: {exc}") from exc

    ids = editor.cell_ids  # Tessellation cell k is the editor's cell ids[k]
    colors = cell_colors(tess.adjacency, tess.n_cells)
    matrix = np.asarray(ms.mesh(source).transform_matrix(), dtype=np.float64)
    _drop_parts(ms, source)
    made = []
    for part in dec.parts:
        cell = dec.source_cell(part.cell)   # in tess (cells may have merged)
        cell_id = int(ids[cell]) if cell >= 0 else -1
        rgba = SKELETON_COLOR if cell < 0 else (*(colors[cell] / 255.0), 1.0)
        layer = _add_part_layer(ms, part, cell_id, rgba, matrix)
        made.append({"name": part.name, "layer": layer, "cell_id": cell_id})
    _PART_LAYERS.setdefault(ms, {})[source] = [m["layer"] for m in made]
    ms.set_mesh_visibility(source, False)
    ms.set_current_mesh(source)
    report["layer"] = source
    report["part_layers"] = made
    return report


def part_layers(ms, layer: int | None = None, registry=None) -> list[int]:
    """Ids of the part layers ``decompose`` (or the filter owning ``registry``) made from a
    Tessera layer (default: the current one) that still exist."""
    registry = _PART_LAYERS if registry is None else registry
    layer = ms.current_mesh_id() if layer is None else int(layer)
    return [i for i in registry.get(ms, {}).get(layer, []) if ms.mesh_id_exists(i)]


def _tessera_layer(ms) -> int:
    """The current layer's id if it is a Tessera layer; TesseraError saying what to do otherwise."""
    if ms.mesh_number() == 0:
        raise TesseraError("decompose: the MeshSet holds no mesh; load one and run tessellate first")
    current = ms.current_mesh_id()
    if current not in tessera_layers(ms):
        known = [f"{i} '{ms.mesh(i).label()}'" for i in tessera_layers(ms)]
        where = f"the Tessera layers here: {', '.join(known)}" if known else "no layer here has one yet"
        raise TesseraError(f"decompose: layer {current} '{ms.current_mesh().label()}' holds no Tessera "
                           f"tessellation ({where}); run tessellate first, or select a Tessera layer with "
                           "ms.set_current_mesh(id)")
    return current


def _add_part_layer(ms, part: Part, cell_id: int, rgba, matrix: np.ndarray) -> int:
    n = len(part.vertices)
    colors = np.tile(np.asarray(rgba, dtype=np.float64), (n, 1))
    mesh = pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(part.vertices, dtype=np.float64),
                          face_matrix=np.ascontiguousarray(part.faces, dtype=np.int32), v_color_matrix=colors)
    ms.add_mesh(mesh, part.name)
    layer = ms.current_mesh_id()
    # custom attributes go on the MeshSet's copy, after add_mesh (on a standalone Mesh they can crash later)
    ms.current_mesh().add_vertex_custom_scalar_attribute(np.full(n, float(cell_id)), CELL_ATTRIBUTE)
    if not np.allclose(matrix, np.eye(4)):
        ms.set_matrix(transformmatrix=matrix, freeze=False)
    return layer


def _drop_parts(ms, source: int, registry=None) -> None:
    """Delete the part layers an earlier run made from ``source`` (still there); ``registry``:
    the filter's record of them (default: decompose's)."""
    registry = _PART_LAYERS if registry is None else registry
    for layer in registry.get(ms, {}).pop(source, []):
        if ms.mesh_id_exists(layer):
            ms.set_current_mesh(layer)
            ms.delete_current_mesh()
    ms.set_current_mesh(source)


def _parameter_error(exc: ParameterError) -> FilterParameterError:
    """core's ParameterError as a FilterParameterError naming the filter's parameter."""
    message = str(exc)
    match = re.match(r"--([a-z_-]+)\s+", message)
    name = match.group(1).replace("-", "_") if match else ""
    if name in _PARAMS:
        message = message[match.end():]
    elif message.startswith("cell "):  # check_room: a cell too small for the border and steps
        name, message = "border", f"(with steps and inlay) does not fit these cells: {message}"
    else:  # the retraction: a border too wide for a cell, or one it could not reach
        name, message = "border", f"cannot be used on these cells: {message}"
    message = re.sub(r"--([a-z][a-z-]*)", lambda m: "'" + m.group(1).replace("-", "_") + "'", message)
    return FilterParameterError("decompose", name, message)


__all__ = ["SKELETON_COLOR", "decompose", "part_layers"]
