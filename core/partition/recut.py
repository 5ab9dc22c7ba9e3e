"""A closed model cut again along given planes, in order: what the FreeCAD Partition does when
the user moves its cut planes.

Each ``RecutPlane`` has a point on it and a normal (from the part it leaves into the part it cuts
off, as ``cuts.Cut``). The point says which part the plane cuts: the piece holding the point
(just on the normal's side), and of that piece's components beyond the plane, the one holding
the point becomes the new part; everything else is joined back (``pieces.Workshop.cut``), so a
plane cuts off one connected piece, as the partition's own cuts do. A part cut off stands on its
cut face (its print direction is the plane's normal), a remainder keeps the direction of the
piece it came from, and a piece that never stood on a cut face prints in its own best direction
(``overhang.best_direction``); a part that then needs support is re-oriented as ``partition()``
does. Connectors and placements as ``partition()`` makes them.

``face_point`` gives a cut's point where a partition's cut planes are drawn: the point of the
cut-off part's cut face farthest from the face's edge (a plane's sampled point may lie outside
the solid).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import TesseraError
from ..mesh.operators import face_areas
from .connect import _edge_distance, _inside, face_section
from .cuts import Cut
from .overhang import best_direction, overhang_areas, sphere_directions
from .params import PartitionParams
from .partition import REORIENT_DIRECTIONS, PartResult, connect_and_place
from .pieces import Workshop, close_holes, seam_length, section_after_cut, split

#: The point a plane is tested at lies this share of the model's diagonal on the normal's side.
SIDE = 1e-5


@dataclass(frozen=True)
class RecutPlane:
    """point (3,) mm on the plane, inside the part it cuts; normal (3,) into the part cut off;
    kind: what made it (``skeleton``, ``resplit``, ``build_volume``, ``moved``, ...)."""

    point: np.ndarray
    normal: np.ndarray
    kind: str = "moved"


@dataclass
class Recut:
    """The parts (closed, model coordinates, numbered 0..) and cuts (parent and child part ids)
    of a recut, the model's volume (mm^3), holes closed, loose pins, notes."""

    parts: list[PartResult]
    cuts: list[Cut]
    model_volume: float
    holes_closed: int = 0
    loose: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def winding_number(point: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> float:
    """The winding number of a closed outward surface (vertices (n, 3), faces (m, 3)) around
    ``point`` (3,): 1 inside, 0 outside (solid angles, Van Oosterom and Strackee)."""
    a, b, c = (vertices[faces[:, k]] - point for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
           + np.einsum("ij,ij->i", c, a) * lb)
    return float(np.arctan2(num, den).sum() / (2 * np.pi))


def _holding(pieces: dict, point: np.ndarray):
    for pid, piece in pieces.items():
        v, f = piece.mesh()
        if len(f) and np.all(point >= v.min(axis=0)) and np.all(point <= v.max(axis=0)) \
                and winding_number(point, v, f) > 0.5:
            return pid
    return None


def _where(p: np.ndarray) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm"


def recut(vertices: np.ndarray, faces: np.ndarray, planes: list[RecutPlane], params: PartitionParams | None = None,
          say=None) -> Recut:
    """Cut the closed model (vertices (n, 3) mm, faces (m, 3)) by ``planes`` in order (see the
    module docstring). Raises TesseraError naming the plane (by its index) that lies in no part,
    misses its part, or cuts off nothing of the model's surface."""
    params = params or PartitionParams()
    say = say or (lambda *_: None)
    V, F, holes = close_holes(vertices, faces)
    work = Workshop(V, F)
    model_volume = work.pieces[0].volume
    side = SIDE * float(np.linalg.norm(np.ptp(V, axis=0)))
    direction: dict[int, np.ndarray] = {}
    cuts: list[Cut] = []
    for k, plane in enumerate(planes):
        n = np.asarray(plane.normal, dtype=np.float64).reshape(3)
        if not np.isfinite(n).all() or np.linalg.norm(n) < 1e-12:
            raise TesseraError(f"cut {k}: its normal {plane.normal!r} is not a direction")
        n = n / np.linalg.norm(n)
        p = np.asarray(plane.point, dtype=np.float64).reshape(3)
        q = p + side * n
        pid = _holding(work.pieces, q)
        if pid is None:
            raise TesseraError(f"cut {k}: its point {_where(p)} lies in no part; move the plane so that its "
                               "centre lies inside the part it should cut")
        offset = float(n @ p)
        pos, neg = split(work.pieces[pid], n, offset, work.V, work.tol)
        child = next((c for c in pos if winding_number(q, *c.mesh()) > 0.5), None)
        if not pos or not neg or child is None:
            raise TesseraError(f"cut {k} at {_where(p)} does not split the part it lies in; turn or move the plane "
                               "so that it crosses that part")
        if not len(child.vertices):
            raise TesseraError(f"cut {k} at {_where(p)} cuts off nothing of the model's surface; move the plane")
        res = work.cut(pid, n, offset, child.vertices)
        if res is None:
            raise TesseraError(f"cut {k} at {_where(p)} does not split the part it lies in; move the plane")
        cid, rest = res
        for r in rest:
            if pid in direction:
                direction[r] = direction[pid]
        direction[cid] = n
        cuts.append(Cut(p, n, section_after_cut(work, cid, n, offset), rest[0], cid, plane.kind))
        say(f"cut {k} ({plane.kind}) at {_where(p)}: {len(work.pieces)} parts")
    ids = sorted(work.pieces)
    renum = {pid: i for i, pid in enumerate(ids)}
    for c in cuts:
        c.parent, c.child = renum.get(c.parent, -1), renum.get(c.child, -1)
    parts = []
    dirs = sphere_directions(REORIENT_DIRECTIONS)
    for pid in ids:
        piece = work.pieces[pid]
        v, f = piece.mesh()
        note = "stands on its cut face" if pid in direction else "in its best direction"
        d = direction.get(pid)
        if d is None:
            d, _ = best_direction(v, f, params.overhang)
        a = float(overhang_areas(v, f, d[None], params.overhang)[0])
        if a > params.tolerance * float(face_areas(v, f).sum()):     # as partition() re-orients
            d2, a2 = best_direction(v, f, params.overhang, candidates=np.vstack([d, dirs]))
            if a2 < a:
                d, a, note = d2, a2, f"re-oriented: support {a:.1f} -> {a2:.1f} mm^2"
        parts.append(PartResult(renum[pid], v, f, d, a, float(face_areas(v, f).sum()), piece.volume, -1,
                                None, note, seam_length(piece, work.surface_id)))
    loose = connect_and_place(parts, cuts, params, say)
    notes = [f"cut again along {len(planes)} plane{'s' * (len(planes) != 1)}: {len(parts)} parts"]
    return Recut(parts, cuts, model_volume, holes, loose, notes)


def face_point(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float) -> tuple[np.ndarray, float]:
    """The point of a part's cut face on the plane ``x . normal = offset`` (the part beyond it)
    farthest from the face's edge, and the face's radius about it (mm): where a cut plane is
    drawn. (the plane's foot of the part's centre and 0 when the part has no face there)."""
    n = np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
    R, rings, _ = face_section(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), n, float(offset))
    if not rings:
        c = np.asarray(vertices, np.float64).mean(axis=0)
        return c + (float(offset) - float(c @ n)) * n, 0.0
    allp = np.vstack(rings)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40)), -1).reshape(-1, 2)
    g = g[_inside(g, rings)]
    p2 = g[int(np.argmax(_edge_distance(g, rings)))] if len(g) else allp.mean(axis=0)
    radius = float(np.linalg.norm(allp - p2, axis=1).max())
    return R.T @ np.array([p2[0], p2[1], float(offset)]), radius
