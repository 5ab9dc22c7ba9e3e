"""The ``.tess`` file: a tessellation's whole editing state in one file.

A zip (numpy ``.npz``) holding the input mesh, the fields (slot layout, float64, so a reload
gives bit-identical labels) and a JSON header: format and version, the mesh fingerprint, the
cells (seeds, kind, frozen), the growth parameters, the edit settings and the edit history.
Written atomically.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from .editor import Cell, EditSettings, TessellationEditor
from ..errors import TesseraError
from ..fields import FieldState, GrowthParams
from ..mesh.intake import mesh_fingerprint
from ..tessellation.tessellate import MeshContext

FORMAT = "tessera-tess"
VERSION = 1


def save_tess(editor: TessellationEditor, path: str | os.PathLike) -> Path:
    """Write the editor's state to ``path`` (atomically)."""
    ctx = editor.context
    header = {
        "format": FORMAT,
        "version": VERSION,
        "fingerprint": mesh_fingerprint(ctx.input_vertices, ctx.input_faces),
        "cells": {str(c): asdict(cell) for c, cell in sorted(editor.cells.items())},
        "growth": ctx.params.to_dict(),
        "settings": asdict(editor.settings),
        "history": editor.history,
        "next_id": editor.id_bound,
    }
    with atomic_write(path) as fh:
        np.savez_compressed(
            fh,
            header=np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8),
            input_vertices=ctx.input_vertices,
            input_faces=ctx.input_faces,
            ids=editor.state.ids,
            vals=editor.state.vals,
            base=editor.state.base,
        )
    return Path(path)


def load_tess(path: str | os.PathLike, backend, mesh=None) -> TessellationEditor:
    """Read a ``.tess`` file into an editor on ``backend``.

    mesh : optional SurfaceMesh the file must belong to; a different mesh is refused.
    """
    path = Path(path)
    if not path.exists():
        raise TesseraError(f"{path}: no such .tess file")
    try:
        return _load(path, backend, mesh)
    except TesseraError:
        raise
    except (OSError, EOFError, ValueError, KeyError, TypeError, AttributeError, IndexError,
            zipfile.BadZipFile, zlib.error, json.JSONDecodeError) as exc:
        raise TesseraError(f"{path}: not a readable .tess file, or a damaged one ({type(exc).__name__}: {exc})") from exc


def _load(path: Path, backend, mesh) -> TessellationEditor:
    with np.load(path, allow_pickle=False) as data:
        header = json.loads(bytes(data["header"]).decode("utf-8"))
        arrays = {k: data[k] for k in ("input_vertices", "input_faces", "ids", "vals", "base")}
    if not isinstance(header, dict):
        raise TesseraError(f"{path}: damaged header")
    if header.get("format") != FORMAT:
        raise TesseraError(f"{path}: not a .tess file (format {header.get('format')!r})")
    version = header.get("version")
    if not isinstance(version, int) or version < 1:
        raise TesseraError(f"{path}: damaged header (version {version!r})")
    if version > VERSION:
        raise TesseraError(f"{path}: .tess version {version} is newer than this Tessera understands "
                           f"({VERSION}); update Tessera")
    fingerprint = mesh_fingerprint(arrays["input_vertices"], arrays["input_faces"])
    if fingerprint != header["fingerprint"]:
        raise TesseraError(f"{path}: the stored mesh does not match its fingerprint; the file is damaged")
    if mesh is not None and mesh.fingerprint != fingerprint:
        raise TesseraError(f"{path} was made for a different mesh (fingerprint {fingerprint[:12]}, this mesh "
                           f"{mesh.fingerprint[:12]}); open it with the mesh it was made on")
    params = GrowthParams(**header["growth"])
    ctx = MeshContext(arrays["input_vertices"], arrays["input_faces"], params)
    shape = (len(ctx.vertices), params.slots)
    if arrays["ids"].shape != shape or arrays["vals"].shape != shape or arrays["base"].shape != shape[:1]:
        raise TesseraError(f"{path}: fields of shape {arrays['ids'].shape} do not fit the mesh "
                           f"({len(ctx.vertices)} growth vertices); the file is damaged")
    state = FieldState(arrays["ids"].astype(np.int32), arrays["vals"].astype(np.float64),
                       arrays["base"].astype(np.float64))
    cells = {int(c): Cell(**v) for c, v in header["cells"].items()}
    for c, cell in cells.items():
        if not cell.pins or any(not 0 <= int(p) < ctx.n_input for p in cell.pins):
            raise TesseraError(f"{path}: cell {c} has seeds outside the mesh; the file is damaged")
    return TessellationEditor(ctx, state, cells, backend, EditSettings(**header["settings"]), header["history"],
                              next_id=header.get("next_id"))
