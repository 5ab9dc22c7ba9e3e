"""The Partition feature: a closed mesh split into parts that print without support (issue 23).

An ``App::DocumentObjectGroupPython`` whose proxy is :class:`Partition`. ``Source`` links a
closed mesh object; ``execute`` runs ``core.partition.partition.partition`` and keeps:

===================  ==============================================================================
``Parts``            one ``Part::Feature`` solid per part, in model position (mm), with its
                     ``PrintDirection``, ``SupportArea`` (mm^2), ``SupportFree``, ``PartVolume``
                     (mm^3), ``PrintTransform`` (model -> build plate, 16 floats); loose pins too
``CutPlanes``        one ``Part::Plane`` per cut, centred on the cut face (its ``Placement``'s z axis
                     is the cut's normal, into the part cut off): move or turn one, delete one, or
                     add a ``Part::Plane`` to the group, and a recompute cuts the model again
                     along the planes as they are then (``core.partition.recut``)
``PrintDirections``  an arrow per part along its print direction
===================  ==============================================================================

Parameters ``Overhang`` (degrees), ``BuildVolume`` (0 0 0: no limit), ``Runs``, ``Seed``,
``Connector``; a change partitions anew (moved planes are replaced, with a warning). Results:
``Status``, ``PartCount``, ``CutCount``, ``SupportFreeParts``, ``ModelVolume``, ``PartsVolume``,
``PlanesMoved``, ``Report`` (JSON). Unchanged inputs and planes (a reopened document) run nothing.
Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import hashlib
import json
import time

import FreeCAD

from freecad_workbench.features.base import HIDDEN, READ_ONLY, PropertySpec, proxy_of, rename_options
from freecad_workbench.features.decomposition import (
    CachedStage, child_key, mm, set_color, set_info, sync_children,
)

TYPE = "Tessera::Partition"
GROUP = "Partition"
RESULT_GROUP = "Partition Result"
_HASH_VERSION = 1
PARTS_KEY, PLANES_KEY, ARROWS_KEY = "parts", "cut_planes", "print_directions"
PLANE_COLOR = (0.85, 0.25, 0.2)
PIN_COLOR = (0.75, 0.75, 0.78)

PROPERTIES = (
    PropertySpec("App::PropertyLink", "Source", GROUP, "The closed mesh object that is partitioned"),
    PropertySpec("App::PropertyAngle", "Overhang", GROUP,
                 "Smallest angle between a downward surface and the build plate that prints without support "
                 "(0..90 degrees)", 45.0),
    PropertySpec("App::PropertyVectorDistance", "BuildVolume", GROUP,
                 "Printer build volume x, y, z every part must fit (0 0 0: no limit)", FreeCAD.Vector(0, 0, 0)),
    PropertySpec("App::PropertyInteger", "Runs", GROUP, "Monte Carlo runs of the skeleton decomposition", 200),
    PropertySpec("App::PropertyInteger", "Seed", GROUP, "Random seed of the runs (equal seeds, equal parts)", 0),
    PropertySpec("App::PropertyString", "Connector", GROUP,
                 "Connector across each cut: none, pin, pin:3, snap, bolt:M3, ... (see core.fabrication.connectors)",
                 "none"),
    PropertySpec("App::PropertyString", "Status", RESULT_GROUP, "Outcome of the last recompute", "",
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "PartCount", RESULT_GROUP, "Number of parts", 0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "CutCount", RESULT_GROUP, "Number of cuts", 0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "SupportFreeParts", RESULT_GROUP, "Parts that print without support", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyVolume", "ModelVolume", RESULT_GROUP, "Volume of the model", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyVolume", "PartsVolume", RESULT_GROUP, "Volume of all parts", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyBool", "PlanesMoved", RESULT_GROUP,
                 "The parts were cut again along cut planes moved, added or deleted by hand", False,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyString", "Report", RESULT_GROUP, "The engine's report (JSON): parts, cuts, totals",
                 "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "Seconds", RESULT_GROUP, "Time of the last run, s", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "EngineRuns", RESULT_GROUP, "How many times the engine ran (diagnostics)",
                 0, mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "InputHash", RESULT_GROUP, "Hash of the model and parameters", "",
                 mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "PlanesHash", RESULT_GROUP, "Hash of the cut planes the parts were cut by",
                 "", mode=HIDDEN, output=True),
)

_OPTION_NAMES = (("--overhang", "Overhang"), ("--build-volume", "BuildVolume"), ("--runs", "Runs"),
                 ("--seed", "Seed"), ("--connector", "Connector"))


def _rename(message: str) -> str:
    return rename_options(message, _OPTION_NAMES)


def partition_params(obj):
    """The ``core.partition.params.PartitionParams`` of a Partition object (raises ParameterError)."""
    from core.partition.params import PartitionParams

    v = obj.BuildVolume
    volume = None if (v.x, v.y, v.z) == (0.0, 0.0, 0.0) else (v.x, v.y, v.z)
    return PartitionParams(overhang=float(mm(obj.Overhang)), build_volume=volume, runs=int(obj.Runs),
                           seed=int(obj.Seed), connector=str(obj.Connector).strip() or "none")


def model_arrays(obj):
    """(vertices (n, 3) mm, faces (m, 3)) of the Source mesh, cleaned by ``core.mesh.intake``."""
    from core.errors import TesseraError
    from core.mesh.intake import from_arrays

    from freecad_workbench.features.meshconv import mesh_arrays

    src = obj.Source
    if src is None or not hasattr(getattr(src, "Mesh", None), "Topology"):
        raise TesseraError("no source: set Source to a closed mesh object (Mesh Design can mesh a Part shape)")
    vertices, faces = mesh_arrays(src.Mesh)
    if not len(faces):
        raise TesseraError(f"Source {src.Label!r} has no facets")
    mesh = from_arrays(vertices, faces, source=src.Label)
    return mesh.vertices, mesh.faces


def input_hash(vertices, faces, params) -> str:
    from dataclasses import asdict

    from core.mesh.intake import mesh_fingerprint

    payload = {"v": _HASH_VERSION, "mesh": mesh_fingerprint(vertices, faces), "params": asdict(params)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()


# --------------------------------------------------------------------------- the cut planes


def _group(obj, key: str):
    return next((c for c in obj.Group if child_key(c) == key), None)


def plane_objects(obj) -> list:
    """The ``Part::Plane`` objects of ``CutPlanes`` in cut order: Tessera's by ``CutIndex``, then
    those the user added, in group order."""
    return plane_objects_of(_group(obj, PLANES_KEY))


def recut_planes(obj) -> list:
    """The ``core.partition.recut.RecutPlane`` of each cut plane as it is now: its centre (the
    middle of its Length x Width, placed) and its placed z axis, mm."""
    import numpy as np

    from core.partition.recut import RecutPlane

    out = []
    for p in plane_objects(obj):
        centre = p.Placement.multVec(FreeCAD.Vector(mm(p.Length) / 2, mm(p.Width) / 2, 0))
        normal = p.Placement.Rotation.multVec(FreeCAD.Vector(0, 0, 1))
        out.append(RecutPlane(np.array([centre.x, centre.y, centre.z]), np.array([normal.x, normal.y, normal.z]),
                              str(getattr(p, "CutKind", "added"))))
    return out


def planes_hash(planes) -> str:
    rows = [[round(float(x), 9) for x in (*pl.point, *pl.normal)] for pl in planes]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def _plane_fill(cut, index: int, point, normal, size: float):
    """A cut plane ``size`` mm square centred on ``point``, its z axis along ``normal``."""
    def fill(child) -> None:
        import numpy as np

        from core.partition.overhang import rotation_to_z

        R = rotation_to_z(normal).T                               # plane frame -> model
        M = np.eye(4)
        M[:3, :3] = R
        M[:3, 3] = np.asarray(point) - R @ np.array([size / 2, size / 2, 0.0])
        child.Length = child.Width = float(size)
        child.Placement = FreeCAD.Placement(FreeCAD.Matrix(*[float(x) for x in M.ravel()]))
        set_info(child, CutIndex=int(index), CutKind=str(cut.kind), **_cut_info(cut))
        set_color(child, PLANE_COLOR)
        if FreeCAD.GuiUp and getattr(child, "ViewObject", None) is not None:
            try:
                child.ViewObject.Transparency = 60
            except Exception:
                pass

    return fill


def _cut_info(cut) -> dict:
    return {"Parts": f"part_{cut.parent:02d} part_{cut.child:02d}", "Perimeter": float(cut.perimeter),
            "ConnectorPlaced": bool(cut.connector.get("placed", False)) if cut.connector else False}


def plane_specs(parts, cuts) -> list:
    """Child specs of ``CutPlanes``: a plane per cut, centred where its cut face is thickest."""
    import numpy as np

    from core.partition.recut import face_point

    out = []
    for i, c in enumerate(cuts):
        n = np.asarray(c.normal, dtype=np.float64) / np.linalg.norm(c.normal)
        point, radius = np.asarray(c.point, dtype=np.float64), 0.0
        if 0 <= c.child < len(parts):
            point, radius = face_point(parts[c.child].vertices, parts[c.child].faces, n, float(n @ c.point))
        size = 2.0 * (1.1 * radius + 2.0) if radius > 0 else 20.0
        out.append((f"cut_{i:02d}", "Part::Plane", f"cut_{i:02d}", _plane_fill(c, i, point, n, size)))
    return out


# --------------------------------------------------------------------------- parts and arrows


def solid_of(vertices, faces):
    """A Part solid bounded by triangles (vertices (n, 3) mm, faces (m, 3), outward), coplanar
    triangles merged into one face each."""
    import Part

    shape = Part.Shape()
    shape.makeShapeFromMesh(([FreeCAD.Vector(*p) for p in vertices.tolist()], [tuple(f) for f in faces.tolist()]), 1e-6)
    solid = Part.makeSolid(shape)
    try:
        refined = solid.removeSplitter()
        if refined.isValid() and abs(refined.Volume - solid.Volume) <= 1e-9 * max(1.0, abs(solid.Volume)):
            solid = refined
    except Exception:
        pass
    return solid


def _colour(k: int, n: int):
    from core.output.colors import palette

    return tuple(float(c) / 255.0 for c in palette(max(n, 1))[k % max(n, 1)])


def _part_fill(part, params, rgb):
    def fill(child) -> None:
        child.Shape = solid_of(part.vertices, part.faces)
        transform = part.placement.transform.ravel().tolist() if part.placement is not None else []
        set_info(child, PartId=int(part.id), PrintDirection=[float(x) for x in part.direction],
                 SupportArea=float(part.support_area), SupportShare=float(part.support_share),
                 SupportFree=bool(part.support_area <= params.tolerance * part.area),
                 PartVolume=float(part.volume), Seam=float(part.seam), Note=str(part.note),
                 PrintTransform=[float(x) for x in transform])
        set_color(child, rgb)

    return fill


def _pin_fill(name: str, vertices, faces):
    def fill(child) -> None:
        child.Shape = solid_of(vertices, faces)
        set_info(child, PartId=-1, Note=f"{name}: printed apart, in model position")
        set_color(child, PIN_COLOR)

    return fill


def arrow_shape(vertices, direction):
    """An arrow (a line and a cone) from the part's centre along ``direction``, a third of the
    part's size long, mm."""
    import numpy as np
    import Part

    v = np.asarray(vertices, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
    size = float(np.ptp(v, axis=0).max())
    start = v.mean(axis=0)
    length, head = 0.35 * size, 0.08 * size
    V = FreeCAD.Vector
    tip = start + length * d
    line = Part.LineSegment(V(*start), V(*tip)).toShape()
    cone = Part.makeCone(0.4 * head, 0.0, head, V(*tip), V(*d))
    return Part.Compound([line, cone])


def _arrow_fill(part, rgb):
    def fill(child) -> None:
        child.Shape = arrow_shape(part.vertices, part.direction)
        set_info(child, PartId=int(part.id), PrintDirection=[float(x) for x in part.direction])
        set_color(child, rgb)
        if FreeCAD.GuiUp and getattr(child, "ViewObject", None) is not None:
            try:
                child.ViewObject.LineColor, child.ViewObject.LineWidth = tuple(rgb), 3.0
            except Exception:
                pass

    return fill


def _group_spec(key: str, label: str, children, prefix: str):
    def fill(group) -> None:
        sync_children(group, children, prefix)

    return (key, "App::DocumentObjectGroup", label, fill)


def plane_objects_of(group) -> list:
    planes = [c for c in (group.Group if group is not None else []) if c.TypeId == "Part::Plane"]
    made = sorted((p for p in planes if child_key(p) is not None), key=lambda p: int(getattr(p, "CutIndex", 0)))
    return made + [p for p in planes if child_key(p) is None]


def _keep_planes(cuts, planes_group):
    """``CutPlanes`` after a recut: the planes stay as the user has them; their info follows."""
    specs = []
    objs = plane_objects_of(planes_group)
    for obj, cut in zip(objs, cuts):
        key = child_key(obj)
        if key is not None:
            specs.append((key, obj.TypeId, obj.Label, lambda child, cut=cut: set_info(child, **_cut_info(cut))))
    for obj in planes_group.Group if planes_group is not None else []:   # planes beyond the cuts (none)
        key = child_key(obj)
        if key is not None and key not in {s[0] for s in specs}:
            specs.append((key, obj.TypeId, obj.Label, lambda child: None))
    return specs


def publish(obj, parts, cuts, loose, params, model_volume: float, report: dict, seconds: float,
            recut: bool) -> None:
    """Write parts, arrows and (after a partition, not a recut) the cut planes into ``obj``."""
    n = len(parts)
    part_specs = [(f"part_{p.id:02d}", "Part::Feature", f"part_{p.id:02d}", _part_fill(p, params, _colour(p.id, n)))
                  for p in parts]
    part_specs += [(name, "Part::Feature", name, _pin_fill(name, v, f)) for name, v, f in loose]
    planes_group = _group(obj, PLANES_KEY)
    planes = _keep_planes(cuts, planes_group) if recut else plane_specs(parts, cuts)
    arrows = [(f"arrow_{p.id:02d}", "Part::Feature", f"direction_{p.id:02d}", _arrow_fill(p, _colour(p.id, n)))
              for p in parts]
    sync_children(obj, [_group_spec(PARTS_KEY, "Parts", part_specs, f"{obj.Name}_p"),
                        _group_spec(PLANES_KEY, "CutPlanes", planes, f"{obj.Name}_c"),
                        _group_spec(ARROWS_KEY, "PrintDirections", arrows, f"{obj.Name}_d")], obj.Name)
    free = sum(bool(p.support_area <= params.tolerance * p.area) for p in parts)
    obj.PartCount, obj.CutCount, obj.SupportFreeParts = n, len(cuts), int(free)
    obj.ModelVolume = float(model_volume)
    obj.PartsVolume = float(sum(p.volume for p in parts))
    obj.PlanesMoved = bool(recut)
    obj.Report = json.dumps(report, default=float)
    obj.Seconds = float(seconds)
    obj.Status = ok_status(obj) + f", in {seconds:.1f} s"


def ok_status(obj) -> str:
    how = f"cut again along {obj.CutCount} planes as they are now" if obj.PlanesMoved else f"{obj.CutCount} cuts"
    return (f"ok: {obj.PartCount} parts ({obj.SupportFreeParts} support-free), {how}, "
            f"{mm(obj.PartsVolume) / 1000:.1f} cm^3")


def recut_report(R, params) -> dict:
    """A report of a recut in the form of ``core.partition.files.report``'s parts, cuts, totals."""
    import numpy as np

    parts = [{"name": f"part_{p.id:02d}", "print_direction": np.round(p.direction, 5).tolist(),
              "transform": np.round(p.placement.transform, 6).tolist() if p.placement else None,
              "support_area_mm2": round(p.support_area, 3), "support_share": round(p.support_share, 6),
              "support_free": bool(p.support_area <= params.tolerance * p.area), "volume_mm3": round(p.volume, 3),
              "seam_mm": round(p.seam, 3), "note": p.note} for p in R.parts]
    cuts = [{"point": np.round(c.point, 4).tolist(), "normal": np.round(c.normal, 5).tolist(),
             "perimeter_mm": round(c.perimeter, 3), "parent": f"part_{c.parent:02d}", "child": f"part_{c.child:02d}",
             "kind": c.kind, "connector": c.connector} for c in R.cuts]
    vol = sum(p.volume for p in R.parts)
    return {"recut": True, "notes": R.notes, "parts": parts, "cuts": cuts,
            "totals": {"parts": len(parts), "cuts": len(cuts), "model_volume_mm3": round(R.model_volume, 3),
                       "parts_volume_mm3": round(vol, 3),
                       "volume_difference": round((vol - R.model_volume) / R.model_volume, 8)
                       if R.model_volume else 0.0}}


class Partition(CachedStage):
    """Proxy of a Tessera Partition (``App::DocumentObjectGroupPython``). State: properties and
    children (the planes as the user left them); the engine's result is a run-time cache."""

    Type = TYPE
    PROPERTIES = PROPERTIES
    rename = staticmethod(_rename)

    def input_key(self, obj, current: bool) -> str:
        return input_hash(*model_arrays(obj), partition_params(obj))

    def status_text(self, obj) -> str:
        return ok_status(obj)

    def children_present(self, obj) -> bool:
        group = _group(obj, PARTS_KEY)
        return group is not None and len(group.Group) >= obj.PartCount > 0

    def _execute(self, obj) -> None:
        vertices, faces = model_arrays(obj)
        params = partition_params(obj)
        key = input_hash(vertices, faces, params)
        planes = recut_planes(obj)
        if key != obj.InputHash or not self.children_present(obj):
            if obj.InputHash and obj.PlanesHash and planes_hash(planes) != obj.PlanesHash:
                FreeCAD.Console.PrintWarning(f"Tessera: {obj.Label}: the model or the parameters changed: partitioned "
                                             "anew, the cut planes moved by hand are replaced\n")
            self.compute(obj, key, publish_results=True)
        elif planes_hash(planes) != obj.PlanesHash:
            self.recut(obj, vertices, faces, params, planes)
        elif not obj.Status.startswith("ok"):
            obj.Status = ok_status(obj) + " (unchanged)"

    def compute(self, obj, key: str, publish_results: bool):
        from core.partition.files import report
        from core.partition.partition import partition

        from freecad_workbench.features.decomposition import StageProgress
        from freecad_workbench.features.feedback import install_console_logging

        install_console_logging()
        vertices, faces = model_arrays(obj)
        params = partition_params(obj)
        t0 = time.perf_counter()
        with StageProgress(f"Tessera: partitioning {obj.Source.Label}") as progress:
            steps = iter((0.1, 0.2, 0.4, 0.6, 0.8, 0.9))
            P = partition(vertices, faces, params, log=lambda m: progress(next(steps, 0.9), m))
        obj.EngineRuns = obj.EngineRuns + 1
        if publish_results:
            publish(obj, P.parts, P.cuts, P.loose, params, P.model_volume, report(P), time.perf_counter() - t0, False)
            obj.InputHash = key
            obj.PlanesHash = planes_hash(recut_planes(obj))
            FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        self._core = (key, P)
        return P

    def recut(self, obj, vertices, faces, params, planes):
        """Cut the model again along ``planes`` (the planes as they are now) and publish."""
        from core.partition.recut import recut

        from freecad_workbench.features.decomposition import StageProgress

        t0 = time.perf_counter()
        with StageProgress(f"Tessera: cutting {obj.Source.Label} again") as progress:
            done = []

            def say(message: str) -> None:
                done.append(message)
                progress(min(0.9, len(done) / (len(planes) + 1)), message)

            R = recut(vertices, faces, planes, params, say=say)
        obj.EngineRuns = obj.EngineRuns + 1
        publish(obj, R.parts, R.cuts, R.loose, params, R.model_volume, recut_report(R, params),
                time.perf_counter() - t0, True)
        obj.PlanesHash = planes_hash(planes)
        FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        self._core = (obj.InputHash + obj.PlanesHash, R)
        return R


def is_partition(obj) -> bool:
    return proxy_of(obj, TYPE) is not None


__all__ = ["TYPE", "Partition", "PROPERTIES", "partition_params", "recut_planes", "plane_objects", "solid_of",
           "arrow_shape", "is_partition"]
