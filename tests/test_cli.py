"""The ``tessera`` command line: outputs, options, user errors, the other subcommands.

Everything runs in-process through ``core.cli.main`` except one subprocess run of the
installed console script. Meshes are small icospheres written to temporary files.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import requires_opencl

N_CELLS = 12
ICO_LEVEL = 3  # 642 vertices, 1280 faces
ICO_VERTICES = 10 * 4**ICO_LEVEL + 2
ICO_FACES = 20 * 4**ICO_LEVEL

_PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "<i2", "ushort": "<u2",
              "int16": "<i2", "uint16": "<u2", "int": "<i4", "uint": "<u4", "int32": "<i4", "uint32": "<u4",
              "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8"}
_INTEGER_TYPES = {"char", "uchar", "int8", "uint8", "short", "ushort", "int16", "uint16", "int", "uint",
                  "int32", "uint32"}


# ---------------------------------------------------------------------------------------------
# helpers


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``core.cli.main(argv)`` with stdout and stderr captured: (exit code, stdout, stderr)."""
    from core.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 1
    return rc, out.getvalue(), err.getvalue()


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, dtype=float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces).tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_ply(path: Path) -> dict:
    """Minimal binary little-endian PLY reader (Tessera's own layout: vertex then face element).

    Returns {'header': [lines], 'types': {vertex property: type}, 'vertex': structured array,
    'faces': (m, 3) int}.
    """
    data = Path(path).read_bytes()
    marker = b"end_header\n"
    end = data.index(marker) + len(marker)
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply"
    assert "format binary_little_endian 1.0" in header
    elements: list[tuple[str, int, list[list[str]]]] = []
    for line in header:
        parts = line.split()
        if parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property":
            elements[-1][2].append(parts[1:])
    assert [e[0] for e in elements] == ["vertex", "face"], elements
    (_, n_vertices, vprops), (_, n_faces, fprops) = elements
    assert all(p[0] != "list" for p in vprops)
    vdtype = np.dtype([(p[1], _PLY_TYPES[p[0]]) for p in vprops])
    vertex = np.frombuffer(data, dtype=vdtype, count=n_vertices, offset=end)
    offset = end + vdtype.itemsize * n_vertices
    assert fprops == [["list", "uchar", "int", "vertex_indices"]], fprops
    fdtype = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
    face = np.frombuffer(data, dtype=fdtype, count=n_faces, offset=offset)
    assert (face["n"] == 3).all(), "only triangles expected"
    assert offset + fdtype.itemsize * n_faces == len(data), "trailing bytes after the face element"
    return {"header": header, "types": {p[1]: p[0] for p in vprops}, "vertex": vertex,
            "faces": face["v"].astype(np.int64)}


def error_line(rc: int, err: str) -> str:
    """Assert the CLI's user-error contract and return the message."""
    assert rc == 2, f"exit code {rc}, stderr: {err!r}"
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert lines[0].startswith("tessera: error: "), lines[0]
    return lines[0]


# ---------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> dict[str, Path]:
    import trimesh

    from core.mesh.models import icosphere

    d = tmp_path_factory.mktemp("meshes")
    v, f = icosphere(ICO_LEVEL)
    out = {"obj": write_obj(d / "ico.obj", v, f)}
    out["stl"] = d / "ico.stl"
    trimesh.Trimesh(v, f, process=False).export(out["stl"])
    v1, f1 = icosphere(1)
    out["small"] = write_obj(d / "ico1.obj", v1, f1)  # 42 vertices
    v2 = np.r_[v1, v1 * 0.5 + [200.0, 0.0, 0.0]]
    f2 = np.r_[f1, f1 + len(v1)]
    out["two"] = write_obj(d / "two.obj", v2, f2)
    return out


@pytest.fixture(scope="module")
def obj_run(meshes, tmp_path_factory):
    """One tessellate --json run on the OBJ icosphere: (exit code, summary, ply path, stderr)."""
    out = tmp_path_factory.mktemp("run") / "out.ply"
    rc, stdout, stderr = run_cli(["-q", "tessellate", meshes["obj"], "--cells", N_CELLS, "-o", out, "--json",
                                  "--backend", "numpy"])
    summary = json.loads(stdout) if rc == 0 else None
    return rc, summary, out, stderr


# ---------------------------------------------------------------------------------------------
# tessellate


def test_tessellate_json_summary(obj_run):
    rc, s, _, stderr = obj_run
    assert rc == 0, stderr
    for key in ("cells", "vertices", "faces", "seeds", "steps", "seconds_growth", "backend", "device",
                "adjacency", "junctions", "cell_area_mm2", "mesh"):
        assert key in s, f"JSON lacks {key!r}"
    assert s["cells"] == N_CELLS
    assert s["vertices"] == ICO_VERTICES and s["faces"] == ICO_FACES
    assert s["mesh"]["vertices"] == ICO_VERTICES and s["mesh"]["genus"] == 0
    seeds = s["seeds"]
    assert len(seeds) == N_CELLS and all(isinstance(x, int) for x in seeds)
    assert all(0 <= x < ICO_VERTICES for x in seeds) and len(set(seeds)) == N_CELLS
    assert isinstance(s["steps"], int) and s["steps"] > 0
    assert isinstance(s["seconds_growth"], float) and s["seconds_growth"] >= 0.0
    assert s["backend"] == "numpy" and isinstance(s["device"], str) and s["device"]
    adj = s["adjacency"]
    assert len(adj) >= N_CELLS, "a 12-cell sphere has at least 12 borders"
    assert all(len(p) == 2 and 0 <= p[0] < p[1] < N_CELLS for p in adj), adj
    assert len({tuple(p) for p in adj}) == len(adj), "duplicate adjacency pairs"
    assert set(np.unique(adj).tolist()) == set(range(N_CELLS)), "every cell has a neighbour"
    a = s["cell_area_mm2"]
    assert 0.0 < a["min"] <= a["max"] and a["cv"] >= 0.0


def test_tessellate_ply_output(obj_run):
    import trimesh

    rc, s, ply, stderr = obj_run
    assert rc == 0, stderr
    assert ply.exists()
    tm = trimesh.load(ply, process=False)
    assert len(tm.vertices) == s["vertices"] == ICO_VERTICES
    assert len(tm.faces) == ICO_FACES

    p = read_ply(ply)
    assert p["types"].get("cell") in _INTEGER_TYPES, f"'cell' property type {p['types'].get('cell')!r}"
    for c in ("red", "green", "blue"):
        assert p["types"].get(c) == "uchar"
    vert = p["vertex"]
    assert len(vert) == ICO_VERTICES
    assert np.array_equal(p["faces"], np.asarray(tm.faces))
    xyz = np.stack([vert["x"], vert["y"], vert["z"]], axis=1)
    assert np.allclose(xyz, tm.vertices)
    cell = vert["cell"].astype(np.int64)
    assert cell.min() >= 0 and cell.max() < N_CELLS
    assert len(np.unique(cell)) == N_CELLS
    assert np.array_equal(cell[s["seeds"]], np.arange(N_CELLS)), "each seed vertex lies in its own cell"
    field = vert["field"]
    assert np.isfinite(field).all() and field.min() >= 0.0 and field.max() <= 1.0 + 1e-6
    assert np.allclose(field[s["seeds"]], 1.0, atol=1e-3), "the field is 1 at the seeds"

    rgb = np.stack([vert["red"], vert["green"], vert["blue"]], axis=1).astype(np.int64)
    key = rgb[:, 0] * 65536 + rgb[:, 1] * 256 + rgb[:, 2]
    colour_of = np.full(N_CELLS, -1, dtype=np.int64)
    for k in range(N_CELLS):
        ks = np.unique(key[cell == k])
        assert len(ks) == 1, f"cell {k} has {len(ks)} colours"
        colour_of[k] = ks[0]
    for i, j in s["adjacency"]:
        assert colour_of[i] != colour_of[j], f"adjacent cells {i} and {j} share a colour"
    # what the user sees: across every mesh edge between two cells the colours differ
    f = p["faces"]
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    border = cell[e[:, 0]] != cell[e[:, 1]]
    assert border.any()
    assert (key[e[border, 0]] != key[e[border, 1]]).all(), "two touching cells share a colour"


def test_tessellate_stl_input_and_png(meshes, tmp_path):
    from PIL import Image

    out, png = tmp_path / "stl.ply", tmp_path / "views.png"
    rc, stdout, err = run_cli(["-q", "tessellate", meshes["stl"], "--cells", N_CELLS, "-o", out, "--png", png,
                               "--json", "--backend", "numpy"])
    assert rc == 0, err
    s = json.loads(stdout)
    assert s["vertices"] == ICO_VERTICES, "the STL's per-facet corners are merged back"
    assert s["mesh"]["merged_vertices"] > 0
    assert len(read_ply(out)["vertex"]) == ICO_VERTICES
    assert png.exists() and png.stat().st_size > 0
    with Image.open(png) as im:
        assert im.format == "PNG"
        w, h = im.size
        assert w >= 100 and h >= 100
        pixels = np.asarray(im.convert("RGB")).reshape(-1, 3)
    colours = np.unique(pixels, axis=0)
    assert len(colours) >= 8, f"only {len(colours)} distinct colours in the rendering"
    # more than a background: a sizeable part of the picture is coloured (saturated) pixels
    spread = pixels.max(axis=1).astype(int) - pixels.min(axis=1).astype(int)
    assert (spread > 30).mean() > 0.05


def _seeds(mesh: Path, tmp_path: Path, *extra) -> dict:
    out = tmp_path / f"o{len(list(tmp_path.iterdir()))}.ply"
    rc, stdout, err = run_cli(["-q", "tessellate", mesh, "--cells", N_CELLS, "-o", out, "--json",
                               "--backend", "numpy", *extra])
    assert rc == 0, err
    s = json.loads(stdout)
    assert len(s["seeds"]) == N_CELLS and len(set(s["seeds"])) == N_CELLS
    cell = read_ply(out)["vertex"]["cell"]
    assert np.array_equal(cell[s["seeds"]], np.arange(N_CELLS))
    s["_cell"] = cell
    return s


def test_placements_voxel_and_lloyd(meshes, tmp_path):
    voxel = _seeds(meshes["obj"], tmp_path, "--placement", "voxel")
    voxel_other_seed = _seeds(meshes["obj"], tmp_path, "--placement", "voxel", "--seed", "5")
    assert voxel["seeds"] == voxel_other_seed["seeds"], "voxel placement does not depend on --seed"
    lloyd = _seeds(meshes["obj"], tmp_path, "--placement", "lloyd", "--lloyd-iters", "2")
    assert lloyd["seeds"] != voxel["seeds"], "Lloyd iterations moved the voxel seeds"
    assert lloyd["steps"] > voxel["steps"], "Lloyd re-grows the fields"
    assert lloyd["cell_area_mm2"]["cv"] < voxel["cell_area_mm2"]["cv"]


def test_seed_option_is_deterministic(meshes, tmp_path):
    one = _seeds(meshes["obj"], tmp_path, "--seed", "1")
    again = _seeds(meshes["obj"], tmp_path, "--seed", "1")
    other = _seeds(meshes["obj"], tmp_path, "--seed", "2")
    assert one["seeds"] == again["seeds"]
    assert np.array_equal(one["_cell"], again["_cell"])
    assert one["seeds"] != other["seeds"]


@requires_opencl
def test_numpy_and_opencl_backends_agree(meshes, tmp_path):
    a = _seeds(meshes["obj"], tmp_path, "--backend", "numpy")
    b = _seeds(meshes["obj"], tmp_path, "--backend", "opencl")
    assert b["backend"] == "opencl"
    assert a["seeds"] == b["seeds"]
    agreement = float((a["_cell"] == b["_cell"]).mean())
    assert agreement >= 0.999, f"backends agree on {agreement:.4f} of vertices"


# ---------------------------------------------------------------------------------------------
# user errors: exit code 2, one line on stderr, no traceback


def test_error_missing_file(tmp_path):
    msg = error_line(*run_cli(["tessellate", tmp_path / "nope.obj", "-o", tmp_path / "o.ply"])[::2])
    assert "not found" in msg


def test_error_unsupported_suffix(tmp_path):
    p = tmp_path / "mesh.xyz"
    p.write_text("0 0 0\n")
    msg = error_line(*run_cli(["tessellate", p, "-o", tmp_path / "o.ply"])[::2])
    assert ".xyz" in msg


def test_error_non_manifold_edge(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    p = write_obj(tmp_path / "fin.obj", v, f)
    msg = error_line(*run_cli(["tessellate", p, "--cells", 1, "--repair", "off", "-o", tmp_path / "o.ply"])[::2])
    assert "non-manifold" in msg and "--repair auto" in msg
    assert not (tmp_path / "o.ply").exists()


def test_info_lists_the_repairs_of_a_non_manifold_edge(tmp_path):
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, -10, 0], [0, 0, 10]], dtype=float)
    p = write_obj(tmp_path / "fin.obj", v, np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]))
    rc, out, err = run_cli(["info", p])
    assert rc == 0, err
    report = json.loads(out)
    assert [r["kind"] for r in report["repairs"]][0] == "non_manifold_edges"
    assert report["repairs"][0]["where_mm"] and report["repairs"][0]["count"] == 1


def test_error_nan_coordinates(tmp_path):
    p = tmp_path / "nan.obj"
    p.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    msg = error_line(*run_cli(["tessellate", p, "--cells", 1, "-o", tmp_path / "o.ply"])[::2])
    assert "NaN" in msg


@pytest.mark.parametrize("cells, words", [(0, "--cells"), (43, "exceeds")])
def test_error_cell_count(meshes, tmp_path, cells, words):
    msg = error_line(*run_cli(["tessellate", meshes["small"], "--cells", cells, "--backend", "numpy",
                               "-o", tmp_path / "o.ply"])[::2])
    assert words in msg and str(cells) in msg


def test_fewer_cells_than_components_gives_each_one_a_cell(meshes, tmp_path, caplog):
    with caplog.at_level("WARNING", logger="tessera"):
        rc, out, err = run_cli(["tessellate", meshes["two"], "--cells", 1, "--backend", "numpy", "--json",
                                "-o", tmp_path / "o.ply"])
    assert rc == 0, err
    assert json.loads(out)["cells"] == 2 and "each piece gets one cell" in caplog.text


def test_error_bad_units(meshes, tmp_path):
    msg = error_line(*run_cli(["tessellate", meshes["small"], "--units", "parsec", "-o", tmp_path / "o.ply"])[::2])
    assert "parsec" in msg


def test_error_empty_file(tmp_path):
    p = tmp_path / "empty.stl"
    p.write_bytes(b"")
    msg = error_line(*run_cli(["tessellate", p, "-o", tmp_path / "o.ply"])[::2])
    assert "empty" in msg


def test_error_output_is_a_directory(meshes, tmp_path):
    out = tmp_path / "taken.ply"
    out.mkdir()
    error_line(*run_cli(["-q", "tessellate", meshes["small"], "--cells", 3, "--backend", "numpy", "-o", out])[::2])


def test_error_demo_output_is_a_file(tmp_path):
    out = tmp_path / "file"
    out.write_text("not a folder")
    error_line(*run_cli(["-q", "demo", "-o", out, "--cells", 3])[::2])


def test_error_bad_option_value_is_one_line(meshes, tmp_path):
    error_line(*run_cli(["tessellate", meshes["small"], "--cells", "abc", "-o", tmp_path / "o.ply"])[::2])


def test_error_through_capsys(capsys, tmp_path):
    """The same contract seen through pytest's own capture (real sys.stderr, not a redirect)."""
    from core.cli import main

    rc = main(["info", str(tmp_path / "missing.off")])
    cap = capsys.readouterr()
    error_line(rc, cap.err)
    assert cap.out == ""


# ---------------------------------------------------------------------------------------------
# info, devices, demo, the console script


def test_info_prints_the_report(capsys, meshes):
    from core.cli import main

    assert main(["info", str(meshes["stl"])]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["vertices"] == ICO_VERTICES and report["faces"] == ICO_FACES
    assert report["components"] == 1 and report["genus"] == 0 and report["boundary_loops"] == 0
    assert report["vertices_in"] == 3 * ICO_FACES and report["merged_vertices"] == 3 * ICO_FACES - ICO_VERTICES


def test_info_units_scale(capsys, meshes):
    from core.cli import main

    assert main(["info", str(meshes["small"]), "--units", "cm"]) == 0
    assert json.loads(capsys.readouterr().out)["scale"] == 10.0


def test_devices(capsys):
    from core.cli import main

    assert main(["devices"]) == 0
    lines = capsys.readouterr().out.splitlines()
    auto = [line for line in lines if line.startswith("auto:")]
    assert len(auto) == 1, lines
    assert auto[0].split()[1] in ("opencl", "numpy")


def test_demo_writes_its_outputs(tmp_path):
    from PIL import Image

    out = tmp_path / "demo"
    rc, stdout, err = run_cli(["-q", "demo", "-o", out, "--cells", 12])
    assert rc == 0, err
    ply, png, js = out / "tessellation.ply", out / "tessellation.png", out / "tessellation.json"
    for p in (ply, png, js):
        assert p.exists() and p.stat().st_size > 0, p
        assert str(p) in stdout
    summary = json.loads(js.read_text())
    assert summary["cells"] == 12 and len(summary["seeds"]) == 12
    cell = read_ply(ply)["vertex"]["cell"]
    assert len(cell) == summary["vertices"]
    assert len(np.unique(cell)) == 12
    parts = json.loads((out / "decomposition" / "report.json").read_text())
    assert len(list((out / "decomposition" / "shells").glob("shell_*.stl"))) == 12
    assert all(p["watertight"] for p in parts["parts"]) and str(out / "decomposition" / "skeleton.stl") in stdout
    with Image.open(png) as im:
        assert im.format == "PNG"


def test_console_script(meshes, tmp_path):
    exe = Path(sys.executable).with_name("tessera")
    assert exe.exists(), f"console script not installed next to {sys.executable}"
    out = tmp_path / "cs.ply"
    proc = subprocess.run([str(exe), "-q", "tessellate", str(meshes["small"]), "--cells", "5",
                           "--backend", "numpy", "-o", str(out), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["cells"] == 5 and s["vertices"] == 42
    assert out.exists() and len(read_ply(out)["vertex"]) == 42
