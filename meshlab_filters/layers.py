"""Helpers the result-layer filters share (``partition``, ``paths``, ``analyse``): adding a layer
from numpy arrays, replacing one, and core's ``ParameterError`` turned into a
``FilterParameterError`` naming the filter's parameter.

pymeshlab takes colours and quality only in a ``Mesh``'s constructor and custom attributes only
on the MeshSet's copy after ``add_mesh`` (see docs/meshlab.md), so every result is a new layer.
"""

from __future__ import annotations

import re

import numpy as np

from core.errors import ParameterError

from .fabricate import _check_output_dir
from .filters import pymeshlab
from .registry import FilterParameterError


def rgba(rgb) -> np.ndarray:
    """(k, 3) uint8 RGB (0..255) -> (k, 4) float RGBA 0..1 (alpha 1), as pymeshlab takes them."""
    rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    return np.hstack([rgb / 255.0, np.ones((len(rgb), 1))])


def add_layer(ms, label: str, vertices, faces=None, edges=None, colors=None, quality=None,
              scalars: dict | None = None, points: dict | None = None, matrix=None, visible: bool = True) -> int:
    """Add a layer (vertices (n, 3) mm; faces (m, 3) and/or edges (e, 2)) and make it current.

    colors : (n, 4) RGBA 0..1; quality : (n,) per-vertex quality; scalars / points : per-vertex
    custom attributes, name -> (n,) or (n, 3); matrix : (4, 4) the layer's transform (identity
    when None). Returns the new layer's id."""
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    kwargs = {"vertex_matrix": v}
    if faces is not None:
        kwargs["face_matrix"] = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
    if edges is not None:
        kwargs["edge_matrix"] = np.ascontiguousarray(edges, dtype=np.int32).reshape(-1, 2)
    if colors is not None:
        kwargs["v_color_matrix"] = np.ascontiguousarray(colors, dtype=np.float64).reshape(len(v), 4)
    if quality is not None:
        kwargs["v_scalar_array"] = np.ascontiguousarray(quality, dtype=np.float64).reshape(len(v))
    ms.add_mesh(pymeshlab.Mesh(**kwargs), label)
    layer = ms.current_mesh_id()
    mesh = ms.current_mesh()  # custom attributes on the MeshSet's copy (on a standalone Mesh they can crash)
    for name, values in (scalars or {}).items():
        mesh.add_vertex_custom_scalar_attribute(np.ascontiguousarray(values, dtype=np.float64).reshape(len(v)), name)
    for name, values in (points or {}).items():
        mesh.add_vertex_custom_point_attribute(np.ascontiguousarray(values, dtype=np.float64).reshape(len(v), 3), name)
    if matrix is not None and not np.allclose(matrix, np.eye(4)):
        ms.set_matrix(transformmatrix=np.asarray(matrix, dtype=np.float64), freeze=False)
    if not visible:
        ms.set_mesh_visibility(layer, False)
    return layer


def delete_layer(ms, layer: int) -> None:
    """Delete a layer if it still exists (layer ids are never reused)."""
    if ms.mesh_id_exists(layer):
        ms.set_current_mesh(layer)
        ms.delete_current_mesh()


def custom_scalars(mesh, names) -> dict[str, np.ndarray]:
    """The per-vertex custom scalar attributes of ``mesh`` among ``names`` that it has."""
    out = {}
    for name in names:
        try:
            out[name] = np.asarray(mesh.vertex_custom_scalar_attribute_array(name), dtype=np.float64)
        except Exception:  # noqa: BLE001  (pymeshlab raises its own type for a missing attribute)
            continue
    return out


def output_folder(fname: str, output_dir: str, png: bool = False):
    """The folder ``output_dir`` names (a Path), or None for ''; FilterParameterError before any
    work when it cannot be written, or when ``png`` is asked for without it."""
    if png and not output_dir:
        raise FilterParameterError(fname, "png", "needs output_dir: the picture is written there")
    try:
        return _check_output_dir(output_dir)
    except FilterParameterError as exc:  # fabricate's check, under this filter's name
        raise FilterParameterError(fname, exc.parameter, exc.detail) from None


def parameter_error(fname: str, exc: ParameterError, flags: dict[str, str], fallback: str) -> FilterParameterError:
    """core's ParameterError (its message names CLI flags like '--layer-height') as a
    FilterParameterError of ``fname`` naming the parameter: the first flag in ``flags`` (flag ->
    parameter) that the message names, else ``fallback``; every flag is written as 'parameter'."""
    message = str(exc)
    found = [(m.start(), m.group(1)) for m in re.finditer(r"--([a-z][a-z-]*)", message) if m.group(1) in flags]
    name = flags[min(found)[1]] if found else fallback
    lead = re.match(r"--([a-z][a-z-]*)\s+", message)
    if lead and lead.group(1) in flags and flags[lead.group(1)] == name:
        message = message[lead.end():]
    return FilterParameterError(fname, name, flags_as_names(message, flags))


def flags_as_names(message: str, flags: dict[str, str]) -> str:
    """``message`` with every CLI flag ('--fix-below') written as the parameter's name ('fix_below')."""
    return re.sub(r"--([a-z][a-z-]*)", lambda m: f"'{flags.get(m.group(1), m.group(1).replace('-', '_'))}'", message)


__all__ = ["add_layer", "custom_scalars", "delete_layer", "flags_as_names", "output_folder", "parameter_error", "rgba"]
