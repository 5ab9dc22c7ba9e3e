"""Each part in its print orientation: its print direction turned to +z, turned about z to fit
the build volume where one is given, its lowest point on z = 0 and its box corner at x = y = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .overhang import rotation_to_z

#: Turns about z tried for the footprint (degrees).
TURNS = np.arange(0.0, 180.0, 5.0)


@dataclass(frozen=True)
class Placement:
    """transform : (4, 4) from model to build coordinates (mm); size : (3,) the placed box (mm);
    fits : inside the build volume (True when none is given)."""

    transform: np.ndarray
    size: np.ndarray
    fits: bool

    def apply(self, vertices: np.ndarray) -> np.ndarray:
        """(k, 3) model coordinates -> build coordinates."""
        return vertices @ self.transform[:3, :3].T + self.transform[:3, 3]


def _turn(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _best_turn(p: np.ndarray, build_volume) -> tuple[np.ndarray, bool]:
    """The turn about z (3, 3) that fits the footprint, else the one with the smallest box."""
    xy = p[:, :2]
    best, best_key = np.eye(3), None
    for deg in TURNS:
        R = _turn(deg)
        q = xy @ R[:2, :2].T
        ext = np.ptp(q, axis=0)
        ok = build_volume is not None and ext[0] <= build_volume[0] and ext[1] <= build_volume[1]
        key = (not ok, float(ext[0] * ext[1]))
        if best_key is None or key < best_key:
            best, best_key = R, key
    return best, not best_key[0]


def fits(vertices: np.ndarray, direction: np.ndarray, build_volume) -> bool:
    """Does a part printed along ``direction`` fit the (X, Y, Z) build volume (mm)?"""
    p = vertices @ rotation_to_z(direction).T
    if np.ptp(p[:, 2]) > build_volume[2]:
        return False
    return _best_turn(p, build_volume)[1]


def place(vertices: np.ndarray, direction: np.ndarray, build_volume=None) -> Placement:
    """The placement of a part (vertices (k, 3) mm) printed along ``direction`` (3,)."""
    R = rotation_to_z(direction)
    p = vertices @ R.T
    T, ok_xy = _best_turn(p, build_volume)
    R = T @ R
    p = vertices @ R.T
    shift = -p.min(axis=0)
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, shift
    size = np.ptp(p, axis=0)
    ok = True if build_volume is None else bool(ok_xy and size[2] <= build_volume[2])
    return Placement(M, size, ok)
