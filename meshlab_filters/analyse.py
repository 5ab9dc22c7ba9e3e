"""Tessera's stability-analysis filter for pymeshlab: the part layers ``decompose`` added are solved
with linear elasticity against solid skins of the model (``core.analysis.study.run_study``, as
``tessera analyse`` does: gmsh C3D10 tetrahedra, CalculiX), and each part layer shows its
displacement.

    tf.tessellate(ms, cells=8); tf.decompose(ms)
    report = analyse(ms, at=(27, 60, 100), element_size=4.0)   # the study report; part layers coloured

Each part layer is replaced by one with the same label, visibility, transform and ``cell``
attribute (a new layer id: pymeshlab cannot recolour a layer from numpy), its vertex quality and
custom attribute ``displacement`` the magnitude of the displacement (mm) at the nearest point of
the meshed surface, its colours blue (0) to red (the decomposition's largest displacement), as in
``tessera analyse --png``. A part the solver left out (held neither by the fixed region nor by a
bond) gets 0 and grey. The Tessera layer stays current; ``part_layers(ms)`` lists the new ids.
"""

from __future__ import annotations

import tempfile

import numpy as np
from scipy.spatial import cKDTree

from core.analysis.analyse import ELEMENT_SIZE, PREVIEW_ELEMENT_SIZE, Result
from core.analysis.bodies import Body
from core.analysis.loadcase import LoadCase
from core.analysis.material import MATERIALS, material_named
from core.analysis.study import StudyOptions, bodies_of_parts, parse_thicknesses, run_study, study_report, write_report
from core.errors import ParameterError, TesseraError
from core.geometry.distance import closest_points
from core.geometry.part import Part

from .decompose import _PART_LAYERS, part_layers
from .filters import session_of
from .layers import add_layer, custom_scalars, delete_layer, flags_as_names, output_folder, parameter_error, rgba
from .registry import FilterParameterError, Param, tessera_filter

NAME = "analyse"
_FLAGS = {"fix-below": "fix_below", "load": "load", "at": "at", "radius": "radius", "direction": "direction",
          "element-size": "element_size", "material": "material", "compare-skins": "compare_skins"}
#: RGB of a part the solver left out
LEFT_OUT_COLOR = (160, 160, 160)
#: triangles (nearest centres) searched for each vertex's nearest point on the meshed surface
NEAREST = 8


@tessera_filter(
    "Tessera: FEM stability study (tessera analyse: gmsh C3D10, CalculiX) of the part layers decompose added, "
    "against solid skins; colours each part layer by displacement and stores it as per-vertex quality (mm)",
    Param("at", "vec3", "where the force acts, [x, y, z] in mm, on the model's surface (the layer's coordinates)"),
    Param("load", "float", "the force, in N, > 0"),
    Param("radius", "float", "radius of the loaded patch of surface, in mm, > 0"),
    Param("direction", "vec3", "direction of the force (normalised; default down, -z)"),
    Param("fix_below", "float", "hold every node at z <= this, in mm (None: 1 mm above the parts' lowest point)",
          optional=True),
    Param("element_size", "float", "tetrahedra about this size, in mm, > 0"),
    Param("preview", "bool", f"coarse tetrahedra ({PREVIEW_ELEMENT_SIZE:g} mm, overriding element_size) for a "
          "quick look"),
    Param("material", "str", "material (MJF PA12: HP's data sheet)", choices=tuple(MATERIALS)),
    Param("compare_skins", "str", "solid skins to solve beside the decomposition: thicknesses in mm separated by "
          "commas ('1,2'), or 'none'"),
    Param("equal_volume_skin", "bool", "also solve the skin whose volume is the decomposition's"),
    Param("clearance", "float", "the clearance decompose used (mm): shells are bonded to skeleton faces within it "
          "plus 0.3 mm", min=0),
    Param("output_dir", "str", "folder to keep the study in as 'tessera analyse -o DIR' does (report.json, one "
          "folder per configuration with the CalculiX deck and results); '' solves in a temporary folder"),
    Param("png", "bool", "also write output_dir/displacement.png (needs output_dir)"),
)
def analyse(ms, *, at, load=10.0, radius=10.0, direction=(0.0, 0.0, -1.0), fix_below=None,
            element_size=ELEMENT_SIZE, preview=False, material="pa12", compare_skins="none",
            equal_volume_skin=True, clearance=0.4, output_dir="", png=False) -> dict:
    """Solve the current Tessera layer's decomposition (its part layers) and the skins; returns
    ``tessera analyse --json``'s report (``picture`` with ``png``) plus ``layer`` (the Tessera
    layer, still current), ``output_dir`` (or None) and ``part_layers`` ([{"name", "layer",
    "cell_id", "max_displacement_mm", "left_out"}, ...])."""
    try:  # every parameter is checked before any work (core's messages name CLI flags)
        skins = parse_thicknesses(compare_skins)
        options = StudyOptions(skins, equal_volume_skin, PREVIEW_ELEMENT_SIZE if preview else element_size, clearance)
        LoadCase(0.0 if fix_below is None else fix_below, load, at, radius, direction)
    except ParameterError as exc:
        raise _parameter_error(exc) from exc
    out = output_folder(NAME, output_dir, png)
    _check_tools()
    source = _decomposed_layer(ms)
    layers = part_layers(ms, source)
    parts = [_part(ms, layer) for layer in layers]
    bodies = bodies_of_parts(parts)
    ctx = session_of(ms, source).editor.context
    surface = (np.asarray(ctx.input_vertices, dtype=np.float64), np.asarray(ctx.input_faces, dtype=np.int64))
    lowest = min(float(p.vertices[:, 2].min()) for p in parts)
    case = LoadCase(lowest + 1.0 if fix_below is None else fix_below, load, at, radius, direction)
    mat = material_named(material)
    try:  # all of core's work before touching the MeshSet: a failure leaves it as it was
        with tempfile.TemporaryDirectory(prefix="tessera-analyse-") as scratch:
            results = run_study(bodies, surface, case, mat, options, out if out is not None else scratch)
        report = study_report(results, case, mat, options)
        if out is None:  # the decks were solved in a folder that is gone
            for entry in report["configurations"]:
                entry["files"] = {}
        else:
            if png:
                from core.analysis.pictures import render_displacements

                report["picture"] = str(render_displacements(results, out / "displacement.png"))
            write_report(report, out)
    except ParameterError as exc:
        raise _parameter_error(exc) from exc
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: {flags_as_names(str(exc), _FLAGS)}") from exc

    made = _show_displacements(ms, source, layers, parts, results[0])
    report["layer"] = source
    report["output_dir"] = str(out) if out is not None else None
    report["part_layers"] = made
    return report


def surface_values(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values (k,) given at the vertices (k, 3) mm of a triangle surface (j, 3), at the nearest
    point of that surface to each of ``points`` (p, 3) mm (linear on the triangle; the triangles
    with the NEAREST nearest centres are searched)."""
    points = np.asarray(points, dtype=np.float64)
    centres = vertices[triangles].mean(axis=1)
    k = min(NEAREST, len(triangles))
    _, rows = cKDTree(centres).query(points, k=k)
    rows = np.asarray(rows).reshape(len(points), k)
    best = np.full(len(points), np.inf)
    out = np.zeros(len(points))
    for col in range(k):
        tri = triangles[rows[:, col]]
        d2, w = closest_points(points, vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]])
        nearer = d2 < best
        best[nearer] = d2[nearer]
        out[nearer] = (w[nearer] * values[tri[nearer]]).sum(axis=1)
    return out


def _show_displacements(ms, source: int, layers: list[int], parts: list[Part], result: Result) -> list[dict]:
    """Replace each part layer with one coloured by |u| (quality and 'displacement'); returns the
    entries of ``part_layers``. Updates decompose's record of its part layers."""
    from core.analysis.pictures import colour_map

    vertices, triangles, u = result.surface
    left_out = {line.split(": ", 1)[0] for line in result.left_out}
    top = max(result.max_displacement, 1e-300)
    made = []
    for layer, part in zip(layers, parts):
        mesh = ms.mesh(layer)
        visible, matrix = ms.is_mesh_visible(layer), np.asarray(mesh.transform_matrix(), dtype=np.float64)
        out = part.name in left_out
        values = np.zeros(len(part.vertices)) if out else surface_values(part.vertices, vertices, triangles, u)
        colors = np.tile(rgba(LEFT_OUT_COLOR), (len(values), 1)) if out else rgba(colour_map(values, top))
        scalars = custom_scalars(mesh, ["cell"]) | {"displacement": values}
        delete_layer(ms, layer)
        new = add_layer(ms, part.name, part.vertices, part.faces, colors=colors, quality=values, scalars=scalars,
                        matrix=matrix, visible=visible)
        made.append({"name": part.name, "layer": new, "cell_id": int(part.cell),
                     "max_displacement_mm": float(values.max()), "left_out": out})
    _PART_LAYERS.setdefault(ms, {})[source] = [m["layer"] for m in made]
    ms.set_current_mesh(source)
    return made


def _check_tools() -> None:
    """TesseraError before any work when gmsh or CalculiX is missing, saying how to install it."""
    import importlib.util

    from core.analysis.calculix import find_ccx

    if importlib.util.find_spec("gmsh") is None:
        raise TesseraError(f"{NAME}: needs gmsh to make the tetrahedra: pip install gmsh (or 'tessera[fem]')")
    try:
        find_ccx()
    except TesseraError as exc:
        raise type(exc)(f"{NAME}: {exc}") from None


def _decomposed_layer(ms) -> int:
    """The Tessera layer whose decomposition to analyse: the current layer, or the one the
    current part layer came from; TesseraError saying what to do otherwise."""
    if ms.mesh_number() == 0:
        raise TesseraError(f"{NAME}: the MeshSet holds no mesh; load one, run tessellate and decompose first")
    current = ms.current_mesh_id()
    for src in list(_PART_LAYERS.get(ms, {})):
        layers = part_layers(ms, src)
        if layers and (current == src or current in layers):
            return src
    raise TesseraError(f"{NAME}: layer {current} '{ms.current_mesh().label()}' has no decomposition: run tessellate "
                       "and decompose first (analyse solves the part layers decompose adds), or select a Tessera "
                       "layer decompose ran on with ms.set_current_mesh(id)")


def _part(ms, layer: int) -> Part:
    """A part layer as a Part (its label, vertices and faces in the layer's coordinates, mm)."""
    mesh = ms.mesh(layer)
    if not mesh.is_compact():
        mesh.compact()
    v, f = np.asarray(mesh.vertex_matrix(), dtype=np.float64), np.asarray(mesh.face_matrix(), dtype=np.int64)
    cell = custom_scalars(mesh, ["cell"]).get("cell")
    return Part(mesh.label(), v, f, int(cell[0]) if cell is not None and len(cell) else -1, Body("", v, f).volume)


def _parameter_error(exc: ParameterError) -> FilterParameterError:
    message = str(exc)
    fallback = ("at" if message.startswith("the load point") else "fix_below" if "fixed region" in message
                else "compare_skins" if "skin" in message else "element_size")
    if message.startswith("the load point"):  # names --radius as the limit, but the point is off
        return FilterParameterError(NAME, "at", flags_as_names(message, _FLAGS))
    return parameter_error(NAME, exc, _FLAGS, fallback)


__all__ = ["analyse", "surface_values"]
