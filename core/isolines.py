"""Exact isolines of a per-vertex scalar: split the triangles they cross, not snap to vertices.

``split_by_level`` cuts a mesh along ``f == level``: each edge whose ends lie on opposite sides
gets a new vertex at the linear zero crossing, shared by both triangles of the edge, and each
crossed triangle is split into a triangle and a quad (two triangles). The result is conforming,
keeps the orientation, and every face lies entirely on one side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LevelSplit:
    """A mesh cut along an isoline.

    vertices : (n + k, 3) mm, the input vertices first, then one per crossed edge
    faces : (m', 3) int
    above : (m',) bool, face lies where f > level
    parents : (k, 2) int, the edge each new vertex lies on; weights : (k,) the position t along it
        (new = (1 - t) * v[a] + t * v[b]), for interpolating other per-vertex values
    """

    vertices: np.ndarray
    faces: np.ndarray
    above: np.ndarray
    parents: np.ndarray
    weights: np.ndarray

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Extend a per-vertex array (n, ...) of the input mesh to the split mesh's vertices."""
        a, b = self.parents[:, 0], self.parents[:, 1]
        t = self.weights.reshape((-1,) + (1,) * (values.ndim - 1))
        return np.concatenate([values, (1 - t) * values[a] + t * values[b]])


def split_by_level(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, level: float = 0.0,
                   snap: float = 1e-9) -> LevelSplit:
    """Cut along ``f == level``. vertices : (n, 3); faces : (m, 3); f : (n,) float.

    Values within ``snap`` of the level are moved just above it, so no new vertex lands on an
    existing one (no zero-area slivers) and each vertex has a side.
    """
    s = np.asarray(f, dtype=np.float64) - level
    s = np.where(np.abs(s) < snap, snap, s)
    pos = s > 0
    n = len(vertices)
    fe = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    key = np.sort(fe, axis=1)
    crossing = pos[key[:, 0]] != pos[key[:, 1]]
    edges, inverse = np.unique(key[crossing], axis=0, return_inverse=True)
    t = s[edges[:, 0]] / (s[edges[:, 0]] - s[edges[:, 1]])
    new_v = (1 - t)[:, None] * vertices[edges[:, 0]] + t[:, None] * vertices[edges[:, 1]]
    mid = np.full(len(fe), -1, dtype=np.int64)
    mid[np.flatnonzero(crossing)] = n + inverse.ravel()
    mid = mid.reshape(-1, 3)                      # new vertex on edge k of each face, or -1

    side = pos[faces]                             # (m, 3)
    count = side.sum(axis=1)
    whole = (count == 0) | (count == 3)
    out_f = [faces[whole]]
    out_above = [count[whole] == 3]
    cut = ~whole
    # rotate so the lone vertex (the one on the minority side) comes first
    lone_pos = np.where(count == 1, np.argmax(side, axis=1), np.argmax(~side, axis=1))
    idx = (lone_pos[:, None] + np.arange(3)[None, :]) % 3
    f_r = np.take_along_axis(faces, idx, axis=1)[cut]
    m_r = np.take_along_axis(mid, idx, axis=1)[cut]   # edges (a,b), (b,c), (c,a) after rotation
    lone_above = (count == 1)[cut]
    a, b, c = f_r[:, 0], f_r[:, 1], f_r[:, 2]
    m_ab, m_ca = m_r[:, 0], m_r[:, 2]
    out_f += [np.stack([a, m_ab, m_ca], 1), np.stack([m_ab, b, c], 1), np.stack([m_ab, c, m_ca], 1)]
    out_above += [lone_above, ~lone_above, ~lone_above]
    return LevelSplit(np.concatenate([vertices, new_v]), np.concatenate(out_f).astype(np.int64),
                      np.concatenate(out_above), edges.astype(np.int64), t)


def isoline_segments(vertices: np.ndarray, faces: np.ndarray, f: np.ndarray, level: float = 0.0,
                     snap: float = 1e-9) -> np.ndarray:
    """The isoline as segments: (s, 2, 3) mm, one per crossed triangle."""
    split = split_by_level(vertices, faces, f, level, snap)
    n = len(vertices)
    fv = split.faces
    new = fv >= n
    two = new.sum(axis=1) == 2
    ends = np.sort(np.where(new[two], fv[two], -1), axis=1)[:, 1:]
    ends = np.unique(ends, axis=0)
    return split.vertices[ends]


def turning_per_length(segments: np.ndarray) -> float:
    """Total turning (radians) of polylines per unit length (1/mm): a smoothness measure.

    segments : (s, 2, 3); chains them by shared end points and sums the angles between
    consecutive segments, over the summed length.
    """
    if len(segments) == 0:
        return 0.0
    pts = segments.reshape(-1, 3)
    keys, inverse = np.unique(np.round(pts, 9), axis=0, return_inverse=True)
    e = inverse.reshape(-1, 2)
    length = float(np.linalg.norm(segments[:, 0] - segments[:, 1], axis=1).sum())
    incident: dict[int, list[int]] = {}
    for k, (i, j) in enumerate(e):
        incident.setdefault(int(i), []).append(k)
        incident.setdefault(int(j), []).append(k)
    turning = 0.0
    for p, segs in incident.items():
        if len(segs) != 2:
            continue
        d = []
        for k in segs:
            i, j = e[k]
            other = j if i == p else i
            d.append(keys[other] - keys[p])
        u, v = -d[0], d[1]
        cosang = np.dot(u, v) / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-300)
        turning += float(np.arccos(np.clip(cosang, -1.0, 1.0)))
    return turning / max(length, 1e-300)
