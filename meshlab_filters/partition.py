"""Tessera's support-free partition filter for pymeshlab: the current layer (a closed model, mm) is
split into parts that each print without support (``core.partition.partition``, the same as
``tessera partition``), and every part becomes a layer.

    report = partition(ms, build_x=220, build_y=220, build_z=250)   # layers 'spot_part_00', ...
    report = partition(ms, position="model", output_dir="parts")   # as assembled; also writes parts/

Each part layer is a closed solid, coloured like the part in ``tessera partition --png``'s preview,
with the per-vertex custom scalar attribute ``part`` (the part's number). By default
(``position="print"``) its vertices are the part in its print orientation, exactly as the CLI
writes ``parts/part_KK.stl`` (print direction +z, lowest point on z = 0, box corner at x = y = 0),
so a layer saved from MeshLab goes straight to a slicer; the parts would all stand on one corner,
so each layer's transform matrix moves it along x beside the previous one (a display offset only,
not in the vertices). With ``position="model"`` the parts are where they are in the model, with
the source's transform, to see the split. The source stays current and is hidden; running
``partition`` again on it replaces the part layers it made before.
"""

from __future__ import annotations

import weakref

import numpy as np

from core.errors import ParameterError, TesseraError
from core.output.colors import palette
from core.partition.files import report as partition_report
from core.partition.files import write_partition
from core.partition.params import PartitionParams
from core.partition.partition import partition as _core_partition

from .decompose import _drop_parts, part_layers
from .filters import _current_surface, layer_stem, pymeshlab
from .layers import add_layer, output_folder, parameter_error, rgba
from .registry import FilterParameterError, Param, tessera_filter

NAME = "partition"
POSITIONS = ("print", "model")
_BUILD = ("build_x", "build_y", "build_z")
_FLAGS = {"overhang": "overhang", "runs": "runs", "seed": "seed", "connector": "connector"}
#: x gap (mm) between part layers laid out side by side in print position
LAYOUT_GAP = 10.0
#: RGB of loose pins' layers
PIN_COLOR = (190, 190, 196)

# MeshSet -> {source layer id: ids of the part layers partition made from it}
_PART_LAYERS: "weakref.WeakKeyDictionary[pymeshlab.MeshSet, dict[int, list[int]]]" = weakref.WeakKeyDictionary()


@tessera_filter(
    "Tessera: split the current layer (a closed model, mm) into parts that print without support "
    "(tessera partition); adds one layer per part (<name>_part_00, ...) with a per-vertex 'part' attribute, "
    "in print orientation or model position, and writes the CLI's files when output_dir is given",
    Param("overhang", "float", "smallest angle (degrees) between a downward surface and the build plate that "
          "prints without support; 0 < overhang < 90", min=0, max=90),
    Param("build_x", "float", "printer build volume along x, in mm (all three or none: no size limit)",
          min=0, optional=True),
    Param("build_y", "float", "printer build volume along y, in mm", min=0, optional=True),
    Param("build_z", "float", "printer build volume along z, in mm", min=0, optional=True),
    Param("runs", "int", "Monte Carlo runs of the skeleton decomposition", min=1, max=100000),
    Param("seed", "int", "random seed of the runs; equal seeds give equal parts", min=0),
    Param("connector", "str", "connector across each cut: 'pin', 'snap', 'bolt:M3', ... or 'none' "
          "(see core.fabrication.connectors.parse_connector)"),
    Param("position", "str", "where the part layers are: 'print' (each in its print orientation on z = 0, as "
          "the CLI's STL files; laid out along x by the layer's matrix) or 'model' (as assembled)",
          choices=POSITIONS),
    Param("output_dir", "str", "folder to write as 'tessera partition -o DIR' does (parts/*.stl, report.json, "
          "skeleton.obj); '' writes nothing"),
    Param("png", "bool", "also write output_dir/preview.png (needs output_dir)"),
)
def partition(ms, *, overhang=45.0, build_x=None, build_y=None, build_z=None, runs=200, seed=0, connector="none",
              position="print", output_dir="", png=False) -> dict:
    """Partition the current layer; returns the report ``core.partition.files`` writes (with the
    files' paths when ``output_dir`` is given) plus ``layer`` (the source, still current),
    ``position``, ``output_dir`` (or None) and ``part_layers`` ([{"name", "label", "kind", "layer",
    "part", "volume_mm3", "support_free"}, ...], parts then loose pins)."""
    params = _params(overhang, (build_x, build_y, build_z), runs, seed, connector)
    out = output_folder(NAME, output_dir, png)
    mesh = _current_surface(ms, NAME)
    source = ms.current_mesh_id()
    try:  # all of core's work before touching the MeshSet: a failure leaves it as it was
        P = _core_partition(mesh.vertices, mesh.faces, params)
        report = write_partition(P, out, png=png) if out is not None else partition_report(P)
    except ParameterError as exc:
        raise parameter_error(NAME, exc, _FLAGS, "connector") from exc
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: {exc}") from exc

    stem = layer_stem(ms.current_mesh().label())
    model_matrix = np.asarray(ms.current_mesh().transform_matrix(), dtype=np.float64)
    colors = palette(max(len(P.parts), 1))
    _drop_parts(ms, source, _PART_LAYERS)
    made, shift = [], 0.0
    for entry, p in zip(report["parts"], P.parts):
        if position == "print" and p.placement is not None:
            vertices, matrix = p.placement.apply(p.vertices), _along_x(shift)
            shift += float(p.placement.size[0]) + LAYOUT_GAP
        else:
            vertices, matrix = p.vertices, model_matrix
        n = len(vertices)
        layer = add_layer(ms, f"{stem}_{entry['name']}", vertices, p.faces,
                          colors=np.tile(rgba(colors[p.id % len(colors)]), (n, 1)),
                          scalars={"part": np.full(n, float(p.id))}, matrix=matrix)
        made.append({"name": entry["name"], "label": f"{stem}_{entry['name']}", "kind": "part", "layer": layer,
                     "part": int(p.id), "volume_mm3": entry["volume_mm3"], "support_free": entry["support_free"]})
    for name, v, f in P.loose:  # pins printed apart: in model coordinates, as the CLI writes them
        layer = add_layer(ms, f"{stem}_{name}", v, f, colors=np.tile(rgba(PIN_COLOR), (len(v), 1)),
                          scalars={"part": np.full(len(v), -1.0)}, matrix=model_matrix)
        made.append({"name": name, "label": f"{stem}_{name}", "kind": "pin", "layer": layer, "part": -1,
                     "volume_mm3": None, "support_free": None})
    _PART_LAYERS.setdefault(ms, {})[source] = [m["layer"] for m in made]
    ms.set_mesh_visibility(source, False)
    ms.set_current_mesh(source)
    report["layer"] = source
    report["position"] = position
    report["output_dir"] = str(out) if out is not None else None
    report["part_layers"] = made
    return report


def partition_layers(ms, layer: int | None = None) -> list[int]:
    """Ids of the part layers ``partition`` made from a layer (default: the current one)."""
    return part_layers(ms, layer, _PART_LAYERS)


def _params(overhang: float, volume: tuple, runs: int, seed: int, connector: str) -> PartitionParams:
    """PartitionParams, or a FilterParameterError naming the parameter (before any work)."""
    given = [v is not None for v in volume]
    if any(given) and not all(given):
        missing = _BUILD[given.index(False)]
        raise FilterParameterError(NAME, missing, f"is needed with {', '.join(n for n, g in zip(_BUILD, given) if g)}: "
                                   "give all three of build_x, build_y, build_z (mm), or none for no size limit")
    for name, v in zip(_BUILD, volume):
        if v is not None and not v > 0:
            raise FilterParameterError(NAME, name, f"must be > 0 mm, got {v!r}")
    try:
        return PartitionParams(overhang=overhang, build_volume=tuple(volume) if all(given) else None, runs=runs,
                               seed=seed, connector=connector)
    except ParameterError as exc:
        raise parameter_error(NAME, exc, _FLAGS, "connector") from exc


def _along_x(shift: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[0, 3] = shift
    return matrix


__all__ = ["partition", "partition_layers"]
