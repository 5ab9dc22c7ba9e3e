"""MeshLab projects: an ``.mlp`` file with one PLY per layer beside it.

The ``.mlp`` format (what MeshLab writes and ``MeshSet.load_project`` reads)::

    <!DOCTYPE MeshLabDocument>
    <MeshLabProject>
     <MeshGroup>
      <MLMesh label="spot_cells" filename="spot_1_spot_cells.ply" visible="1" idInFile="-1">
       <MLMatrix44>
    1 0 0 0
    0 1 0 0
    0 0 1 0
    0 0 0 1
    </MLMatrix44>
      </MLMesh>
     </MeshGroup>
     <RasterGroup/>
    </MeshLabProject>

``filename`` is relative to the project's folder; the matrix is the layer's transform, row by
row. Every file is written atomically (a temporary file beside it, then one rename), the PLYs
first and the project last, so a project never names a missing or half-written file.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from core.atomic import atomic_path, write_text

from .filters import layer_stem
from .registry import FilterParameterError, Param, tessera_filter


@tessera_filter(
    "Tessera: write the MeshSet as a MeshLab project (.mlp) with one PLY per layer beside it "
    "(vertex colours, quality and custom attributes such as 'cell' kept)",
    Param("path", "path", "the project file to write", suffix=".mlp"),
)
def export_project(ms, path) -> dict:
    """Write every layer of ``ms`` as ``<stem>_<id>_<label>.ply`` beside ``path`` and the project.

    Returns {"project": path, "layers": [{"id", "label", "file", "visible"}, ...]}.
    """
    target = Path(path)
    if target.is_dir():
        raise FilterParameterError("export_project", "path", f"names a folder ({path}); give a .mlp file name")
    if ms.mesh_number() == 0:
        raise FilterParameterError("export_project", "path", "cannot be written: the MeshSet holds no mesh")
    folder = target.parent if str(target.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    current = ms.current_mesh_id()
    layers = []
    try:
        for layer in layer_ids(ms):
            mesh = ms.mesh(layer)
            name = f"{target.stem}_{layer}_{_safe(mesh.label())}.ply"
            save_layer_ply(ms, layer, folder / name)
            layers.append({"id": layer, "label": mesh.label(), "file": name, "visible": ms.is_mesh_visible(layer),
                           "matrix": np.asarray(mesh.transform_matrix(), dtype=np.float64)})
    finally:
        ms.set_current_mesh(current)
    write_text(target, project_xml(layers))
    for entry in layers:
        del entry["matrix"]
    return {"project": str(target), "layers": layers}


def layer_ids(ms) -> list[int]:
    """Ids of the MeshSet's layers in order (ids are never reused, so they may have gaps)."""
    ids, probe = [], 0
    while len(ids) < ms.mesh_number():
        if ms.mesh_id_exists(probe):
            ids.append(probe)
        probe += 1
    return ids


def save_layer_ply(ms, layer: int, path: str | os.PathLike) -> Path:
    """Save one layer as a binary PLY (colours, quality, custom attributes), atomically.

    Makes ``layer`` the current mesh (pymeshlab saves only the current one).
    """
    path = Path(path)
    ms.set_current_mesh(layer)
    mesh = ms.current_mesh()
    options = {"binary": True, "save_vertex_color": bool(mesh.has_vertex_color()),
               "save_vertex_quality": bool(mesh.has_vertex_scalar()),
               "save_face_color": bool(mesh.has_face_color()), "save_face_quality": bool(mesh.has_face_scalar()),
               "save_textures": False}
    # custom attributes are save options named __ca_vs__<name> (vertex scalar), __ca_vp__ (point), ...
    options |= {k: True for k in ms.filter_parameter_values("ply") if k.startswith("__ca_")}
    with atomic_path(path, suffix=".ply") as tmp:
        ms.save_current_mesh(str(tmp), **options)
    return path


def project_xml(layers: list[dict]) -> str:
    """The ``.mlp`` text for layers given as dicts with label, file, visible and matrix (4, 4)."""
    out = ["<!DOCTYPE MeshLabDocument>", "<MeshLabProject>", " <MeshGroup>"]
    for entry in layers:
        matrix = np.asarray(entry.get("matrix", np.eye(4)), dtype=np.float64).reshape(4, 4)
        rows = "\n".join(" ".join(f"{x:.17g}" for x in row) + " " for row in matrix)
        out.append(f"  <MLMesh label={quoteattr(entry['label'])} filename={quoteattr(entry['file'])} "
                   f"visible=\"{1 if entry.get('visible', True) else 0}\" idInFile=\"-1\">")
        out.append(f"   <MLMatrix44>\n{rows}\n</MLMatrix44>")
        out.append("  </MLMesh>")
    out += [" </MeshGroup>", " <RasterGroup/>", "</MeshLabProject>", ""]
    return "\n".join(out)


def _safe(label: str) -> str:
    """A layer label as a file-name part: mesh suffixes dropped, odd characters as '_'."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", layer_stem(label)).strip("._") or "layer"
    return stem[:60]


__all__ = ["export_project", "layer_ids", "project_xml", "save_layer_ply"]
