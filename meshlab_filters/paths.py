"""Tessera's print-paths filter for pymeshlab: nonplanar layered paths over the current layer
(``core.paths.slicer.slice_paths``, the same as ``tessera paths``), added as two layers.

    report = paths(ms, layer_height=1.2)                      # layers '<name>_paths', '<name>_segmentation'
    report = paths(ms, partition_saddles=True, output_dir="out/paths")   # also writes the CLI's files

``<name>_paths`` is an edge mesh (vertices and edges, no faces): one polyline per path in print
order, a closed path closing on its first point, so it has as many edges as the paths have
segments. Its per-vertex quality is the layer height (mm) and its colours run blue (min_height)
through green to red (max_height), as in ``paths.png``; custom attributes ``layer``, ``part``,
``polyline``, ``speed`` (mm/s) and the point attribute ``up`` (the tool's direction).
``<name>_segmentation`` is the sliced surface (the layer as intake validated it, cut at the
saddles with ``partition_saddles``) with per-vertex ``part`` and ``field`` (also its quality) and
colours per part. Both keep the source's transform matrix; the source stays current and is
hidden; running ``paths`` again on it replaces the two layers.
"""

from __future__ import annotations

import weakref
from pathlib import Path

import numpy as np

from core.errors import ParameterError, TesseraError
from core.output.colors import palette
from core.paths.files import height_colors, write_all
from core.paths.slicer import PathsOptions, PathsResult, slice_paths
from core.paths.unions import UNIONS

from .decompose import _drop_parts, part_layers
from .filters import _current_surface, layer_stem, pymeshlab
from .layers import add_layer, output_folder, parameter_error, rgba
from .registry import FilterParameterError, Param, tessera_filter

NAME = "paths"
_FLAGS = {"base": "base", "targets": "targets", "layer-height": "layer_height", "min-height": "min_height",
          "max-height": "max_height", "union": "union", "radius": "radius", "partition-saddles": "partition_saddles"}

# MeshSet -> {source layer id: ids of the layers paths made from it}
_PATH_LAYERS: "weakref.WeakKeyDictionary[pymeshlab.MeshSet, dict[int, list[int]]]" = weakref.WeakKeyDictionary()


@tessera_filter(
    "Tessera: nonplanar print paths over the current layer (tessera paths); adds an edge layer of the "
    "paths (quality and colour by layer height) and the surface's segmentation (per-vertex 'part' and "
    "'field'), and writes the CLI's files when output_dir is given",
    Param("base", "str", "where the paths start: 'auto' (the lowest boundary loop; on a closed mesh the "
          "vertices near z-min), 'zmin', or a JSON file of points/polylines (mm) or vertex ids"),
    Param("targets", "path", "JSON file of upper targets (as for base); None: suggested near the maxima of "
          "the distance from the base", optional=True),
    Param("layer_height", "float", "mean layer height, in mm, > 0"),
    Param("min_height", "float", "smallest layer height without a warning, in mm, > 0"),
    Param("max_height", "float", "largest layer height without a warning, in mm, >= min_height"),
    Param("union", "str", "how the distances of several upper sources combine", choices=tuple(UNIONS)),
    Param("radius", "float", "blend radius of the smooth, chamfer and stairs unions, in mm, > 0 (None: a "
          "fifth of the largest mean distance of a source from the base)", optional=True),
    Param("partition_saddles", "bool", "cut the surface at the isolines through saddles into parts printed one "
          "after the other, each with its own evenly spaced layers"),
    Param("output_dir", "str", "folder to write as 'tessera paths -o DIR' does (paths.json, paths.csv, paths.obj, "
          "segmentation.ply, report.json); '' writes nothing"),
    Param("png", "bool", "also write output_dir/paths.png (needs output_dir)"),
)
def paths(ms, *, base="auto", targets=None, layer_height=1.4, min_height=0.6, max_height=2.0, union="min",
          radius=None, partition_saddles=False, output_dir="", png=False) -> dict:
    """Slice the current layer into print paths; returns ``tessera paths --json``'s report
    (``mesh_report``, and ``files`` when ``output_dir`` is given) plus ``layer`` (the source, still
    current), ``paths_layer`` (None when no path was found), ``segmentation_layer``, ``edges``
    (the paths layer's edge count) and ``output_dir`` (or None)."""
    options = PathsOptions(base=base, targets=targets, layer_height=layer_height, min_height=min_height,
                           max_height=max_height, union=union, radius=radius, partition_saddles=partition_saddles)
    try:
        options.check()
    except ParameterError as exc:
        raise parameter_error(NAME, exc, _FLAGS, "layer_height") from exc
    if base not in ("auto", "zmin") and not Path(base).is_file():
        raise FilterParameterError(NAME, "base", f"must be 'auto', 'zmin' or an existing JSON file, got {base!r}")
    if targets is not None and not Path(targets).is_file():
        raise FilterParameterError(NAME, "targets", f"names no file: {targets}")
    out = output_folder(NAME, output_dir, png)
    mesh = _current_surface(ms, NAME)
    source = ms.current_mesh_id()
    try:  # all of core's work before touching the MeshSet: a failure leaves it as it was
        result = slice_paths(mesh.vertices, mesh.faces, options)
        files = write_all(result, out, png=png) if out is not None else None
    except ParameterError as exc:
        raise parameter_error(NAME, exc, _FLAGS, "targets" if "target" in str(exc) else "base") from exc
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: {exc}") from exc
    report = result.report()
    report["mesh_report"] = mesh.report.to_dict()
    if files is not None:
        report["files"] = files

    stem = layer_stem(ms.current_mesh().label())
    matrix = np.asarray(ms.current_mesh().transform_matrix(), dtype=np.float64)
    _drop_parts(ms, source, _PATH_LAYERS)
    made = []
    edges = 0
    if result.layers:
        points, edge_list, data = path_polylines(result)
        edges = len(edge_list)
        colors = rgba(height_colors(data["height"], options.min_height, options.max_height))
        made.append(add_layer(ms, f"{stem}_paths", points, edges=edge_list, colors=colors, quality=data["height"],
                              scalars={k: data[k] for k in ("layer", "part", "polyline", "speed")},
                              points={"up": data["up"]}, matrix=matrix))
    part, field = segmentation(result)
    colors = palette(max(int(part.max()) + 1, 1))
    made.append(add_layer(ms, f"{stem}_segmentation", result.vertices, result.faces, colors=rgba(colors[part]),
                          quality=field, scalars={"part": part.astype(np.float64), "field": field}, matrix=matrix))
    _PATH_LAYERS.setdefault(ms, {})[source] = made
    ms.set_mesh_visibility(source, False)
    ms.set_current_mesh(source)
    report["layer"] = source
    report["paths_layer"] = made[0] if result.layers else None
    report["segmentation_layer"] = made[-1]
    report["edges"] = edges
    report["output_dir"] = str(out) if out is not None else None
    return report


def path_polylines(result: PathsResult) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Every path point (p, 3) mm in print order, the edges (e, 2) joining consecutive points of
    each polyline (a closed one of three or more points also its last to its first, as
    ``Polyline.segments``), and per point: height (mm), layer, part, polyline, speed (mm/s), up (p, 3)."""
    points, edges, cols = [], [], {k: [] for k in ("height", "layer", "part", "polyline", "speed", "up")}
    start = 0
    for k, layer in enumerate(result.layers):
        for j, (pl, d) in enumerate(zip(layer.polylines, layer.data)):
            m = len(pl.points)
            idx = start + np.arange(m)
            edges.append(np.stack([idx[:-1], idx[1:]], axis=1))
            if pl.closed and m > 2:
                edges.append(np.array([[idx[-1], idx[0]]]))
            points.append(pl.points)
            for key, values in (("height", d.height), ("layer", np.full(m, k)), ("part", np.full(m, layer.part)),
                                ("polyline", np.full(m, j)), ("speed", d.speed), ("up", d.up)):
                cols[key].append(np.asarray(values, dtype=np.float64))
            start += m
    data = {k: np.concatenate(v) for k, v in cols.items()}
    return np.concatenate(points), np.concatenate(edges).astype(np.int64), data


def segmentation(result: PathsResult) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex of the sliced surface: its part (n,) int (each vertex lies in one part: a cut
    surface has a copy per part) and the field (n,)."""
    part = np.zeros(len(result.vertices), dtype=np.int64)
    part[result.faces.ravel()] = np.repeat(np.asarray(result.face_part, dtype=np.int64), 3)
    return part, np.asarray(result.field, dtype=np.float64)


def paths_layers(ms, layer: int | None = None) -> list[int]:
    """Ids of the layers ``paths`` made from a layer (default: the current one): paths, segmentation."""
    return part_layers(ms, layer, _PATH_LAYERS)


__all__ = ["path_polylines", "paths", "paths_layers", "segmentation"]
