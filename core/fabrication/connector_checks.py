"""Checks of placed connectors: the halves align, the solids stay inside the model with a wall to
spare, and no two connectors collide (manifold3d, imported inside the functions)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..geometry.cad import VOLUME_TOL, require_manifold, to_manifold
from ..geometry.pa12 import MIN_WALL
from .connectors import ConnectorGeometry

#: Alignment tolerance between the A and B halves of one connector.
ALIGN_TOL = 0.05


@dataclass(frozen=True)
class ConnectorCheck:
    """Results of check_connector; a check not asked for is None. problems : what failed, and why."""

    aligned: bool | None
    inside: bool | None
    collision_free: bool | None
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def _envelope(geometry: ConnectorGeometry):
    import manifold3d as m3d

    parts = [to_manifold(*m) for m in geometry.solids().values()]
    return m3d.Manifold.batch_boolean(parts, m3d.OpType.Add) if parts else None


def check_alignment(a: ConnectorGeometry, b: ConnectorGeometry, tol: float = ALIGN_TOL) -> tuple[bool, str]:
    """Does A's pin / bolt axis (of ``a``) match B's hole axis (of ``b``) within tol mm? Compared
    where the axes cross the cut plane and 10 mm along them."""
    pa, da = a.axis_a
    pb, db = b.axis_b
    worst = max(np.linalg.norm(pa - pb), np.linalg.norm((pa + 10 * da) - (pb + 10 * db)))
    if worst <= tol:
        return True, f"aligned within {worst:.3f} mm"
    return False, (f"A's and B's halves of {a.spec.text} are {worst:.2f} mm apart (tolerance {tol:g} mm): "
                   "place both halves with the same cut frame")


def check_inside(geometry: ConnectorGeometry, model_vertices: np.ndarray, model_faces: np.ndarray,
                 margin: float = MIN_WALL) -> tuple[bool, str]:
    """Do all the connector's solids stay inside the closed model solid with ``margin`` mm of wall
    to its outer surface? model_vertices (n, 3) mm, model_faces (m, 3): the whole model (or the
    part's outer surface closed into a solid)."""
    import manifold3d as m3d

    env = _envelope(geometry)
    if env is None:
        return True, "no solids"
    model = to_manifold(model_vertices, model_faces)
    require_manifold(model, "the model solid")
    lo, hi = env.bounding_box()[:3], env.bounding_box()[3:]
    pad = margin + 1.0
    box = m3d.Manifold.cube([hi[i] - lo[i] + 2 * pad for i in range(3)]).translate([lo[i] - pad for i in range(3)])
    outside = box - model
    out_volume = (env ^ outside).volume() if not outside.is_empty() else 0.0
    if out_volume > VOLUME_TOL:
        return False, (f"{geometry.spec.text} breaks through the outer surface ({out_volume:.2f} mm^3 outside the "
                       "model): move it inward (its +y must point to the outer surface) or use a smaller connector")
    gap = env.min_gap(outside, 2 * margin) if not outside.is_empty() else math.inf
    if gap < margin - 0.01:
        return False, (f"{geometry.spec.text} leaves only {gap:.2f} mm of wall to the outer surface (needs "
                       f"{margin:g} mm): move it inward or use a smaller connector")
    return True, f"inside with >= {min(gap, 2 * margin):.2f} mm of wall"


def check_collisions(geometry: ConnectorGeometry, others: Sequence[ConnectorGeometry]) -> tuple[bool, str]:
    """Does the connector stay clear of the others on the same parts (intersection volume ~ 0)?"""
    env = _envelope(geometry)
    if env is None:
        return True, "no solids"
    hits = []
    for i, other in enumerate(others):
        o = _envelope(other)
        if o is not None:
            v = (env ^ o).volume()
            if v > VOLUME_TOL:
                hits.append(f"#{i} ({other.spec.text}, {v:.2f} mm^3)")
    if hits:
        return False, f"{geometry.spec.text} collides with connector " + ", ".join(hits) + ": move one of them"
    return True, "no collisions"


def check_connector(a: ConnectorGeometry, b: ConnectorGeometry | None = None, *,
                    model: tuple[np.ndarray, np.ndarray] | None = None,
                    others: Sequence[ConnectorGeometry] = (), margin: float = MIN_WALL,
                    tol: float = ALIGN_TOL) -> ConnectorCheck:
    """Check a placed connector.

    a : the connector as placed for part A; b : as placed for part B (default: a).
    (a) alignment of A's axis with B's (tol mm); (b) with ``model`` = (vertices, faces) of the
    closed model solid: every solid inside it with ``margin`` mm of wall; (c) no collision with
    ``others`` (connectors placed on the same parts).
    """
    b = a if b is None else b
    problems = []
    aligned, why = check_alignment(a, b, tol)
    if not aligned:
        problems.append(why)
    inside = None
    if model is not None:
        both = replace(a, add_b=b.add_b, cut_b=b.cut_b)
        inside, why = check_inside(both, model[0], model[1], margin)
        if not inside:
            problems.append(why)
    free = None
    if others:
        free, why = check_collisions(a, others)
        if not free:
            problems.append(why)
    return ConnectorCheck(aligned, inside, free, tuple(problems))
