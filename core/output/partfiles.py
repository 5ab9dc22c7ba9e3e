"""A decomposition on disk: DIR/skeleton.stl (or one file per piece), DIR/shells/shell_XXX.stl,
DIR/report.json and a preview picture. Every file is written atomically."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic import write_text
from .colors import cell_colors
from ..decomposition.decompose import Decomposition
from .export import write_stl

SKELETON_COLOR = (190, 190, 196)


def write_decomposition(dec: Decomposition, folder: str | Path, png: bool = True) -> dict:
    """Write the parts, the report (returned, with the files' paths) and a preview."""
    out = Path(folder)
    files = {}
    for part in dec.skeleton:
        files[part.name] = str(write_stl(out / f"{part.name}.stl", part.vertices, part.faces, part.name))
    for part in dec.shells:
        files[part.name] = str(write_stl(out / "shells" / f"{part.name}.stl", part.vertices, part.faces, part.name))
    for part in dec.solids:
        files[part.name] = str(write_stl(out / "solids" / f"{part.name}.stl", part.vertices, part.faces, part.name))
    report = dec.report()
    for entry in report["parts"]:
        entry["file"] = files[entry["name"]]
    if png:
        report["preview"] = str(render_decomposition(dec, out / "preview.png"))
    write_text(out / "report.json", json.dumps(report, indent=1))
    report["report"] = str(out / "report.json")
    return report


def render_decomposition(dec: Decomposition, path: Path) -> Path:
    """Four views of the parts: shells in their cells' colours, the skeleton grey."""
    from .render import render_views

    colors = cell_colors(dec.tessellation.adjacency, dec.tessellation.n_cells)
    verts, faces, fcol, offset = [], [], [], 0
    for part in dec.parts:
        verts.append(part.vertices)
        faces.append(part.faces + offset)
        offset += len(part.vertices)
        color = SKELETON_COLOR if part.cell < 0 else colors[part.cell][:3]
        fcol.append(np.tile(np.asarray(color, dtype=np.float64), (len(part.faces), 1)))
    title = f"{len(dec.shells)} shells + skeleton ({dec.params.steps if not dec.params.mould else 0} steps)"
    return render_views(np.concatenate(verts), np.concatenate(faces), None, path, title=title,
                        face_colors=np.concatenate(fcol))
