"""The .tess file: bit-identical round trips, the mesh check, damaged files, atomic saves."""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile
from dataclasses import asdict

import numpy as np
import pytest

from conftest import backend, tessellation

from core.editing.editor import EditSettings, TessellationEditor
from core.errors import TesseraError
from core.mesh.intake import from_arrays
from core.mesh.models import icosphere
from core.editing.tessfile import FORMAT, VERSION, load_tess, save_tess

N_CELLS = 30


def fresh_editor(**settings) -> TessellationEditor:
    tess = tessellation("ico4", "numpy", N_CELLS)
    return TessellationEditor.from_tessellation(tess, backend("numpy"), EditSettings(**settings) if settings else None)


def free_vertex(ed: TessellationEditor, cell: int) -> int:
    taken = {p for c in ed.cells.values() for p in c.pins}
    frozen = [c for c, cl in ed.cells.items() if cl.frozen]
    clear = ~np.isin(ed.state.ids[: ed.n_vertices], frozen).any(axis=1)  # no frozen field there
    cand = [v for v in np.flatnonzero((ed.input_labels == cell) & clear) if v not in taken]
    return int(cand[len(cand) // 2])


@pytest.fixture(scope="module")
def edited():
    """An editor with non-default settings and a history of every kind of bookkeeping."""
    ed = fresh_editor(ring=1, coarse_vertices_per_cell=321)
    adj = ed.adjacency()
    ed.insert_seed(free_vertex(ed, 2))
    ed.merge([int(adj[0, 0]), int(adj[0, 1])])
    ed.freeze([9])
    p = ed.context.input_vertices
    ed.seed_line([p[free_vertex(ed, 12)].tolist(), p[free_vertex(ed, 14)].tolist()])
    ed.remove_cell(17)
    ed.move_seed(5, free_vertex(ed, 5))
    ed.undo()
    kinds = {c.kind for c in ed.cells.values()}
    assert {"seed", "merged", "line"} <= kinds and any(c.frozen for c in ed.cells.values())
    return ed


@pytest.fixture(scope="module")
def saved(edited, tmp_path_factory):
    path = tmp_path_factory.mktemp("tess") / "edited.tess"
    out = save_tess(edited, path)
    assert out == path
    return path


def cells_dict(ed: TessellationEditor) -> dict:
    return {c: asdict(cell) for c, cell in ed.cells.items()}


# ---------------------------------------------------------------------------------------------
# round trip


def test_round_trip_is_bit_identical(edited, saved):
    ed = load_tess(saved, backend("numpy"))
    for name, dtype in (("ids", np.int32), ("vals", np.float64), ("base", np.float64)):
        got, want = getattr(ed.state, name), getattr(edited.state, name)
        assert got.dtype == dtype and want.dtype == dtype
        assert np.array_equal(got, want), name
    assert np.array_equal(ed.labels, edited.labels)
    assert cells_dict(ed) == cells_dict(edited)
    assert ed.cell_ids == edited.cell_ids and ed.id_bound == edited.id_bound
    assert asdict(ed.settings) == asdict(edited.settings)
    assert (ed.settings.ring, ed.settings.coarse_vertices_per_cell) == (1, 321)
    assert ed.history == edited.history
    assert [op["op"] for op in ed.history] == ["insert", "merge", "freeze", "seed_line", "remove", "move", "undo"]
    assert ed.context.params.to_dict() == edited.context.params.to_dict()
    assert np.array_equal(ed.context.input_vertices, edited.context.input_vertices)
    assert np.array_equal(ed.context.input_faces, edited.context.input_faces)
    assert np.array_equal(ed.context.vertices, edited.context.vertices)


def _twin(ed: TessellationEditor) -> TessellationEditor:
    """An independent copy of an editor in this session (same context)."""
    cells = {c: type(x)(list(x.pins), x.kind, x.frozen) for c, x in ed.cells.items()}
    return TessellationEditor(ed.context, ed.state.copy(), cells, backend("numpy"), EditSettings(**asdict(ed.settings)),
                              list(ed.history))


def _same_insert(edited, saved):
    loaded, twin = load_tess(saved, backend("numpy")), _twin(edited)
    v = free_vertex(twin, 20)
    ra, rb = loaded.insert_seed(v), twin.insert_seed(v)
    assert ra.to_dict() | {"ms": 0} == rb.to_dict() | {"ms": 0}
    assert cells_dict(loaded) == cells_dict(twin)
    return loaded, twin


def test_loaded_editor_edits_like_the_original(edited, saved):
    loaded, twin = _same_insert(edited, saved)
    assert np.array_equal(loaded.state.ids, twin.state.ids)
    assert np.allclose(loaded.state.vals, twin.state.vals, rtol=0, atol=1e-6)
    assert np.array_equal(loaded.labels, twin.labels)


def test_loaded_editor_edits_bit_identically(edited, saved):
    """Regression: largest_eigenvalue started eigsh from a random vector, so every MeshContext of
    the same mesh had a slightly different dt and edits after a reload drifted from the session's."""
    loaded, twin = _same_insert(edited, saved)
    assert loaded.context.problem.dt == twin.context.problem.dt
    for name in ("ids", "vals", "base"):
        assert np.array_equal(getattr(loaded.state, name), getattr(twin.state, name)), name


def test_file_is_a_plain_npz_with_a_json_header(saved):
    with np.load(saved, allow_pickle=False) as data:
        assert set(data.files) == {"header", "input_vertices", "input_faces", "ids", "vals", "base"}
        assert all(data[k].dtype != object for k in data.files)
        header = json.loads(bytes(data["header"]).decode("utf-8"))
    assert header["format"] == FORMAT and header["version"] == VERSION
    assert len(header["fingerprint"]) == 64


def test_round_trip_of_a_fresh_tessellation(tmp_path):
    ed = fresh_editor()
    path = save_tess(ed, tmp_path / "fresh.tess")
    back = load_tess(path, backend("numpy"))
    assert np.array_equal(back.state.vals, ed.state.vals) and np.array_equal(back.labels, ed.labels)
    assert back.history == [] and back.settings == EditSettings()
    assert cells_dict(back) == {c: {"pins": [int(s)], "kind": "seed", "frozen": False}
                                for c, s in enumerate(tessellation("ico4", "numpy", N_CELLS).seeds)}


# ---------------------------------------------------------------------------------------------
# the mesh check


def test_load_with_its_own_mesh(saved):
    mesh = from_arrays(*icosphere(4))
    ed = load_tess(saved, backend("numpy"), mesh=mesh)
    assert ed.n_vertices == len(mesh.vertices)


@pytest.mark.parametrize("other", ["coarser sphere", "one vertex moved"])
def test_load_onto_a_different_mesh_refused(saved, other):
    v, f = icosphere(3 if other == "coarser sphere" else 4)
    if other == "one vertex moved":
        v = v.copy()
        v[7] *= 1.001
    with pytest.raises(TesseraError, match="different mesh"):
        load_tess(saved, backend("numpy"), mesh=from_arrays(v, f))


# ---------------------------------------------------------------------------------------------
# damaged files


def _npz(**arrays) -> bytes:
    bio = io.BytesIO()
    np.savez(bio, **arrays)
    return bio.getvalue()


def _arrays(raw: bytes) -> dict:
    with np.load(io.BytesIO(raw), allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _with_header(raw: bytes, change=None, header=None, **replace) -> bytes:
    arrays = _arrays(raw)
    h = json.loads(bytes(arrays["header"]).decode("utf-8")) if header is None else header
    if change:
        change(h)
    arrays["header"] = np.frombuffer(json.dumps(h).encode("utf-8"), dtype=np.uint8)
    arrays.update(replace)
    return _npz(**arrays)


def _deflate_garbage(raw: bytes, member: str = "vals.npy") -> bytes:
    """0xff bytes at the start of one member's compressed data (an invalid deflate block)."""
    info = zipfile.ZipFile(io.BytesIO(raw)).getinfo(member)
    name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26:info.header_offset + 30])
    start = info.header_offset + 30 + name_len + extra_len
    d = bytearray(raw)
    d[start:start + 16] = b"\xff" * 16
    return bytes(d)


def _drop(key):
    return lambda h: h.pop(key)


def _set(key, value):
    return lambda h: h.__setitem__(key, value)


DAMAGE = {
    "truncated to half": (lambda raw: raw[: len(raw) // 2], "not a readable"),
    "last bytes cut": (lambda raw: raw[:-7], "not a readable"),
    "random bytes": (lambda raw: np.random.default_rng(5).bytes(4096), "not a readable"),
    "npz without header": (lambda raw: _npz(**{k: v for k, v in _arrays(raw).items() if k != "header"}),
                           "not a readable"),
    "header not utf-8": (lambda raw: _npz(**(_arrays(raw) | {"header": np.frombuffer(b"\xff\xfe{", np.uint8)})),
                         "not a readable"),
    "header not json": (lambda raw: _npz(**(_arrays(raw) | {"header": np.frombuffer(b"{cells:", np.uint8)})),
                        "not a readable"),
    "other format": (lambda raw: _with_header(raw, _set("format", "something-else")), "not a .tess file"),
    "newer version": (lambda raw: _with_header(raw, _set("version", VERSION + 1)), "newer"),
    "stored mesh tampered": (lambda raw: _with_header(raw, input_vertices=_arrays(raw)["input_vertices"] * 1.01),
                             "damaged"),
    "fields of the wrong size": (lambda raw: _with_header(raw, ids=_arrays(raw)["ids"][:-3]), "damaged"),
    "a zip of something else": (lambda raw: _zip_of_text(), "not a readable"),
}

_LOAD_BUG = ("BUG: core/editing/tessfile.py load_tess catches only OSError/ValueError/KeyError/BadZipFile/JSONDecodeError "
             "around np.load, and validates nothing after it: {}")
DAMAGE_BUGS = {
    "empty file": (lambda raw: b"", "EOFError from np.load escapes"),
    "invalid deflate data": (_deflate_garbage, "zlib.error escapes"),
    "header without fingerprint": (lambda raw: _with_header(raw, _drop("fingerprint")), "KeyError outside the try"),
    "header without cells": (lambda raw: _with_header(raw, _drop("cells")), "KeyError outside the try"),
    "header is a list": (lambda raw: _with_header(raw, header=[1, 2, 3]), "AttributeError on header.get"),
    "version a string": (lambda raw: _with_header(raw, _set("version", "2")), "TypeError comparing str > int"),
    "unknown growth parameter": (lambda raw: _with_header(raw, lambda h: h["growth"].update(bogus=1)),
                                 "TypeError from GrowthParams(**)"),
    "unknown cell field": (lambda raw: _with_header(raw, _set("cells", {"0": {"pins": [1], "colour": 3}})),
                           "TypeError from Cell(**)"),
    "vals of the wrong size": (lambda raw: _with_header(raw, vals=_arrays(raw)["vals"][:-3]),
                               "only ids' shape is checked; vals/base of another size load and fail later"),
    "seed out of range": (lambda raw: _with_header(raw, _set("cells", {"0": {"pins": [10**6], "kind": "seed",
                                                                            "frozen": False}})),
                          "pins are not checked against the mesh; the editor fails later with IndexError"),
}


def _zip_of_text() -> bytes:
    bio = io.BytesIO()
    with zipfile.ZipFile(bio, "w") as zf:
        zf.writestr("readme.txt", "hello")
    return bio.getvalue()


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_damaged_file_gives_tessera_error(saved, tmp_path, case):
    damage, message = DAMAGE[case]
    path = tmp_path / "damaged.tess"
    path.write_bytes(damage(saved.read_bytes()))
    with pytest.raises(TesseraError, match=message) as info:
        load_tess(path, backend("numpy"))
    assert str(path) in str(info.value)


@pytest.mark.parametrize("case", sorted(DAMAGE_BUGS))
def test_damaged_file_gives_tessera_error_bugs(saved, tmp_path, case, request):
    damage, why = DAMAGE_BUGS[case]
    path = tmp_path / "damaged.tess"
    path.write_bytes(damage(saved.read_bytes()))
    with pytest.raises(TesseraError):
        ed = load_tess(path, backend("numpy"))
        ed.labels  # a file that loads must at least give labels  # noqa: B018


def test_missing_file(tmp_path):
    with pytest.raises(TesseraError, match="no such .tess file"):
        load_tess(tmp_path / "nope.tess", backend("numpy"))


# ---------------------------------------------------------------------------------------------
# atomic saves


def test_save_leaves_no_temp_files_and_replaces(tmp_path):
    ed = fresh_editor()
    path = tmp_path / "state.tess"
    save_tess(ed, path)
    assert sorted(os.listdir(tmp_path)) == ["state.tess"]
    first = path.read_bytes()
    ed.insert_seed(free_vertex(ed, 4))
    save_tess(ed, path)
    assert sorted(os.listdir(tmp_path)) == ["state.tess"]
    assert path.read_bytes() != first
    back = load_tess(path, backend("numpy"))
    assert len(back.cells) == N_CELLS + 1 and np.array_equal(back.state.vals, ed.state.vals)


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    ed = fresh_editor()
    path = tmp_path / "state.tess"
    save_tess(ed, path)
    old = path.read_bytes()

    def broken(fh, **arrays):
        fh.write(b"PK\x03\x04 half a file")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", broken)
    ed.insert_seed(free_vertex(ed, 4))
    with pytest.raises(OSError):
        save_tess(ed, path)
    assert path.read_bytes() == old
    assert sorted(os.listdir(tmp_path)) == ["state.tess"]


def test_save_creates_missing_folders(tmp_path):
    path = tmp_path / "a" / "b" / "state.tess"
    save_tess(fresh_editor(), path)
    assert path.is_file() and sorted(os.listdir(path.parent)) == ["state.tess"]
