"""Per path point print data (mm, mm/s, unit vectors) and the checks on a set of paths.

For each point p of a layer: the nearest point q of the layer printed before it (or of the
part's lower boundary for a part's first layer), the local layer height |p - q|, the tool's up
vector (p - q) / |p - q| tilted back to at most MAX_TILT from +z, and a speed that drops from
SPEED_MAX to SPEED_MIN (the paper's 20 and 10 mm/s) where the layer height or the up vector
change fast along the path (measured over WINDOW mm of path).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.isolines import SegmentDistance
from .layers import Polyline

MAX_TILT = np.radians(45.0)     # largest angle of the up vector from +z
SPEED_MAX = 20.0                # mm/s
SPEED_MIN = 10.0                # mm/s
RATE_HEIGHT = 0.05              # mm of layer height change per mm of path that means full slow-down
RATE_ANGLE = np.radians(3.0)    # radians of up-vector turn per mm of path that means full slow-down
WINDOW = 2.0                    # mm of path over which the rates are measured


@dataclass(frozen=True)
class PointData:
    """height (k,) mm; up (k, 3) unit; speed (k,) mm/s; support (k, 3) mm the nearest point below."""

    height: np.ndarray
    up: np.ndarray
    speed: np.ndarray
    support: np.ndarray


def limit_tilt(v: np.ndarray, max_tilt: float = MAX_TILT) -> np.ndarray:
    """Unit vectors (k, 3) turned towards +z until at most ``max_tilt`` radians from it."""
    v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    horizontal = v.copy()
    horizontal[:, 2] = 0
    hn = np.linalg.norm(horizontal, axis=1)
    tilt = np.arctan2(hn, v[:, 2])
    over = tilt > max_tilt
    out = v.copy()
    if over.any():
        h = horizontal[over] / np.maximum(hn[over], 1e-12)[:, None]
        out[over] = np.cos(max_tilt) * np.array([0.0, 0.0, 1.0]) + np.sin(max_tilt) * h
    return out


def _arc(points: np.ndarray, closed: bool) -> np.ndarray:
    """(k,) arc length at each point (mm)."""
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(d)])


def windowed_change(values: np.ndarray, points: np.ndarray, closed: bool, window: float = WINDOW) -> np.ndarray:
    """|value(s + w/2) - value(s - w/2)| / w at each point (k,), values (k,) or (k, d), by
    linear interpolation along the arc length s (wrapping around a closed polyline)."""
    v = values.reshape(len(values), -1)
    s = _arc(points, closed)
    if len(points) < 2 or s[-1] <= 0:
        return np.zeros(len(points))
    if closed:
        total = s[-1] + float(np.linalg.norm(points[0] - points[-1]))
        ss = np.concatenate([s - total, s, s + total])
        vv = np.vstack([v, v, v])
    else:
        ss, vv = s, v
    w = min(window, 0.5 * (ss[-1] - ss[0]))
    if w <= 0:
        return np.zeros(len(points))
    a = np.stack([np.interp(s - w / 2, ss, vv[:, j]) for j in range(v.shape[1])], 1)
    b = np.stack([np.interp(s + w / 2, ss, vv[:, j]) for j in range(v.shape[1])], 1)
    if not closed:  # near the ends the window is shortened, not extrapolated
        lo = np.maximum(s - w / 2, 0)
        hi = np.minimum(s + w / 2, s[-1])
        return np.linalg.norm(b - a, axis=1) / np.maximum(hi - lo, 1e-9)
    return np.linalg.norm(b - a, axis=1) / w


def _data(pl: Polyline, dist: np.ndarray, q: np.ndarray) -> PointData:
    """Up vector and speed of one polyline from its heights (k,) and nearest support points (k, 3)."""
    up = limit_tilt(pl.points - q)
    rate = np.maximum(windowed_change(dist, pl.points, pl.closed) / RATE_HEIGHT,
                      windowed_change(up, pl.points, pl.closed) / RATE_ANGLE)
    speed = SPEED_MAX - (SPEED_MAX - SPEED_MIN) * np.clip(rate, 0.0, 1.0)
    return PointData(dist, up, speed, q)


def point_data(polylines: list[Polyline], below: np.ndarray) -> list[PointData]:
    """Print data for each polyline of one layer, given the segments (s, 2, 3) mm below it."""
    return stack_data([polylines], below)[0]


def stack_data(layers: list[list[Polyline]], below: np.ndarray) -> list[list[PointData]]:
    """Print data of a stack of layers (each a list of polylines, in print order), the first on
    the segments ``below`` (s, 2, 3) mm, each next one on the layer before it: one grouped
    nearest-segment query for the whole stack (group k: the segments under layer k)."""
    if len(below) == 0:
        raise ValueError("a layer needs something below it")
    groups = [np.asarray(below, dtype=np.float64)] + [np.concatenate([p.segments() for p in pls]) for pls in layers[:-1]]
    segs = np.concatenate(groups)
    gid = np.concatenate([np.full(len(g), k) for k, g in enumerate(groups)])
    pts = [p.points for pls in layers for p in pls]
    pgid = np.concatenate([np.full(len(p.points), k) for k, pls in enumerate(layers) for p in pls]) if pts else np.zeros(0)
    if not pts:
        return [[] for _ in layers]
    P = np.concatenate(pts)
    sd = SegmentDistance(segs, groups=gid)
    dist, seg, t = sd.nearest(P, pgid)
    q = sd.a[seg] + t[:, None] * (sd.b[seg] - sd.a[seg])
    out: list[list[PointData]] = []
    at = 0
    for pls in layers:
        row = []
        for pl in pls:
            k = len(pl.points)
            row.append(_data(pl, dist[at:at + k], q[at:at + k]))
            at += k
        out.append(row)
    return out


def coverage(vertices: np.ndarray, faces: np.ndarray, segments: np.ndarray) -> tuple[float, float, np.ndarray]:
    """How far the surface lies from the paths: the largest and the 99th-percentile distance (mm)
    from its vertices, face centres and edge midpoints to the nearest segment (s, 2, 3), and
    where the largest is (3,)."""
    centres = vertices[faces].mean(axis=1)
    e = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    mids = 0.5 * (vertices[e[:, 0]] + vertices[e[:, 1]])
    samples = np.vstack([vertices[np.unique(faces)], centres, mids])
    d = SegmentDistance(segments)(samples)
    k = int(np.argmax(d))
    return float(d[k]), float(np.percentile(d, 99)), samples[k]
