"""Shared fixtures: the shared test models, cached tessellations on both backends."""

from __future__ import annotations

import faulthandler
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

faulthandler.enable()

SHARED_MODELS = Path(os.environ.get("TESSERA_SHARED_MODELS", Path(__file__).resolve().parents[2] / "shared" / "models"))
MODEL_NAMES = ("stanford-bunny", "spot", "rocker-arm", "fandisk", "homer")


def shared_model_path(name: str) -> Path:
    path = SHARED_MODELS / f"{name}.obj"
    if not path.exists():
        pytest.skip(f"shared test model not found at {path} (set TESSERA_SHARED_MODELS)")
    return path


@lru_cache(maxsize=None)
def load_context(name: str):
    """MeshContext of a shared model or of 'ico<k>' (icosphere with k subdivisions)."""
    from core.mesh import load_mesh
    from core.models import icosphere
    from core.tessellation import MeshContext

    if name.startswith("ico"):
        v, f = icosphere(int(name[3:]))
        return MeshContext(v, f)
    mesh = load_mesh(shared_model_path(name))
    return MeshContext(mesh.vertices, mesh.faces)


@lru_cache(maxsize=None)
def backend(name: str):
    from core.fields import get_backend

    return get_backend(name)


@lru_cache(maxsize=None)
def tessellation(model: str, backend_name: str, cells: int = 50, placement: str = "random", seed: int = 0):
    """Cached tessellation of a model on a backend."""
    from core.tessellation import TessellationOptions, tessellate

    ctx = load_context(model)
    opts = TessellationOptions(cells=cells, placement=placement, seed=seed, backend=backend_name)
    return tessellate(ctx, opts, backend=backend(backend_name))


def opencl_available() -> bool:
    try:
        backend("opencl")
        return True
    except Exception:  # noqa: BLE001
        return False


requires_opencl = pytest.mark.skipif(not opencl_available(), reason="no working OpenCL device (install pocl-opencl-icd)")


def sphere_voronoi_labels(vertices: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Exact spherical Voronoi: the seed nearest by angle. vertices : (n, 3) centred sphere."""
    x = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    return np.argmax(x @ x[seeds].T, axis=1)


# an independent reader (not core's), so tests check what was written
_PLY_TYPES = {"char": "i1", "uchar": "u1", "short": "<i2", "ushort": "<u2", "int": "<i4", "uint": "<u4",
              "float": "<f4", "double": "<f8", "int8": "i1", "uint8": "u1", "int32": "<i4", "float32": "<f4",
              "float64": "<f8"}


def read_ply_vertices(path: Path) -> np.ndarray:
    """The vertex element of a binary little-endian PLY as a structured array (scalar properties)."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in header
    n, props, in_vertex = 0, [], False
    for line in header:
        parts = line.split()
        if parts[0] == "element":
            in_vertex = parts[1] == "vertex"
            n = int(parts[2]) if in_vertex else n
        elif parts[0] == "property" and in_vertex:
            assert parts[1] != "list", "list properties on vertices are not expected"
            props.append((parts[2], _PLY_TYPES[parts[1]]))
    return np.frombuffer(data, dtype=np.dtype(props), count=n, offset=end)
