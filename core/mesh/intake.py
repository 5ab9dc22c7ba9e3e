"""Mesh intake and validation: read a triangle surface mesh, clean it, check it, scale it to mm.

Everything downstream works on a :class:`SurfaceMesh`: vertices in millimetres, triangles that
share edges two at a time (a manifold, possibly with holes and several pieces), consistently
wound. :func:`load_mesh` reads a file through trimesh; :func:`from_arrays` takes arrays (from a
MeshLab ``MeshSet``, a FreeCAD mesh, a test); both run the same pipeline, in this order:

1. parameter checks (``units``, ``max_vertices``), shape and index checks, scaling to mm,
   NaN/inf check. Every tolerance below is in mm, after scaling.
2. vertex merge: vertices at the same position (texture or normal seams, an STL's per-facet
   corners, or closer than ``1e-9`` of the bounding-box diagonal) become one.
3. degenerate faces (a repeated vertex, or area below ``1e-12 * diagonal**2``) and duplicate
   faces (same three vertices in any order) are removed; vertices no face uses are removed.
4. topology: with ``repair="auto"`` (the default) non-manifold edges and vertices are repaired
   and tiny stray pieces removed (``core.mesh.repair``; each change is listed in the report's
   ``repairs``); with ``repair="off"`` they are errors. Non-orientable surfaces are errors; faces
   wound against their neighbours are flipped.
5. size: a model whose largest extent is under ``SMALL_MODEL`` mm or over ``LARGE_MODEL`` mm
   gets a warning naming ``--size`` and ``--units`` (it was probably exported in other units).

What happens to indices: the output keeps the input's vertex order. Merging keeps the vertex
with the lowest input index and drops the others; removal drops vertices without renumbering
the rest out of order. So output vertex ``k`` is input vertex ``source_index[k]`` and
``source_index`` is strictly increasing. Faces keep their input order too (removed ones are left
out); a flipped face keeps its first vertex and swaps the other two. For OBJ files the input
order is the file's ``v`` lines (read with trimesh's ``maintain_order``, so texture seams are
not split apart in the first place); where faces carry texture or normal indices, trimesh
drops the ``v`` lines after the last one a face uses (earlier indices are unaffected).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from core.errors import MeshError, ParameterError
from core.mesh.clean import Topology, drop_degenerate, drop_duplicates, merge_vertices
from core.mesh.repair import repair_topology

if TYPE_CHECKING:
    import trimesh

UNIT_SCALE: dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
SUPPORTED_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".3mf")
DEFAULT_MAX_VERTICES = 5_000_000
REPAIR_MODES = ("auto", "off")
SMALL_MODEL = 10.0  # mm: a largest extent below this is probably not in mm
LARGE_MODEL = 5000.0  # mm

#: vertices closer than this fraction of the bounding-box diagonal are merged
MERGE_TOLERANCE = 1e-9
#: faces with an area below this fraction of the squared diagonal are degenerate
AREA_TOLERANCE = 1e-12

# units a file may declare (3MF does), mapped to UNIT_SCALE's keys
_DECLARED_UNITS = {
    "millimeter": "mm", "millimeters": "mm", "mm": "mm",
    "centimeter": "cm", "centimeters": "cm", "cm": "cm",
    "meter": "m", "meters": "m", "m": "m",
    "inch": "in", "inches": "in", "in": "in",
}

_SIZE_NOTE = "the model is "  # how the size warning starts
_MESHLAB = "MeshLab: Filters > Cleaning and Repairing > "


@dataclass(frozen=True)
class MeshReport:
    """What intake found and changed; every count refers to the mesh as given (before cleaning).

    ``vertices_in - merged_vertices - unreferenced_vertices_removed == vertices`` and
    ``faces_in - degenerate_faces_removed - duplicate_faces_removed == faces``.
    """

    source: str
    vertices_in: int
    faces_in: int
    vertices: int
    faces: int
    merged_vertices: int
    degenerate_faces_removed: int
    duplicate_faces_removed: int
    unreferenced_vertices_removed: int
    boundary_loops: int
    components: int
    genus: int | None
    scale: float
    warnings: tuple[str, ...] = ()
    flipped_faces: int = 0
    repairs: tuple[dict, ...] = ()  # core.mesh.repair.Repair.to_dict() of each topology repair
    extent_mm: float = 0.0  # the largest extent of the bounding box

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (``warnings`` and ``repairs`` as lists)."""
        out = dataclasses.asdict(self)
        out["warnings"] = list(self.warnings)
        out["repairs"] = [dict(r) for r in self.repairs]
        return out


@dataclass(frozen=True, eq=False)
class SurfaceMesh:
    """A validated triangle surface in millimetres.

    vertices : (n, 3) float64, mm, C-contiguous, read-only
    faces : (m, 3) int64, read-only; consistently wound, closed pieces wound outwards
    report : what intake found and changed
    source_index : (n,) int64, read-only; input vertex index of each vertex (see module doc),
        or None when the mesh was built directly
    """

    vertices: np.ndarray
    faces: np.ndarray
    report: MeshReport
    source_index: np.ndarray | None = None

    def __post_init__(self) -> None:
        vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise MeshError(f"vertices must have shape (n, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise MeshError(f"faces must have shape (m, 3), got {faces.shape}")
        arrays = {"vertices": vertices, "faces": faces}
        if self.source_index is not None:
            arrays["source_index"] = np.ascontiguousarray(self.source_index, dtype=np.int64)
        for name, array in arrays.items():
            if array is getattr(self, name):
                array = array.copy()  # never freeze the caller's own array
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @cached_property
    def fingerprint(self) -> str:
        """sha256 hex of the vertices (little-endian float64 bytes) then faces (int64 bytes)."""
        return mesh_fingerprint(self.vertices, self.faces)

    def to_trimesh(self) -> "trimesh.Trimesh":
        """A new ``trimesh.Trimesh`` (``process=False``) holding copies of the arrays."""
        import trimesh

        return trimesh.Trimesh(vertices=self.vertices.copy(), faces=self.faces.copy(), process=False)

    def __repr__(self) -> str:
        return (f"SurfaceMesh(source={self.report.source!r}, vertices={len(self.vertices)}, "
                f"faces={len(self.faces)}, fingerprint={self.fingerprint[:12]})")


def rescale(mesh: SurfaceMesh, size: float) -> SurfaceMesh:
    """The mesh scaled so that its largest extent is ``size`` mm, its box corner at the origin.

    The report keeps what intake found and repaired (``scale`` multiplied, the size warning
    dropped); faces and ``source_index`` are unchanged.
    """
    if not (isinstance(size, (int, float, np.floating)) and np.isfinite(size) and size > 0):
        raise ParameterError(f"--size must be > 0 mm, got {size}")
    v = mesh.vertices
    factor = float(size) / float(np.ptp(v, axis=0).max())
    notes = tuple(w for w in mesh.report.warnings if not w.startswith(_SIZE_NOTE))
    report = dataclasses.replace(mesh.report, source=f"{mesh.report.source} at {size:g} mm",
                                 scale=mesh.report.scale * factor, warnings=notes, extent_mm=float(size))
    return SurfaceMesh((v - v.min(axis=0)) * factor, mesh.faces, report, mesh.source_index)


def mesh_fingerprint(vertices: np.ndarray, faces: np.ndarray) -> str:
    """sha256 hex identifying a mesh: vertices as little-endian float64, then faces as int64."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return digest.hexdigest()


def load_mesh(
    path: str | os.PathLike,
    units: str = "mm",
    max_vertices: int = DEFAULT_MAX_VERTICES,
    repair: str = "auto",
) -> SurfaceMesh:
    """Read a triangle mesh file (OBJ, STL, PLY, OFF, 3MF), then clean and check it.

    path : the file; its suffix picks the reader
    units : the unit the file's coordinates are in, one of ``UNIT_SCALE``; scaled to mm
    max_vertices : refuse meshes with more vertices than this (counted after merging)
    repair : "auto" repairs non-manifold edges and vertices and removes tiny pieces (listed in
        the report), "off" refuses such meshes

    Several objects in one file (a 3MF build, an OBJ with several materials) are joined into
    one mesh, their placements applied. Raises MeshError or ParameterError.
    """
    scale = _unit_scale(units)
    _check_max_vertices(max_vertices)
    _check_repair(repair)
    path = Path(os.fspath(path))
    source = str(path)
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        what = f"unsupported file type {path.suffix!r}" if path.suffix else "no file suffix"
        raise MeshError(
            f"{source}: {what}; supported: {', '.join(SUPPORTED_SUFFIXES)}. Convert the mesh to "
            f"one of them (e.g. with MeshLab: File > Export Mesh As)."
        )
    if not path.exists():
        raise MeshError(f"{source}: file not found; check the path (working directory: {os.getcwd()})")
    if not path.is_file():
        raise MeshError(f"{source}: not a file; give the path of a mesh file")
    if path.stat().st_size == 0:
        raise MeshError(f"{source}: the file is empty (0 bytes); export the mesh again")
    vertices, faces, declared = _read(path, suffix)
    notes = []
    if declared is not None and declared != units:
        notes.append(
            f"the file declares its units as {declared!r} but units={units!r} was given; "
            f"pass units={declared!r} if the model comes out at the wrong size"
        )
    return _build(vertices, faces, source, scale, max_vertices, tuple(notes), repair)


def open_model(name: str, units: str = "mm", size: float | None = None, repair: str = "auto") -> "SurfaceMesh":
    """A built-in model by name ('default': the vase, 'chair': the stability analysis' chair; see
    ``core.mesh.models.BUILT_IN_MODELS``) or a mesh file read by ``load_mesh``; scaled so that its
    largest extent is ``size`` mm when given."""
    from core.mesh.models import BUILT_IN_MODELS

    if name in BUILT_IN_MODELS:
        label, make = BUILT_IN_MODELS[name]
        v, f = make()
        mesh = from_arrays(v, f, source=f"built-in model {label}")
    else:
        mesh = load_mesh(name, units=units, repair=repair)
    return mesh if size is None else rescale(mesh, size)


def from_arrays(
    vertices: Any,
    faces: Any,
    source: str = "<arrays>",
    units: str = "mm",
    max_vertices: int = DEFAULT_MAX_VERTICES,
    repair: str = "auto",
) -> SurfaceMesh:
    """Clean and check a mesh given as arrays.

    vertices : (n, 3) float, in ``units``
    faces : (m, 3) int, indices into vertices (0-based)
    source : a name for messages and the report
    units, max_vertices, repair : as for :func:`load_mesh`
    """
    scale = _unit_scale(units)
    _check_max_vertices(max_vertices)
    _check_repair(repair)
    return _build(vertices, faces, source, scale, max_vertices, (), repair)


# --------------------------------------------------------------------------------------------
# parameters and reading


def _unit_scale(units: str) -> float:
    """The factor from ``units`` to mm; ParameterError for an unknown unit."""
    if not isinstance(units, str) or units not in UNIT_SCALE:
        raise ParameterError(
            f"units={units!r} is not a known unit; use one of {', '.join(map(repr, UNIT_SCALE))}"
        )
    return UNIT_SCALE[units]


def _check_max_vertices(max_vertices: int) -> None:
    if isinstance(max_vertices, bool) or not isinstance(max_vertices, (int, np.integer)) \
            or max_vertices <= 0:
        raise ParameterError(
            f"max_vertices={max_vertices!r} must be a positive integer "
            f"(default {DEFAULT_MAX_VERTICES:,})"
        )


def _check_repair(repair: str) -> None:
    if repair not in REPAIR_MODES:
        raise ParameterError(f"repair={repair!r} is not a repair mode; use one of {', '.join(map(repr, REPAIR_MODES))}")


def _read(path: Path, suffix: str) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Read a file through trimesh: (vertices (n, 3), faces (m, 3), declared units or None)."""
    import trimesh

    source = str(path)
    kind = suffix[1:].upper()
    options: dict[str, Any] = {"maintain_order": True} if suffix == ".obj" else {}
    try:
        with warnings.catch_warnings():
            # trimesh's OBJ reader warns on vertices no face uses; those are counted later
            warnings.simplefilter("ignore", RuntimeWarning)
            loaded = trimesh.load(str(path), file_type=suffix[1:], process=False, **options)
    except ImportError as exc:
        raise MeshError(
            f"{source}: reading {kind} files needs the Python package {exc.name or 'lxml'!r} "
            f"(pip install {exc.name or 'lxml'})"
        ) from exc
    except Exception as exc:  # trimesh raises anything from KeyError to zipfile errors
        raise MeshError(
            f"{source}: could not read the file as {kind} ({type(exc).__name__}: {exc}); "
            f"the file may be damaged or not really {kind}: open it in MeshLab and export it again"
        ) from exc

    declared = None
    units = getattr(loaded, "units", None)
    if isinstance(units, str):
        declared = _DECLARED_UNITS.get(units.strip().lower())

    if isinstance(loaded, trimesh.Scene):
        parts = loaded.dump()
    else:
        parts = [loaded]
    meshes = [p for p in parts if isinstance(p, trimesh.Trimesh) and len(p.faces)]
    if not meshes:
        # a point cloud, or nothing at all: let the common checks word the error
        points = [np.asarray(p.vertices, dtype=np.float64).reshape(-1, 3)
                  for p in parts if getattr(p, "vertices", None) is not None]
        vertices = np.concatenate(points) if points else np.zeros((0, 3))
        return vertices, np.zeros((0, 3), dtype=np.int64), declared
    vertices, faces, offset = [], [], 0
    for mesh in meshes:
        vertices.append(np.asarray(mesh.vertices, dtype=np.float64))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        offset += len(mesh.vertices)
    return np.concatenate(vertices), np.concatenate(faces), declared


# --------------------------------------------------------------------------------------------
# the pipeline


def _build(
    vertices_in: Any,
    faces_in: Any,
    source: str,
    scale: float,
    max_vertices: int,
    notes: tuple[str, ...],
    repair: str = "auto",
) -> SurfaceMesh:
    """Run the whole intake pipeline (see the module doc) and assemble the SurfaceMesh."""
    vertices, faces = _as_arrays(vertices_in, faces_in, source)
    n_in, m_in = len(vertices), len(faces)
    vertices = vertices * scale
    _check_finite(vertices, source)
    _check_indices(faces, n_in, source)

    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))

    keep, remap = merge_vertices(vertices, MERGE_TOLERANCE * diagonal)
    merged = n_in - len(keep)
    faces = remap[faces]
    vertices = vertices[keep]

    faces, degenerate = drop_degenerate(vertices, faces, AREA_TOLERANCE * diagonal**2)
    faces, duplicates = drop_duplicates(faces)
    if len(faces) == 0:
        raise MeshError(
            f"{source}: no faces left after removing {degenerate} degenerate and {duplicates} "
            f"duplicate faces (every face has zero area); check the file and the units"
        )

    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    unreferenced = int(len(vertices) - used.sum())
    new_index = np.cumsum(used) - 1
    faces = new_index[faces]
    vertices = np.ascontiguousarray(vertices[used])
    source_index = keep[used]

    if len(vertices) > max_vertices:
        raise MeshError(
            f"{source}: the mesh has {len(vertices):,} vertices, more than "
            f"max_vertices={max_vertices:,}. Decimate it first (e.g. MeshLab: Filters > "
            f"Remeshing, Simplification and Reconstruction > Simplification: Quadric Edge "
            f"Collapse Decimation) or raise max_vertices."
        )

    repairs: tuple = ()
    if repair == "auto":
        fixed = repair_topology(vertices, faces)
        if fixed.repairs:
            vertices, faces, source_index = fixed.vertices, fixed.faces, source_index[fixed.origin]
            repairs = fixed.repairs
    topo = Topology(vertices, faces, source)
    topo.check_manifold_edges()
    topo.check_manifold_vertices()
    faces, flipped, labels, n_components = topo.orient()
    loops, boundary_edges = topo.boundary()

    genus = None
    if n_components == 1 and boundary_edges == 0:
        euler = len(vertices) - topo.n_edges + len(faces)
        genus = (2 - euler) // 2

    notes = list(notes) + [r.line() for r in repairs]
    extent = float(np.ptp(vertices, axis=0).max())
    if extent < SMALL_MODEL or extent > LARGE_MODEL:
        notes.append(f"{_SIZE_NOTE}{extent:.4g} mm across (largest extent), {'under' if extent < SMALL_MODEL else 'over'} "
                     f"{SMALL_MODEL if extent < SMALL_MODEL else LARGE_MODEL:g} mm: it is probably not in mm; give its "
                     f"units (--units cm|m|in) or scale it to the size you want to print (--size MM)")
    if loops:
        notes.append(f"{loops} open boundar{'y' if loops == 1 else 'ies'} (holes), "
                     f"{boundary_edges} boundary edges: the surface is not closed")
    if n_components > 1:
        sizes = np.bincount(labels)
        notes.append(f"{n_components} separate pieces (connected components); the smallest "
                     f"has {sizes.min()} faces")
    if merged:
        notes.append(f"{merged} duplicate vertices merged (texture/normal seams or per-facet "
                     f"vertices)")
    if degenerate:
        notes.append(f"{degenerate} degenerate faces removed (repeated vertex or zero area)")
    if duplicates:
        notes.append(f"{duplicates} duplicate faces removed")
    if unreferenced:
        notes.append(f"{unreferenced} vertices used by no face removed")
    if flipped:
        notes.append(f"{flipped} faces flipped so that all faces are wound consistently"
                     f"{' (outwards)' if boundary_edges == 0 else ''}")

    report = MeshReport(
        source=source,
        vertices_in=n_in,
        faces_in=m_in,
        vertices=len(vertices),
        faces=len(faces),
        merged_vertices=merged,
        degenerate_faces_removed=degenerate,
        duplicate_faces_removed=duplicates,
        unreferenced_vertices_removed=unreferenced,
        boundary_loops=loops,
        components=n_components,
        genus=genus,
        scale=float(scale),
        warnings=tuple(notes),
        flipped_faces=flipped,
        repairs=tuple(r.to_dict() for r in repairs),
        extent_mm=extent,
    )
    return SurfaceMesh(vertices=vertices, faces=faces, report=report, source_index=source_index)


def _as_arrays(vertices: Any, faces: Any, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Coerce to (n, 3) float64 and (m, 3) int64; MeshError for wrong shapes or empties."""
    try:
        v = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{source}: vertices are not numbers ({exc})") from exc
    if v.size == 0:
        raise MeshError(f"{source}: the mesh has no vertices; the file is empty or holds no "
                        f"geometry Tessera can read: export the mesh again")
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{source}: vertices must be an (n, 3) array of x, y, z; got shape {v.shape}")
    f = np.asarray(faces)
    if f.size == 0:
        raise MeshError(
            f"{source}: the mesh has {len(v)} vertices but no faces (a point cloud?); Tessera "
            f"needs a triangle surface: reconstruct one first (e.g. MeshLab: Filters > Remeshing, "
            f"Simplification and Reconstruction > Surface Reconstruction: Screened Poisson)"
        )
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"{source}: faces must be an (m, 3) array of triangles; got shape "
                        f"{f.shape}: triangulate the mesh first")
    if not np.issubdtype(f.dtype, np.integer):
        try:
            as_float = f.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"{source}: face indices are not numbers ({exc})") from exc
        if not np.all(np.isfinite(as_float)) or np.any(as_float != np.round(as_float)):
            raise MeshError(f"{source}: face indices must be whole numbers")
        f = as_float
    return v, f.astype(np.int64)


def _check_finite(vertices: np.ndarray, source: str) -> None:
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshError(
            f"{source}: {int(bad.sum())} vertices have NaN or infinite coordinates (first: vertex "
            f"{first}, 0-based, {vertices[first].tolist()}); remove or fix them in the program "
            f"that wrote the mesh and export it again"
        )


def _check_indices(faces: np.ndarray, n: int, source: str) -> None:
    bad = ((faces < 0) | (faces >= n)).any(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshError(
            f"{source}: {int(bad.sum())} faces use vertex indices out of range (first: face "
            f"{first}, 0-based, with indices {faces[first].tolist()}; valid indices are 0 to "
            f"{n - 1}); the file is damaged: export the mesh again"
        )
