"""Tessera's filters for pymeshlab (see docs/meshlab.md).

    import pymeshlab, meshlab_filters as tf
    ms = pymeshlab.MeshSet(); ms.load_new_mesh("spot.obj")
    tf.tessellate(ms, cells=30)          # adds layer 'spot_cells': 'cell' attribute, colours, quality
    tf.edit(ms, ops=[{"op": "remove", "cell": 4}])
    tf.relax(ms, iterations=2)
    tf.decompose(ms)                     # one layer per part: skeleton, shell_000, ...
    tf.fabricate(ms, output_dir="fab")   # one layer per numbered part: shell_1, junction_1-2-5, ...; fab/
    tf.analyse(ms, at=(0, 0, 150))       # FEM of decompose's parts: displacement as colour and quality
    tf.partition(ms)                     # support-free parts of a closed model: <name>_part_00, ...
    tf.paths(ms)                         # nonplanar print paths: an edge layer and a segmentation layer
    tf.export_project(ms, "spot.mlp")    # a MeshLab project, one PLY per layer

Importing this package imports pymeshlab, which cannot share a process with FreeCAD.
"""

from .filters import (CELL_ATTRIBUTE, LAYER_SUFFIX, Session, edit, editor_of, forget, relax, session_of,
                      tessellate, tessera_layers)
from .decompose import decompose, part_layers
from .fabricate import fabricate, fabrication_layers, fabrication_report
from .partition import partition, partition_layers
from .paths import paths, paths_layers
from .analyse import analyse
from .project import export_project, layer_ids, save_layer_ply
from .registry import (FILTERS, FilterParameterError, FilterSpec, Param, format_filter_list, get_filter, load_all,
                       tessera_filter)
from .runner import ScriptError, UnknownFilterError, read_script, run_script

FILTER_NAMES = tuple(load_all())

__all__ = [
    "CELL_ATTRIBUTE", "FILTERS", "FILTER_NAMES", "FilterParameterError", "FilterSpec", "LAYER_SUFFIX", "Param",
    "ScriptError", "Session", "UnknownFilterError", "analyse", "decompose", "edit", "editor_of", "export_project",
    "fabricate", "fabrication_layers", "fabrication_report", "forget",
    "format_filter_list", "get_filter", "layer_ids", "load_all", "part_layers", "partition", "partition_layers",
    "paths", "paths_layers", "read_script", "relax", "run_script",
    "save_layer_ply", "session_of", "tessellate", "tessera_filter", "tessera_layers",
]
