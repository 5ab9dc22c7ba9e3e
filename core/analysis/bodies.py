"""The solids an analysis meshes: closed triangle surfaces, each readied for tetrahedral meshing
at the element size asked for (coarsened where finer, mended where its triangles cross)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from ..errors import MeshError
from ..geometry.solids import boundary_edges

T = TypeVar("T")
#: A part that cannot be coarsened is meshed on its own triangles only up to this many of them.
AS_IT_IS_FACES = 100_000


@dataclass(frozen=True)
class Body:
    """One closed solid. vertices : (n, 3) mm; faces : (m, 3) outward oriented; role : 'skeleton',
    'shell', 'skin' or 'part'; changes : what readying it for meshing did (listed in reports)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    role: str = "part"
    changes: list[str] = field(default_factory=list)

    @property
    def volume(self) -> float:
        """Enclosed volume, mm^3 (divergence theorem over the faces)."""
        return float(_signed_volumes(self.vertices, self.faces).sum())


def check_closed(name: str, faces: np.ndarray) -> None:
    """MeshError naming the part when its surface has boundary edges (an open part cannot be meshed
    into a solid)."""
    open_edges = len(boundary_edges(np.asarray(faces)))
    if open_edges:
        raise MeshError(f"{name} is not a closed solid ({open_edges} open edges): the analysis meshes "
                        "solids only; close it first (e.g. MeshLab's 'Close Holes') or give the parts a "
                        "decomposition wrote")


def surface_pieces(vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """The connected pieces of a closed surface's faces (m, 3), the one enclosing most volume
    first (the outside of a hollow body; the others are its cavities)."""
    from scipy import sparse
    from scipy.sparse import csgraph

    n = len(vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, label = csgraph.connected_components(graph, directed=False)
    piece = label[faces[:, 0]]
    volume = np.bincount(piece, _signed_volumes(vertices, faces))
    return [faces[piece == p] for p in np.argsort(-np.abs(volume)) if (piece == p).any()]


def _signed_volumes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    t = vertices[faces]
    return np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0


def _mended(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each piece of the surface through MeshFix (crossing triangles removed, holes refilled), its
    orientation kept (MeshFix makes every piece face outward: a cavity must face in)."""
    import pymeshfix

    out_v, out_f, offset = [], [], 0
    for piece in surface_pieces(vertices, faces):
        sign = np.sign(_signed_volumes(vertices, piece).sum())
        fix = pymeshfix.MeshFix(np.asarray(vertices, dtype=np.float64), np.asarray(piece, dtype=np.int64))
        fix.repair()
        v, f = np.asarray(fix.points, dtype=np.float64), np.asarray(fix.faces, dtype=np.int64)
        if np.sign(_signed_volumes(v, f).sum()) != sign:
            f = f[:, ::-1]
        out_v.append(v)
        out_f.append(f + offset)
        offset += len(v)
    return np.concatenate(out_v), np.concatenate(out_f)


def at_element_size(vertices: np.ndarray, faces: np.ndarray, element_size: float) -> tuple[np.ndarray, np.ndarray, str | None]:
    """A closed surface (n, 3) mm, (m, 3) with triangles of about ``element_size`` mm: coarsened
    by quadric decimation where it is finer, its edges split where some are over twice that long (a
    CAD part's long triangles would make long thin tetrahedra; splitting keeps the shape exact);
    unchanged otherwise.
    Returns the vertices, faces and what was done (None: nothing)."""
    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    t = v[f]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    longest = float(np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2).max())
    want = max(int(area / (0.433 * element_size**2)), 200)   # equilateral triangles of that edge
    if longest > 2.0 * element_size:
        from ..mesh.refine import refine_long_edges

        v2, f2 = refine_long_edges(v, f, element_size, max_passes=24)
        return v2, f2, (f"long edges split, {len(f)} to {len(f2)} triangles (edges up to {longest:.1f} mm; "
                        f"element size {element_size:g} mm)")
    if want < 0.9 * len(f):
        import fast_simplification

        v2, f2 = fast_simplification.simplify(v.astype(np.float32), f.astype(np.int32),
                                              target_reduction=1.0 - want / len(f))
        return (np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64),
                f"surface coarsened from {len(f)} to {len(f2)} triangles (element size {element_size:g} mm)")
    return v, f, None


def _readied(body: Body, size: float | None) -> Body | None:
    """The body at triangles of about ``size`` mm (None: as it is), mended; None where the result
    is open or its volume moved by more than 2% (a thin part's sheets crossed)."""
    v, f = np.asarray(body.vertices, dtype=np.float64), np.asarray(body.faces, dtype=np.int64)
    changes = list(body.changes)
    if size is not None:
        v, f, change = at_element_size(v, f, size)
        if change:
            changes.append(change)
    n_before = len(f)
    v, f = _mended(v, f)
    if len(f) != n_before:
        changes.append(f"crossing triangles removed and refilled ({n_before} -> {len(f)} triangles)")
    out = Body(body.name, v, f, body.role, changes)
    if len(boundary_edges(f)) or not abs(out.volume - body.volume) <= 0.02 * abs(body.volume):
        return None
    return out


def ready_for_meshing(body: Body, element_size: float, resize: bool = True,
                      mesher: Callable[[Body], T] | None = None) -> tuple[Body, T | None]:
    """The body with its surface brought to about ``element_size`` mm triangles (``at_element_size``;
    not with ``resize`` False) and triangles that cross each other removed and the holes refilled
    (MeshFix), and what ``mesher`` (if given) made of it. Where coarsening a thin part lets its
    sheets cross or ``mesher`` raises MeshError, half and a quarter of the size are tried, then
    the part as it is (where it has at most AS_IT_IS_FACES triangles);
    each change is listed in the body's ``changes``. MeshError where nothing works."""
    check_closed(body.name, body.faces)
    sizes = [element_size, element_size / 2, element_size / 4] if resize else [None]
    if resize and len(body.faces) <= AS_IT_IS_FACES:
        sizes.append(None)
    problem = "mending its crossing triangles moves its volume by more than 2% or leaves it open"
    for size in sizes:
        out = _readied(body, size)
        if out is None:
            continue
        try:
            made = mesher(out) if mesher is not None else None
        except MeshError as exc:
            problem = str(exc)
            continue
        if size != sizes[0]:
            kept = "its own triangles" if size is None else f"{size:g} mm triangles"
            out = Body(out.name, out.vertices, out.faces, out.role,
                       out.changes + [f"kept at {kept}: at {element_size:g} mm it could not be meshed"])
        return out, made
    advice = "" if "MeshLab" in problem else "; check the part in MeshLab (Select Self Intersecting Faces)"
    raise MeshError(f"{body.name} could not be readied for meshing at any size: {problem}{advice}")
