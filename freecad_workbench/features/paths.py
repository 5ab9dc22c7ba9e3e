"""The Paths feature: nonplanar print paths over a mesh or a Decomposition's surfaces (issue 24).

An ``App::DocumentObjectGroupPython`` whose proxy is :class:`Paths`. ``Source`` links a mesh
object (``Mesh::Feature``) or a Tessera Decomposition; ``Surface`` says what is sliced (``input``:
the mesh, or the decomposed surface; on a decomposition also ``shells``, each shell's outer face
on its own, or ``skeleton-top``, the skeleton's band). Each surface goes through
``core.paths.sources.slice_surface`` (``core.paths.slicer.slice_paths``), and the feature keeps:

===========  ====================================================================================
``Layers``   one ``Part::Feature`` per layer: a compound of one wire per polyline (closed where
             the path closes), mm; in a group per surface (``shells``) and per part
             (``PartitionSaddles``) where there are several
``Targets``  one ``Part::Feature`` per upper target (a vertex, or a wire along a polyline or
             loop), suggested by the engine on the first run of each surface (or read from
             ``TargetsFile``); then they are the targets: move one (its ``Placement``), delete
             one, or add a point (any object with a Shape) to the group, and a recompute slices
             again with the targets as they are now (each point projected onto the surface)
===========  ====================================================================================

Parameters: ``Surface``, ``Base``, ``LayerHeight``, ``MinHeight``, ``MaxHeight`` (mm), ``Union``,
``Radius`` (mm, 0: the engine's default), ``PartitionSaddles``, ``TargetsFile``. Results:
``Status`` (layers, path length, layer height min/mean/max, warnings), ``LayerCount``,
``PathLength``, ``LayerHeightMin/Mean/Max``, ``Warnings``, ``Report`` (JSON), ``Seconds``.

Like the other stages (``decomposition.CachedStage``), ``execute`` slices only when the inputs
changed (the source, the parameters, the targets' geometry); the engine's results are a
run-time cache (:meth:`Paths.core`). Do not rename this module or the class: saved documents
name them.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from typing import Dict

import FreeCAD

from freecad_workbench.features.base import HIDDEN, READ_ONLY, PropertySpec, proxy_of, rename_options
from freecad_workbench.features.decomposition import (
    CachedStage, child_key, file_digest, mm, property_names, set_color, set_info, sync_children,
)

TYPE = "Tessera::Paths"
GROUP = "Paths"
RESULT_GROUP = "Paths Result"
_HASH_VERSION = 1

SURFACES = ("input", "shells", "skeleton-top")
UNIONS = ("min", "smooth", "chamfer", "stairs")
#: A moved target may lie this share of the surface's diagonal off it; it is projected onto it.
TARGET_REACH = 0.05
TARGET_COLOR = (0.9, 0.1, 0.1)
#: Warnings printed to the Report view (all are in ``Warnings``).
SHOWN_WARNINGS = 8
LAYERS_KEY, TARGETS_KEY = "layers", "targets"

PROPERTIES = (
    PropertySpec("App::PropertyLink", "Source", GROUP,
                 "The mesh object, or the Tessera Decomposition, whose surface is sliced"),
    PropertySpec("App::PropertyEnumeration", "Surface", GROUP,
                 "What is printed: input (the mesh, or the decomposed surface), shells (each shell's outer "
                 "face on its own) or skeleton-top (the skeleton's band); the last two need a Decomposition",
                 "input", SURFACES),
    PropertySpec("App::PropertyString", "Base", GROUP,
                 "Where the paths start: auto (the lowest boundary loop; on a closed mesh the points near "
                 "z-min), zmin, or a JSON file of points/polylines (mm) or vertex ids", "auto"),
    PropertySpec("App::PropertyLength", "LayerHeight", GROUP, "Mean layer height", 1.4),
    PropertySpec("App::PropertyLength", "MinHeight", GROUP, "Smallest layer height without a warning", 0.6),
    PropertySpec("App::PropertyLength", "MaxHeight", GROUP, "Largest layer height without a warning", 2.0),
    PropertySpec("App::PropertyEnumeration", "Union", GROUP,
                 "How the distances of several upper targets combine", "min", UNIONS),
    PropertySpec("App::PropertyLength", "Radius", GROUP,
                 "Blend radius of the smooth, chamfer and stairs unions (0: a fifth of the largest mean "
                 "distance of a target from the base)", 0.0),
    PropertySpec("App::PropertyBool", "PartitionSaddles", GROUP,
                 "Cut the surface at the isolines through saddles into parts printed one after the other, "
                 "each with its own evenly spaced layers", False),
    PropertySpec("App::PropertyFile", "TargetsFile", GROUP,
                 "A targets file (JSON, as tessera paths --targets) read when a surface has no target "
                 "objects yet; afterwards the objects in Targets are the targets"),
    PropertySpec("App::PropertyString", "Status", RESULT_GROUP, "Outcome of the last recompute", "",
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "LayerCount", RESULT_GROUP, "Number of layers (all surfaces)", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "PathLength", RESULT_GROUP, "Length of all paths", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "LayerHeightMin", RESULT_GROUP, "Smallest layer height", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "LayerHeightMean", RESULT_GROUP, "Mean layer height", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "LayerHeightMax", RESULT_GROUP, "Largest layer height", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyStringList", "Warnings", RESULT_GROUP,
                 "Layer heights outside [MinHeight, MaxHeight], gaps (one line each)", [], mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyString", "Report", RESULT_GROUP,
                 "The engine's report (JSON): options, layers, targets, saddles, coverage, timings", "",
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "Seconds", RESULT_GROUP, "Time of the last slicing, s", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "Runs", RESULT_GROUP, "How many times the engine ran (diagnostics)",
                 0, mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "InputHash", RESULT_GROUP,
                 "Hash of the source, parameters and targets of the results", "", mode=HIDDEN, output=True),
)

_OPTION_NAMES = (("--layer-height", "LayerHeight"), ("--min-height", "MinHeight"),
                 ("--max-height", "MaxHeight"), ("--union", "Union"), ("--radius", "Radius"),
                 ("--base", "Base"), ("--targets", "Targets"), ("--partition-saddles", "PartitionSaddles"),
                 ("--surface", "Surface"))


def _rename(message: str) -> str:
    return property_names(rename_options(message, _OPTION_NAMES))


def options(obj, targets: str | None = None):
    """The ``core.paths.slicer.PathsOptions`` of a Paths object (raises ParameterError)."""
    from core.errors import ParameterError
    from core.paths.slicer import PathsOptions

    base = str(obj.Base).strip() or "auto"
    if base not in ("auto", "zmin") and not os.path.isfile(base):
        raise ParameterError(f"Base {base!r} is neither auto, zmin nor an existing file; give one of them")
    radius = mm(obj.Radius)
    opts = PathsOptions(base=base, targets=targets, layer_height=mm(obj.LayerHeight),
                        min_height=mm(obj.MinHeight), max_height=mm(obj.MaxHeight), union=str(obj.Union),
                        radius=radius if radius > 0 else None, partition_saddles=bool(obj.PartitionSaddles))
    opts.check()
    return opts


# --------------------------------------------------------------------------- the source


def _is_mesh(src) -> bool:
    return hasattr(getattr(src, "Mesh", None), "Topology")


def upstream(obj):
    """(kind, source object): ``"mesh"`` or ``"decomposition"``; raises TesseraError."""
    from core.errors import TesseraError

    from freecad_workbench.features.decomposition import is_decomposition

    src = obj.Source
    if src is None:
        raise TesseraError("no source: set Source to a mesh object or a Tessera Decomposition")
    if is_decomposition(src):
        if not src.InputHash or str(src.Status).startswith("error"):
            raise TesseraError(f"{src.Label} has no parts ({src.Status or 'not computed'}); recompute it first")
        return "decomposition", src
    if _is_mesh(src):
        if str(obj.Surface) != "input":
            raise TesseraError(f"Surface {obj.Surface} needs a Tessera Decomposition as Source ({src.Label} is a "
                               "mesh); set Surface to input, or link a Decomposition")
        return "mesh", src
    raise TesseraError(f"Source {src.Label!r} is neither a mesh object nor a Tessera Decomposition")


def _mesh_surface(src):
    """The ``PathSurface`` ``input`` of a mesh object (cleaned by ``core.mesh.intake``)."""
    from core.mesh.intake import from_arrays
    from core.paths.sources import PathSurface

    from freecad_workbench.features.meshconv import mesh_arrays

    vertices, faces = mesh_arrays(src.Mesh)
    mesh = from_arrays(vertices, faces, source=src.Label)
    return PathSurface("input", "input", mesh.vertices, mesh.faces)


def source_key(obj, current: bool) -> str:
    """What the surfaces depend on: the mesh's points and facets, or the decomposition's hash."""
    kind, src = upstream(obj)
    if kind == "decomposition":
        from freecad_workbench.features import decomposition as _dec

        return "dec:" + (_dec.input_hash(src) if current else src.InputHash)
    from core.mesh.intake import mesh_fingerprint

    from freecad_workbench.features.meshconv import mesh_arrays

    return "mesh:" + mesh_fingerprint(*mesh_arrays(src.Mesh))


def path_surfaces(obj) -> list:
    """The ``core.paths.sources.PathSurface`` list the feature slices."""
    from core.paths.sources import surfaces

    kind, src = upstream(obj)
    if kind == "mesh":
        return [_mesh_surface(src)]
    return surfaces(src.Proxy.core(src), str(obj.Surface))


# --------------------------------------------------------------------------- targets


def _group(obj, key: str):
    return next((c for c in obj.Group if child_key(c) == key), None)


def target_objects(obj, surface_names=None) -> Dict[str, list]:
    """surface name -> the objects of the Targets group that are its targets (in group order).
    An object without ``TargetSurface`` (one the user added) belongs to the only surface."""
    group = _group(obj, TARGETS_KEY)
    out: Dict[str, list] = {}
    for child in (group.Group if group is not None else []):
        if not hasattr(child, "Shape"):
            continue
        name = getattr(child, "TargetSurface", None)
        if name is None:
            if surface_names is None or len(surface_names) != 1:
                continue
            name = surface_names[0]
        out.setdefault(str(name), []).append(child)
    return out


def _project(points, surface):
    """points (k, 3) mm onto the surface's nearest points; (projected (k, 3), distances (k,))."""
    import numpy as np

    from core.geometry.distance import TriangleDistance, closest_points

    tri = surface.vertices[surface.faces]
    rows = TriangleDistance(tri, k=16).nearest_rows(points)
    k = rows.shape[1]
    p = np.repeat(points, k, axis=0)
    t = tri[rows.ravel()]
    d2, w = closest_points(p, t[:, 0], t[:, 1], t[:, 2])
    best = np.argmin(d2.reshape(-1, k), axis=1)
    pick = np.arange(len(points)) * k + best
    q = np.einsum("ij,ijk->ik", w[pick], t[pick])
    return q, np.sqrt(d2[pick])


def target_items(objs, surface) -> list:
    """The targets file entries (``core.paths.targets.read_sources``) of target objects, their
    points projected onto ``surface`` (mm): a vertex -> a point, one wire -> a polyline, anything
    else -> the mesh vertices nearest its points. Raises ParameterError for a target far off it."""
    import numpy as np
    from scipy.spatial import cKDTree

    from core.errors import ParameterError

    diag = float(np.linalg.norm(np.ptp(surface.vertices, axis=0)))
    items = []
    for o in objs:
        shape = o.Shape
        wires = shape.Wires
        if len(wires) == 1 and len(shape.Edges) == len(wires[0].Edges):
            w = wires[0]
            pts = [v.Point for v in w.OrderedVertexes] + ([w.OrderedVertexes[0].Point] if w.isClosed() else [])
            form = "polyline"
        else:
            pts = [v.Point for v in shape.Vertexes]
            form = "point" if len(pts) == 1 else "vertices"
        if not pts:
            raise ParameterError(f"target {o.Label} has no points; give it a vertex or a wire, or delete it")
        p = np.array([(v.x, v.y, v.z) for v in pts], dtype=np.float64)
        q, d = _project(p, surface)
        far = int(np.argmax(d))
        if d[far] > TARGET_REACH * diag:
            x = p[far]
            raise ParameterError(f"target {o.Label}: its point ({x[0]:.1f}, {x[1]:.1f}, {x[2]:.1f}) mm lies "
                                 f"{d[far]:.1f} mm off the surface {surface.name} (at most {TARGET_REACH * diag:.1f} "
                                 "mm is projected onto it); move it onto the surface")
        q = np.round(q, 9)
        if form == "point":
            items.append(q[0].tolist())
        elif form == "polyline":
            items.append({"points": q.tolist()})
        else:
            ids = np.unique(cKDTree(surface.vertices).query(q)[1])
            items.append({"vertices": [int(i) for i in ids]})
    return items


def _chain(seg):
    """The points (k, 3) of segments (s, 2, 3) that chain into one polyline or loop, in order
    (a loop repeats its first point), or None."""
    import numpy as np

    keys = {}
    ends = np.array([[keys.setdefault(tuple(np.round(p, 9)), len(keys)) for p in pair] for pair in seg.tolist()])
    n = len(keys)
    nbr = [[] for _ in range(n)]
    for a, b in ends.tolist():
        nbr[a].append(b)
        nbr[b].append(a)
    if any(len(x) > 2 for x in nbr) or n < 2:
        return None
    start = next((i for i in range(n) if len(nbr[i]) == 1), 0)
    order, prev = [start], -1
    while True:
        nxt = [x for x in nbr[order[-1]] if x != prev]
        if not nxt or nxt[0] == start:
            break
        prev = order[-1]
        order.append(nxt[0])
    if len(order) != n:
        return None
    point = {i: p for p, i in keys.items()}
    pts = [point[i] for i in order]
    return pts + [pts[0]] if len(nbr[start]) == 2 else pts


def target_shape(source):
    """A Part shape of a ``core.paths.targets.Source``: its point, its segments as one polygon
    (a loop closed) where they chain, else a compound of its edges and points."""
    import numpy as np
    import Part

    V = FreeCAD.Vector
    seg = np.asarray(source.segments, dtype=np.float64).reshape(-1, 2, 3)
    long = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) > 1e-9
    points = np.unique(seg[~long, 0], axis=0)
    if not long.any() and len(points) == 1:
        return Part.Vertex(V(*points[0].tolist()))
    pts = _chain(seg[long]) if long.any() and not (~long).any() else None
    if pts is not None:
        return Part.makePolygon([V(*p) for p in pts])
    return Part.Compound([Part.LineSegment(V(*a), V(*b)).toShape() for a, b in seg[long].tolist()]
                         + [Part.Vertex(V(*p)) for p in points.tolist()])


def _new_target(shape, surface_name: str, name: str, kind: str):
    def fill(child) -> None:
        if child.Shape.isNull():   # made now: later the user's placement and shape are kept
            child.Shape = shape
        set_info(child, TargetSurface=surface_name, TargetName=str(name), TargetKind=str(kind))
        _view(child, TARGET_COLOR, point_size=8.0, line_width=3.0)

    return fill


def _keep(child) -> None:
    """An existing target: left as the user has it."""


def publish_targets(obj, pairs, given=None):
    """The ``Targets`` group's spec: target objects for each sliced surface that has none (the
    engine's targets, or ``given``: surface name -> Part shapes); the existing ones (moved, or of
    surfaces not sliced now) stay as they are."""
    group = _group(obj, TARGETS_KEY)
    have = target_objects(obj, [s.name for s, _ in pairs])
    specs = []
    if group is not None:
        for child in group.Group:
            key = child_key(child)
            if key is not None:
                specs.append((key, child.TypeId, child.Label, _keep))
    for surface, result in pairs:
        if surface.name in have:
            continue
        for i, src in enumerate(result.targets):
            specs.append((f"{surface.name}:{i}", "Part::Feature", f"target_{surface.name}_{i}",
                          _new_target(target_shape(src), surface.name, src.name, src.kind)))
    for name, shapes in (given or {}).items():
        for i, shape in enumerate(shapes):
            specs.append((f"{name}:{i}", "Part::Feature", f"target_{name}_{i}", _new_target(shape, name, f"target {i}",
                                                                                         "given")))

    def fill(g) -> None:
        sync_children(g, specs, f"{obj.Name}_t")

    return (TARGETS_KEY, "App::DocumentObjectGroup", "Targets", fill)


def targets_payload(obj, surfaces) -> Dict[str, list]:
    """surface name -> its targets' file entries (empty: none yet, the engine suggests them)."""
    found = target_objects(obj, [s.name for s in surfaces])
    return {s.name: target_items(found[s.name], s) for s in surfaces if found.get(s.name)}


# --------------------------------------------------------------------------- shapes


def layer_shape(layer):
    """A compound of one wire per polyline of a ``core.paths.slicer.Layer`` (closed ones closed)."""
    import Part

    wires = []
    for pl in layer.polylines:
        pts = [FreeCAD.Vector(*p) for p in pl.points.tolist()]
        if pl.closed and len(pts) > 2:
            pts.append(pts[0])
        wires.append(Part.makePolygon(pts))
    return Part.Compound(wires)


def _view(child, rgb, point_size=None, line_width=None) -> None:
    """Line and point colour (and sizes) of a generated wire or point, when the GUI is up."""
    set_color(child, rgb)
    vobj = getattr(child, "ViewObject", None) if FreeCAD.GuiUp else None
    if vobj is None:
        return
    try:
        vobj.LineColor = vobj.PointColor = tuple(rgb)
        if line_width:
            vobj.LineWidth = line_width
        if point_size:
            vobj.PointSize = point_size
    except Exception:
        pass


def _layer_fill(layer, index: int, options):
    def fill(child) -> None:
        import numpy as np

        from core.paths.files import height_colors

        child.Shape = layer_shape(layer)
        h = layer.heights
        mean = float(h.mean()) if len(h) else 0.0
        set_info(child, LayerIndex=int(index), LayerPart=int(layer.part), Level=float(layer.level),
                 Polylines=int(len(layer.polylines)), LayerLength=float(layer.length),
                 HeightMin=float(h.min()) if len(h) else 0.0, HeightMean=mean,
                 HeightMax=float(h.max()) if len(h) else 0.0)
        rgb = height_colors(np.array([mean]), options.min_height, options.max_height)[0] / 255.0
        _view(child, tuple(float(c) for c in rgb), line_width=2.0)

    return fill


def _group_spec(key: str, label: str, children, prefix: str):
    def fill(group) -> None:
        sync_children(group, children, prefix)

    return (key, "App::DocumentObjectGroup", label, fill)


def layer_specs(pairs, prefix: str) -> list:
    """The children of ``Layers``: layer compounds, in groups per surface and part where there
    are several."""
    out = []
    for surface, result in pairs:
        parts: Dict[int, list] = {}
        for k, layer in enumerate(result.layers):
            parts.setdefault(int(layer.part), []).append(
                (f"{surface.name}:{k}", "Part::Feature", f"layer_{k:03d}", _layer_fill(layer, k, result.options)))
        specs = []
        for part, layers in sorted(parts.items()):
            if len(parts) > 1:
                specs.append(_group_spec(f"{surface.name}:part{part}", f"part_{part}", layers,
                                         f"{prefix}_{surface.name}_p{part}"))
            else:
                specs += layers
        if len(pairs) > 1:
            out.append(_group_spec(surface.name, surface.name, specs, f"{prefix}_{surface.name}"))
        else:
            out += specs
    return out


# --------------------------------------------------------------------------- the feature


def input_hash(obj, src_key: str, payload: dict) -> str:
    from dataclasses import asdict

    opts = asdict(options(obj))
    targets_file = str(obj.TargetsFile or "")
    payload = {"v": _HASH_VERSION, "source": src_key, "surface": str(obj.Surface), "options": opts,
               "targets": payload,
               "targets_file": file_digest(targets_file) if targets_file and os.path.isfile(targets_file) else ""}
    if opts["base"] not in ("auto", "zmin"):
        payload["base_file"] = file_digest(opts["base"])
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()


class Paths(CachedStage):
    """Proxy of a Tessera Paths object (``App::DocumentObjectGroupPython``). State: properties
    and children; the engine's results are a run-time cache (:meth:`core`)."""

    Type = TYPE
    PROPERTIES = PROPERTIES
    rename = staticmethod(_rename)

    def input_key(self, obj, current: bool) -> str:
        return input_hash(obj, source_key(obj, current), targets_payload(obj, path_surfaces(obj)))

    def status_text(self, obj) -> str:
        return ok_status(obj)

    def children_present(self, obj) -> bool:
        return _group(obj, LAYERS_KEY) is not None and obj.LayerCount > 0

    def compute(self, obj, key: str, publish_results: bool):
        from core.paths.sources import slice_surface

        from freecad_workbench.features.decomposition import StageProgress
        from freecad_workbench.features.feedback import install_console_logging

        install_console_logging()
        surfaces = path_surfaces(obj)
        payload = targets_payload(obj, surfaces)
        t0 = time.perf_counter()
        pairs = []
        with StageProgress(f"Tessera: slicing paths on {obj.Source.Label}") as progress, \
                tempfile.TemporaryDirectory(prefix="tessera-targets-") as tmp:
            for i, surface in enumerate(surfaces):
                targets = None
                if surface.name in payload:
                    targets = os.path.join(tmp, f"{surface.name}.json")
                    with open(targets, "w") as fh:
                        json.dump(payload[surface.name], fh)
                elif obj.TargetsFile:
                    targets = str(obj.TargetsFile)
                opts = options(obj, targets)
                say = (lambda m, i=i, name=surface.name:
                       progress((i + 0.5) / len(surfaces), f"{name}: {m}" if len(surfaces) > 1 else m))
                pairs.append((surface, slice_surface(surface, opts, say)))
        obj.Runs = obj.Runs + 1
        seconds = time.perf_counter() - t0
        if publish_results:
            publish(obj, pairs, seconds)
            key = self.input_key(obj, current=False)     # the targets are objects now
            obj.InputHash = key
            FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
            for line in list(obj.Warnings)[:SHOWN_WARNINGS]:
                FreeCAD.Console.PrintWarning(f"Tessera: {obj.Label}: {line}\n")
            if len(obj.Warnings) > SHOWN_WARNINGS:
                FreeCAD.Console.PrintWarning(f"Tessera: {obj.Label}: ... and {len(obj.Warnings) - SHOWN_WARNINGS} "
                                             "more warnings (see Warnings)\n")
        self._core = (key, pairs)
        return pairs


def ok_status(obj) -> str:
    return (f"ok: {obj.LayerCount} layers, path {mm(obj.PathLength) / 1000:.2f} m, layer height "
            f"{mm(obj.LayerHeightMin):.2f}/{mm(obj.LayerHeightMean):.2f}/{mm(obj.LayerHeightMax):.2f} mm "
            f"(min/mean/max), {len(obj.Warnings)} warning{'s' * (len(obj.Warnings) != 1)}")


def publish(obj, pairs, seconds: float) -> None:
    """Write the layers and new targets (children) and the results (properties) into ``obj``."""
    import numpy as np

    from core.paths.sources import summary

    sync_children(obj, [(LAYERS_KEY, "App::DocumentObjectGroup", "Layers",
                         lambda g: sync_children(g, layer_specs(pairs, f"{obj.Name}_l"), f"{obj.Name}_l")),
                        publish_targets(obj, pairs)], obj.Name)
    heights = np.concatenate([r.all_heights() for _, r in pairs]) if pairs else np.zeros(0)
    warnings = [(f"{s.name}: " if len(pairs) > 1 else "") + w for s, r in pairs for w in r.warnings]
    obj.LayerCount = int(sum(len(r.layers) for _, r in pairs))
    obj.PathLength = float(sum(l.length for _, r in pairs for l in r.layers))
    obj.LayerHeightMin = float(heights.min()) if len(heights) else 0.0
    obj.LayerHeightMean = float(heights.mean()) if len(heights) else 0.0
    obj.LayerHeightMax = float(heights.max()) if len(heights) else 0.0
    obj.Warnings = warnings
    if len(pairs) == 1:
        report = pairs[0][1].report()
        report["surface"] = pairs[0][0].name
    else:
        report = summary(pairs, str(obj.Surface))
    obj.Report = json.dumps(report, default=float)
    obj.Seconds = float(seconds)
    surfaces = f"{len(pairs)} surfaces, " if len(pairs) > 1 else ""
    obj.Status = ok_status(obj).replace("ok: ", "ok: " + surfaces, 1) + f", in {seconds:.1f} s"


def is_paths(obj) -> bool:
    return proxy_of(obj, TYPE) is not None


__all__ = ["TYPE", "Paths", "PROPERTIES", "SURFACES", "UNIONS", "options", "path_surfaces", "target_items",
           "target_shape", "layer_shape", "is_paths"]
