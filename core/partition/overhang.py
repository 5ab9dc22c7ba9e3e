"""Overhang: the area of a part that would need support when printed along a direction.

A face needs support when it faces down more steeply than the overhang angle allows: with
``overhang`` the smallest angle between a downward-facing surface and the build plate that
prints without support, a face with unit normal n printed along the up direction d needs
support when ``n . d < -cos(overhang)``. Faces on the build plate (every corner within
``plate_tol`` mm of the part's lowest point along d) need none.
"""

from __future__ import annotations

import numpy as np

from ..mesh.operators import face_areas


def sphere_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere (Fibonacci lattice), the first +z."""
    i = np.arange(count, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return np.vstack([[0.0, 0.0, 1.0], d])[:count]


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) unit face normals (zero rows for degenerate faces)."""
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def plate_tolerance(vertices: np.ndarray) -> float:
    """Height (mm) under which a face counts as lying on the build plate."""
    return max(1e-3, 1e-5 * float(np.linalg.norm(np.ptp(vertices, axis=0))))


def overhang_areas(vertices: np.ndarray, faces: np.ndarray, directions: np.ndarray, overhang_deg: float,
                   chunk: int = 64) -> np.ndarray:
    """Support area (mm^2) for each print direction. vertices (n, 3) mm, faces (m, 3),
    directions (k, 3) unit; returns (k,)."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    normals = face_normals(vertices, faces)
    area = face_areas(vertices, faces)
    c = np.cos(np.radians(overhang_deg))
    tol = plate_tolerance(vertices)
    out = np.empty(len(d))
    for s in range(0, len(d), chunk):
        dd = d[s:s + chunk].T                                   # (3, c)
        down = (normals @ dd) < -c                              # (m, c)
        h = vertices @ dd                                       # (n, c)
        top = np.max(h[faces], axis=1)                          # (m, c) highest corner of each face
        on_plate = top <= h.min(axis=0)[None, :] + tol
        out[s:s + chunk] = area @ (down & ~on_plate)
    return out


def overhang_mask(vertices: np.ndarray, faces: np.ndarray, direction: np.ndarray, overhang_deg: float) -> np.ndarray:
    """(m,) bool: the faces that need support printed along ``direction``."""
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    normals = face_normals(vertices, faces)
    h = vertices @ d
    on_plate = h[faces].max(axis=1) <= h.min() + plate_tolerance(vertices)
    return ((normals @ d) < -np.cos(np.radians(overhang_deg))) & ~on_plate


def flat_directions(vertices: np.ndarray, faces: np.ndarray, count: int = 12) -> np.ndarray:
    """(<= count, 3) print directions that put one of the part's largest flat regions (faces of
    one normal, to 0.01) on the plate: minus their normals, largest region first."""
    n = face_normals(vertices, faces)
    a = face_areas(vertices, faces)
    key = np.round(n * 100).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    total = np.bincount(inv, weights=a)
    mean = np.stack([np.bincount(inv, weights=a * n[:, i]) for i in range(3)], axis=1)
    top = np.argsort(-total)[:count]
    d = -mean[top]
    length = np.linalg.norm(d, axis=1)
    return d[length > 0] / length[length > 0, None]


def best_direction(vertices: np.ndarray, faces: np.ndarray, overhang_deg: float,
                   candidates: np.ndarray | None = None, count: int = 400) -> tuple[np.ndarray, float]:
    """The print direction with the least support area among ``candidates`` (k, 3) (default
    ``count`` directions over the sphere) and the directions that put a large flat region on
    the plate (``flat_directions``). Returns (direction (3,), area mm^2)."""
    cand = sphere_directions(count) if candidates is None else np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    cand = np.vstack([flat_directions(vertices, faces), cand])
    a = overhang_areas(vertices, faces, cand, overhang_deg)
    k = int(np.argmin(a))
    return cand[k] / np.linalg.norm(cand[k]), float(a[k])


def rotation_to_z(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking the unit ``direction`` to +z (the shortest turn)."""
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(d, z)
    c = float(d @ z)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = v / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)
