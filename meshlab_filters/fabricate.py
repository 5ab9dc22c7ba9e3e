"""Tessera's fabrication filter for pymeshlab: the current Tessera layer is decomposed
(``core.decomposition.decompose``) and fabricated (``core.fabrication.fabricate``: cuts across the skeleton's arms,
connectors, debossed numbers, packing into build volumes), and every numbered part becomes a
layer of the MeshSet.

    tf.tessellate(ms, cells=12, backend="numpy")
    report = fabricate(ms, connector="pin", backend="numpy")   # layers 'shell_11', ..., 'junction_1-2-3-4-9', ...
    report = fabricate(ms, output_dir="fab")                   # also writes fab/parts.csv, fab/builds/*.3mf, ...

Every part layer is a closed solid in the Tessera layer's own coordinates (mm) with its transform
matrix, labelled by the part's name (``shell_<number>``, ``junction_<numbers>``), coloured by its
kind (shells blue, junctions grey, as ``tessera fabricate``'s previews), and carries the per-vertex
custom scalar attribute ``cell``: the editor's stable id of a shell's cell, -1 on a junction. The
Tessera layer stays current and is hidden. Running ``fabricate`` again on the same Tessera layer
replaces the part layers it made before; the layers ``decompose`` made are left alone.
"""

from __future__ import annotations

import os
import re
import weakref
from pathlib import Path

import numpy as np

from core.decomposition.decompose import decompose as _core_decompose
from core.errors import ParameterError, TesseraError
from core.output.fabfiles import KIND_COLORS, fabrication_report, part_rows, write_fabrication
from core.fabrication.fabricate import HP5200, FabricateParams
from core.fabrication.fabricate import fabricate as _core_fabricate
from core.fields import BACKENDS
from core.decomposition.parts import DecomposeParams

from .decompose import _add_part_layer, _drop_parts, _tessera_layer, part_layers
from .decompose import _parameter_error as _decompose_parameter_error
from .filters import _backend, pymeshlab, session_of
from .registry import FilterParameterError, Param, tessera_filter

NAME = "fabricate"
_BUILD = ("build_x", "build_y", "build_z")

# MeshSet -> {Tessera layer id: ids of the part layers fabricate made from it}
_PART_LAYERS: "weakref.WeakKeyDictionary[pymeshlab.MeshSet, dict[int, list[int]]]" = weakref.WeakKeyDictionary()


@tessera_filter(
    "Tessera: decompose and fabricate the current Tessera layer (cuts, connectors, debossed numbers, "
    "packing); adds one layer per numbered part (shell_<n>, junction_<n-m-...>) with a per-vertex 'cell' "
    "attribute, and writes the fabrication folder when output_dir is given",
    Param("border", "float", "skeleton width between two shells at the surface, in mm, > 0"),
    Param("shell", "float", "shell thickness, in mm, > 0"),
    Param("steps", "int", "staircase steps under the top layer (0: a flat, mould-like inlay)", min=0, max=10),
    Param("rise", "float", "thickness of each step, in mm, > 0"),
    Param("inlay", "float", "how much further each step reaches under the shell, in mm, > clearance + 0.02"),
    Param("clearance", "float", "gap between a shell and the skeleton, sideways and below, in mm", min=0),
    Param("mould", "bool", "no steps: the mould-like variant (fabricate holds its shells by snaps on their sides)"),
    Param("build_x", "float", "printer build volume along x, in mm, > 0 (default HP 5200)"),
    Param("build_y", "float", "printer build volume along y, in mm, > 0"),
    Param("build_z", "float", "printer build volume along z, in mm, > 0"),
    Param("cuts", "str", "which skeleton arms to cut: 'all', 'fit' (only as many as the build volume needs) "
          "or the path of a cuts.json file"),
    Param("connector", "str", "connector across every cut: 'bolt:M2'..'bolt:M5'[:fit][:insert], 'snap', "
          "'pin'[:diameter], or 'none' (see core.fabrication.connectors.parse_connector)"),
    Param("spacing", "float", "gap between packed parts, in mm", min=0),
    Param("labels", "bool", "deboss each part's number on its inner surface"),
    Param("backend", "str", "compute backend of the border retraction ('auto': OpenCL when a device works, "
          "else numpy)", choices=BACKENDS),
    Param("output_dir", "str", "folder to write the fabrication into (parts/*.stl, builds/*.3mf, parts.csv, "
          "parts.json, assembly.md, cuts.json, report.json, previews) as 'tessera fabricate' does; '' writes "
          "nothing"),
)
def fabricate(ms, *, border=4.0, shell=1.0, steps=2, rise=1.0, inlay=1.5, clearance=0.4, mould=False,
              build_x=HP5200[0], build_y=HP5200[1], build_z=HP5200[2], cuts="all", connector="snap",
              spacing=3.0, labels=True, backend="auto", output_dir="") -> dict:
    """Decompose and fabricate the current Tessera layer; returns ``tessera fabricate --json``'s
    report (without file paths and previews unless ``output_dir`` is given, then exactly the report
    written to ``output_dir/report.json``) plus ``cells`` (the cells fabricated), ``layer`` (the
    Tessera layer, still current), ``output_dir`` (the folder written, or None) and ``part_layers``
    ([{"name", "label", "kind", "layer", "cell", "cell_id", "volume_mm3", "bbox_mm", "neighbours",
    "bin", "build"}, ...], in core's part order: shells, then junctions)."""
    # every parameter is checked before any work (core's messages name CLI flags)
    try:
        dparams = DecomposeParams(border=border, shell=shell, steps=steps, rise=rise, inlay=inlay,
                                  clearance=clearance, mould=mould)
    except ParameterError as exc:
        raise _from_decompose(exc) from exc
    volume = (build_x, build_y, build_z)
    try:
        fparams = FabricateParams(build_volume=volume, cuts=cuts, connector=connector, spacing=spacing,
                                  labels=labels)
    except ParameterError as exc:
        raise _parameter_error(exc, volume) from exc
    _check_cuts(cuts)
    out = _check_output_dir(output_dir)
    engine = _backend(NAME, backend)
    source = _layer(ms)
    editor = session_of(ms, source).editor
    tess = editor.to_tessellation()
    # all of core's work before touching the MeshSet: a failure leaves it as it was
    try:
        dec = _core_decompose(tess, dparams, engine)
    except ParameterError as exc:  # cells too small for the border and steps
        raise _from_decompose(exc) from exc
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: decompose: {exc}") from exc
    try:
        fab = _core_fabricate(dec, fparams)
        report = write_fabrication(fab, out) if out is not None else fabrication_report(fab)
    except ParameterError as exc:
        raise _parameter_error(exc, volume) from exc
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: {exc}") from exc
    report = _jsonable(report)

    ids = editor.cell_ids  # Tessellation cell k is the editor's cell ids[k]
    matrix = np.asarray(ms.mesh(source).transform_matrix(), dtype=np.float64)
    _drop_parts(ms, source, _PART_LAYERS)
    made = []
    for part, kind, row in zip(fab.parts, fab.kinds, part_rows(fab)):
        cell_id = int(ids[dec.source_cell(part.cell)]) if part.cell >= 0 else -1
        rgba = (*(np.asarray(KIND_COLORS[kind], dtype=np.float64) / 255.0), 1.0)
        layer = _add_part_layer(ms, part, cell_id, rgba, matrix)
        entry = {"name": part.name, "label": row["label"], "kind": kind, "layer": layer, "cell": int(part.cell),
                 "cell_id": cell_id}
        entry.update({k: row[k] for k in ("volume_mm3", "bbox_mm", "neighbours", "bin", "build")})
        made.append(_jsonable(entry))
    _PART_LAYERS.setdefault(ms, {})[source] = [m["layer"] for m in made]
    ms.set_mesh_visibility(source, False)
    ms.set_current_mesh(source)
    report["cells"] = int(tess.n_cells)
    report["layer"] = source
    report["output_dir"] = str(out) if out is not None else None
    report["part_layers"] = made
    return report


def fabrication_layers(ms, layer: int | None = None) -> list[int]:
    """Ids of the part layers ``fabricate`` made from a Tessera layer (default: the current one)."""
    return part_layers(ms, layer, _PART_LAYERS)


def _layer(ms) -> int:
    try:
        return _tessera_layer(ms)
    except TesseraError as exc:  # decompose's message, under this filter's name
        raise TesseraError(re.sub(r"^decompose: ", f"{NAME}: ", str(exc))) from None


def _check_cuts(cuts: str) -> None:
    if cuts in ("all", "fit"):
        return
    if not Path(cuts).is_file():
        raise FilterParameterError(NAME, "cuts", f"must be 'all', 'fit' or an existing cuts file, got {cuts!r}")
    from core.fabrication.cuts import read_cuts

    try:
        read_cuts(cuts)
    except ParameterError as exc:
        raise FilterParameterError(NAME, "cuts", f"cannot be used: {exc}") from exc


def _check_output_dir(output_dir: str) -> Path | None:
    """The folder to write, or None; FilterParameterError before any work when it cannot be written."""
    if output_dir == "":
        return None
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise FilterParameterError(NAME, "output_dir", f"names a file ({output_dir}); give a folder for the parts")
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not os.access(existing, os.W_OK):
        raise FilterParameterError(NAME, "output_dir", f"cannot be written: no write access to {existing}")
    return out


def _from_decompose(exc: ParameterError) -> FilterParameterError:
    err = _decompose_parameter_error(exc)
    return FilterParameterError(NAME, err.parameter, err.detail)


def _parameter_error(exc: ParameterError, volume: tuple) -> Exception:
    """core's ParameterError (FabricateParams, cuts, connectors, packing) as a FilterParameterError
    naming the filter's parameter; a plain ParameterError when none is to blame."""
    message = str(exc)
    if message.startswith("--build-volume"):
        bad = next((n for n, v in zip(_BUILD, volume) if not v > 0), _BUILD[0])
        return FilterParameterError(NAME, bad, f"must be > 0 mm, got {volume[_BUILD.index(bad)]}")
    if "does not fit the build volume" in message:
        smallest = _BUILD[int(np.argmin(volume))]
        return FilterParameterError(NAME, smallest, "(with " + ", ".join(f"{n}={v:g}" for n, v in zip(_BUILD, volume))
                                    + f") is too small: {message}")
    match = re.match(r"--([a-z_-]+)\s+", message)
    if match and match.group(1).replace("-", "_") in ("spacing", "cuts", "connector"):
        return FilterParameterError(NAME, match.group(1).replace("-", "_"), message[match.end():])
    if message.startswith(("cuts file", "cut ")) or "cuts file" in message:
        return FilterParameterError(NAME, "cuts", f"cannot be used here: {message}")
    if message.startswith(("unknown connector", "unknown option", "unknown fit", "unsupported bolt", "unknown bolt",
                           "pin ", "unknown pin", "a bolt", "snap ")) or " connector " in message:
        return FilterParameterError(NAME, "connector", f"cannot be used: {message}")
    return ParameterError(f"{NAME}: {message}")


def _jsonable(value):
    """numpy scalars and arrays, tuples and paths as plain JSON types (recursively)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


__all__ = ["fabricate", "fabrication_layers", "fabrication_report"]
