"""Baselines for the skeleton partition: the whole model in its best single orientation, and a
greedy partition without the skeleton (repeatedly cut the piece with the most support by the
plane that removes most support, among planes across its print direction and tilted within the
cone, at the heights of its overhanging faces)."""

from __future__ import annotations

import time

import numpy as np

from ..mesh.operators import face_areas
from .cuts import Cut
from .overhang import best_direction, overhang_mask, sphere_directions
from .pieces import Workshop, section_after_cut

#: Directions for the quick orientation search inside the greedy plane choice.
COARSE = 64


def _planes(v: np.ndarray, f: np.ndarray, d: np.ndarray, overhang: float) -> list[tuple[np.ndarray, float]]:
    mask = overhang_mask(v, f, d, overhang)
    if not mask.any():
        return []
    ref = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0.0, 1, 0])
    u = np.cross(d, ref)
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    tilt = np.radians(0.5 * (90.0 - overhang))
    normals = [d] + [np.cos(tilt) * d + np.sin(tilt) * (np.cos(t) * u + np.sin(t) * w)
                     for t in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
    pts = v[np.unique(f[mask])]
    out = []
    for n in normals:
        h = pts @ n
        for q in (0.0, 0.33, 0.67, 1.0):
            out.append((n, float(np.quantile(h, q))))
    return out


class _SideSupport:
    """Support area of either side of candidate planes, measured on a piece's surface faces for
    COARSE directions at once: (m, K) tables of which faces face down too steeply and each face's
    lowest and highest corner, so that a candidate costs two masked reductions. The cut face
    itself is not counted (it is the base of the side above, a top face of the side below)."""

    def __init__(self, v: np.ndarray, f: np.ndarray, overhang: float, dirs: np.ndarray):
        from .overhang import face_normals, plate_tolerance

        self.centre = v[f].mean(axis=1)
        self.area = face_areas(v, f).astype(np.float32)
        h = (v @ dirs.T).astype(np.float32)               # (n, K)
        hf = h[f]                                         # (m, 3, K)
        self.low, self.high = hf.min(axis=1), hf.max(axis=1)
        self.down = (face_normals(v, f) @ dirs.T) < -np.cos(np.radians(overhang))
        self.tol = plate_tolerance(v)

    def best(self, side: np.ndarray) -> float:
        """The least support area (mm^2) over the directions of the faces in ``side`` (m,) bool."""
        if not side.any():
            return 0.0
        floor = np.where(side[:, None], self.low, np.inf).min(axis=0)
        on_plate = self.high <= floor[None, :] + self.tol
        return float((self.area[side] @ (self.down[side] & ~on_plate[side])).min())


def greedy_split(work, pid: int, d: np.ndarray, overhang: float):
    """Split piece ``pid`` (printed along d) by the plane that leaves the least support (each
    side at its best of COARSE directions, measured on the surface: ``_SideSupport``); None when
    no plane reduces it by 5%. Returns (new piece ids, Cut)."""
    piece = work.pieces[pid]
    dirs = np.vstack([d, sphere_directions(COARSE)])
    v, f = piece.mesh()
    table = _SideSupport(v, f, overhang, dirs)
    now = table.best(np.ones(len(f), dtype=bool))
    best = None
    for n, off in _planes(v, f, d, overhang):
        off = off - 1e-4 * float(np.ptp(v @ n))   # just under the faces, so that they stand on the cut
        above = table.centre @ n > off
        if above.all() or not above.any():
            continue
        total = table.best(above) + table.best(~above)
        if best is None or total < best[0]:
            best = (total, n, off)
    if best is None or best[0] >= 0.95 * now:
        return None
    _, n, off = best
    above = piece.vertices[work.V[piece.vertices] @ n > off]
    r = work.cut(pid, n, off, above)
    if r is None:
        return None
    cid, rest = r
    c0 = v.mean(axis=0)
    cut = Cut(c0 + (off - c0 @ n) * n, n, section_after_cut(work, cid, n, off), rest[0], cid, "resplit")
    return [cid, *rest], cut


def single_orientation(vertices: np.ndarray, faces: np.ndarray, overhang: float) -> dict:
    """The whole model in its best of 400 directions: direction, support area (mm^2), share."""
    d, a = best_direction(vertices, faces, overhang)
    area = float(face_areas(vertices, faces).sum())
    return {"direction": np.round(d, 4).tolist(), "support_area_mm2": round(a, 2), "support_share": round(a / area, 5)}


def greedy(vertices: np.ndarray, faces: np.ndarray, overhang: float = 45.0, tolerance: float = 0.01,
           max_parts: int = 30) -> dict:
    """The greedy baseline: parts, seam length (mm, measured on the parts as for the partition),
    support-free parts, seconds."""
    from .pieces import close_holes

    t0 = time.perf_counter()
    V, F, _ = close_holes(vertices, faces)
    work = Workshop(V, F)
    cuts, stuck = [], set()
    while len(work.pieces) < max_parts:
        worst, worst_a, worst_d = None, 0.0, None
        for pid, p in work.pieces.items():
            if pid in stuck:
                continue
            v, f = p.mesh()
            d, a = best_direction(v, f, overhang)
            if a > tolerance * float(face_areas(v, f).sum()) and a > worst_a:
                worst, worst_a, worst_d = pid, a, d
        if worst is None:
            break
        res = greedy_split(work, worst, worst_d, overhang)
        if res is None:
            stuck.add(worst)
            continue
        cuts.append(res[1])
    from .pieces import seam_length

    free = 0
    for p in work.pieces.values():
        v, f = p.mesh()
        _, a = best_direction(v, f, overhang)
        free += a <= tolerance * float(face_areas(v, f).sum())
    seam = sum(seam_length(p, work.surface_id) for p in work.pieces.values()) / 2.0
    return {"parts": len(work.pieces), "seam_mm": round(float(seam), 2),
            "support_free_parts": int(free), "seconds": round(time.perf_counter() - t0, 2)}
