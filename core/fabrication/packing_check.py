"""Checking a packing on the real meshes (manifold3d): gaps between the parts of a build, overlaps,
and anything outside the build volume (mm, mm^3)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import TesseraError
from .packing import Packing, apply_transform, part_mesh


@dataclass(frozen=True)
class PackingCheck:
    """What ``check_packing`` measured on the real meshes (mm, mm^3).

    min_gap : smallest distance between two parts of one build (inf if no two are near; a
        value of spacing + 1 means "at least that");
    max_overlap : largest intersection volume of two parts; max_outside : how far the farthest
    vertex lies outside its build volume (0 if none does); pairs : part pairs measured;
    worst_pair : (build, part a, part b) of min_gap, or None.
    """

    min_gap: float
    max_overlap: float
    max_outside: float
    pairs: int
    worst_pair: tuple[int, int, int] | None
    spacing: float

    @property
    def ok(self) -> bool:
        """Spacing kept (to 0.01 mm), no overlap, nothing outside."""
        return self.min_gap >= self.spacing - 0.01 and self.max_overlap <= 1e-6 and self.max_outside <= 1e-6


def _manifold(vertices: np.ndarray, faces: np.ndarray, name: str):
    import manifold3d as m3d

    mesh = m3d.Mesh64(vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
                      tri_verts=np.ascontiguousarray(faces, dtype=np.uint64))
    man = m3d.Manifold(mesh)
    if man.status() != m3d.Error.NoError:
        raise TesseraError(f"part {name} is not a closed solid ({man.status()}); its gaps cannot be measured")
    return man


def check_packing(parts: Sequence, packing: Packing, spacing: float | None = None) -> PackingCheck:
    """Measure a packing on the real meshes with manifold3d: the smallest gap between two parts
    of a build (``min_gap``, for pairs whose boxes come within ``spacing`` + 1 mm), the largest
    intersection volume of two parts whose boxes overlap (one inside another counts too), and
    how far any vertex lies outside its build volume. parts : as given to ``pack``."""
    try:
        import manifold3d  # noqa: F401
    except ImportError as exc:
        raise TesseraError("checking a packing needs manifold3d: pip install manifold3d") from exc
    spacing = packing.spacing if spacing is None else float(spacing)
    search = spacing + 1.0
    meshes = [part_mesh(p) for p in parts]
    names = packing.names or [str(i) for i in range(len(parts))]
    min_gap, max_overlap, max_outside, pairs, worst = math.inf, 0.0, 0.0, 0, None
    for b, build in enumerate(packing.builds):
        idx = [i for i, _ in build.placements]
        verts = [apply_transform(meshes[i][0], t) for i, t in build.placements]
        for v in verts:
            max_outside = max(max_outside, float(np.max(-v)), float(np.max(v - np.asarray(build.volume))))
        lo = np.array([v.min(axis=0) for v in verts]).reshape(-1, 3)
        hi = np.array([v.max(axis=0) for v in verts]).reshape(-1, 3)
        near = np.all((lo[:, None, :] <= hi[None, :, :] + search) & (lo[None, :, :] <= hi[:, None, :] + search), axis=2)
        mans = {}
        for a, c in zip(*(k.tolist() for k in np.nonzero(np.triu(near, 1)))):
            for k in (a, c):
                if k not in mans:
                    mans[k] = _manifold(verts[k], meshes[idx[k]][1], names[idx[k]])
            gap = float(mans[a].min_gap(mans[c], search))
            pairs += 1
            if gap < min_gap:
                min_gap, worst = gap, (b, idx[a], idx[c])
            if np.all((lo[a] <= hi[c]) & (lo[c] <= hi[a])):
                max_overlap = max(max_overlap, float((mans[a] ^ mans[c]).volume()))
    return PackingCheck(min_gap, max_overlap, max(max_outside, 0.0), pairs, worst, spacing)
