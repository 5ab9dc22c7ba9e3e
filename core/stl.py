"""Binary STL: one closed part per file, written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .atomic import atomic_write


def write_stl(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, name: str = "tessera") -> Path:
    """Write a binary STL. vertices : (n, 3) mm; faces : (m, 3) outward oriented."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    record = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["n"], record["v"] = normal, tri
    header = f"{name} (mm)".encode("ascii", "replace")[:80].ljust(80, b" ")
    with atomic_write(path) as fh:
        fh.write(header)
        fh.write(np.uint32(len(f)).tobytes())
        fh.write(record.tobytes())
    return Path(path)
