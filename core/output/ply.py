"""Binary PLY with per-vertex colours and named scalar properties (read back by trimesh,
MeshLab and pymeshlab, which sees extra properties as custom attributes)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_write

_PLY_TYPES = {np.dtype(np.int32): "int", np.dtype(np.float32): "float", np.dtype(np.uint8): "uchar",
              np.dtype(np.float64): "double"}


def write_ply(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray,
              colors: np.ndarray | None = None, properties: dict[str, np.ndarray] | None = None) -> Path:
    """Write a binary little-endian PLY atomically.

    vertices : (n, 3) float, mm; faces : (m, 3) int; colors : (n, 3) uint8 or None;
    properties : name -> (n,) int32 / float32 / float64 / uint8 array, written per vertex.
    """
    n = len(vertices)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    props = {k: np.asarray(v) for k, v in (properties or {}).items()}
    for name, arr in props.items():
        if arr.shape != (n,) or arr.dtype not in _PLY_TYPES:
            raise ValueError(f"vertex property {name!r} must be (n,) of int32/float32/float64/uint8")
        fields.append((name, arr.dtype.newbyteorder("<").str))
    vdata = np.empty(n, dtype=fields)
    vdata["x"], vdata["y"], vdata["z"] = (vertices[:, k] for k in range(3))
    if colors is not None:
        vdata["red"], vdata["green"], vdata["blue"] = (colors[:, k] for k in range(3))
    for name, arr in props.items():
        vdata[name] = arr
    fdata = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    fdata["n"] = 3
    fdata["v"] = faces
    header = ["ply", "format binary_little_endian 1.0", "comment written by Tessera", f"element vertex {n}",
              "property float x", "property float y", "property float z"]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header += [f"property {_PLY_TYPES[arr.dtype]} {name}" for name, arr in props.items()]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    with atomic_write(path) as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(vdata.tobytes())
        fh.write(fdata.tobytes())
    return Path(path)
