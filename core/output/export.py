"""Files for the printer: one part as binary STL, several named parts as one 3MF, written atomically.

3MF (3D Manufacturing Format, core specification): a zip holding ``3D/3dmodel.model``, an XML
model whose ``<resources>`` list one ``<object>`` per part (its mesh in the part's own frame,
named after the part) and whose ``<build>`` places each with an ``<item transform=...>``; plus
the package's ``[Content_Types].xml`` and ``_rels/.rels``. Units: millimetres.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Iterator, Sequence
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..atomic import atomic_path, atomic_write
from ..errors import ParameterError

MODEL_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    "</Types>\n")
RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
    "</Relationships>\n")
_CHUNK = 20000  # vertices or triangles formatted at a time


def _mesh(vertices, faces, what: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ParameterError(f"{what}: expected vertices (k, 3) and faces (f, 3), got {v.shape} and {f.shape}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{what}: vertices must be finite numbers")
    if f.min() < 0 or f.max() >= len(v):
        raise ParameterError(f"{what}: faces refer to vertices outside 0..{len(v) - 1}")
    return v, f


def write_stl(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, name: str = "") -> Path:
    """Write one mesh as binary STL (mm), atomically. vertices : (k, 3); faces : (f, 3). Returns the path."""
    v, f = _mesh(vertices, faces, f"STL {Path(path).name}")
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    rec = np.zeros(len(f), dtype=[("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    rec["normal"], rec["corners"] = n, tri
    # a header starting with "solid" would make some readers take the file for ASCII STL
    header = f"binary STL {name}".encode("ascii", "replace")[:80].ljust(80, b" ")
    with atomic_write(path) as fh:
        fh.write(header)
        fh.write(np.uint32(len(f)).tobytes())
        fh.write(rec.tobytes())
    return Path(path)


def _transform_attr(transform: np.ndarray) -> str:
    """3MF's 3 x 4 matrix (row vectors: p' = p M) of a (4, 4) transform acting on column vectors."""
    t = np.asarray(transform, dtype=np.float64)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ParameterError(f"a placement must be a finite (4, 4) transform, got shape {t.shape}")
    m = np.vstack([t[:3, :3].T, t[:3, 3]])  # rows m0, m1, m2, m3
    return " ".join(f"{x:.12g}" for x in m.ravel())


def _model_chunks(objects, transforms, title: str | None) -> Iterator[str]:
    yield (f'<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" xml:lang="en-US" '
           f'xmlns="{MODEL_NS}">\n')
    if title:
        yield f'<metadata name="Title">{escape(title)}</metadata>\n'
    yield "<resources>\n"
    for k, (name, v, f) in enumerate(objects):
        yield f'<object id="{k + 1}" type="model" name={quoteattr(name)}>\n<mesh>\n<vertices>\n'
        for s in range(0, len(v), _CHUNK):
            block = v[s: s + _CHUNK]
            yield ('<vertex x="%.9g" y="%.9g" z="%.9g"/>\n' * len(block)) % tuple(block.ravel())
        yield "</vertices>\n<triangles>\n"
        for s in range(0, len(f), _CHUNK):
            block = f[s: s + _CHUNK]
            yield ('<triangle v1="%d" v2="%d" v3="%d"/>\n' * len(block)) % tuple(block.ravel().tolist())
        yield "</triangles>\n</mesh>\n</object>\n"
    yield "</resources>\n<build>\n"
    for k, t in enumerate(transforms):
        attr = "" if t is None else f' transform="{_transform_attr(t)}"'
        yield f'<item objectid="{k + 1}"{attr}/>\n'
    yield "</build>\n</model>\n"


def write_3mf(path: str | os.PathLike, objects: Sequence[tuple[str, np.ndarray, np.ndarray]],
              transforms: Sequence[np.ndarray | None] | None = None, *, title: str | None = None) -> Path:
    """Write named meshes into one 3MF file (mm), atomically.

    objects : (name, vertices (k, 3) mm, faces (f, 3)) per part, each mesh in its own frame.
    transforms : a (4, 4) rigid transform per object placing it in the build (column vectors,
        p' = R p + t), or None for none; default: all None.
    Returns the path.
    """
    objs = [(str(name), *_mesh(v, f, f"3MF object {name!r}")) for name, v, f in objects]
    if not objs:
        raise ParameterError("a 3MF file needs at least one object")
    transforms = [None] * len(objs) if transforms is None else list(transforms)
    if len(transforms) != len(objs):
        raise ParameterError(f"got {len(transforms)} transforms for {len(objs)} objects; give one per object")
    for t in transforms:  # check them all before writing anything
        if t is not None:
            _transform_attr(t)
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
            zf.writestr("[Content_Types].xml", CONTENT_TYPES)
            zf.writestr("_rels/.rels", RELS)
            with zf.open("3D/3dmodel.model", "w", force_zip64=True) as fh:
                for chunk in _model_chunks(objs, transforms, title):
                    fh.write(chunk.encode("utf-8"))
    return Path(path)


def write_build_3mf(path: str | os.PathLike, parts: Sequence, packing, build: int = 0,
                    names: Sequence[str] | None = None) -> Path:
    """Write one build of a ``core.fabrication.packing.Packing`` as a 3MF: each placed part an object
    named after it (``names``, else the packing's names), placed by its transform.

    parts : the parts given to ``pack`` ((vertices, faces) pairs or objects with vertices, faces).
    """
    if not 0 <= build < len(packing.builds):
        raise ParameterError(f"build {build} does not exist; the packing has builds 0..{len(packing.builds) - 1}")
    names = list(names) if names is not None else list(packing.names)
    objects, transforms = [], []
    for index, transform in packing.builds[build].placements:
        p = parts[index]
        v, f = (p.vertices, p.faces) if hasattr(p, "vertices") else p
        name = names[index] if index < len(names) else f"part_{index:03d}"
        objects.append((name, v, f))
        transforms.append(transform)
    x, y, z = packing.volume
    title = f"build {build + 1} of {len(packing.builds)} ({x:g} x {y:g} x {z:g} mm)"
    return write_3mf(path, objects, transforms, title=title)
