"""Support-free partitioning (core/partition): shapes with known answers, the build volume, bad
parameters and one real model end to end. Every written part must be a closed solid; the parts'
volumes must add up to the model's; each part's support area is measured again here."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from core.errors import TesseraError
from core.mesh.operators import face_areas

m3d = pytest.importorskip("manifold3d")
trimesh = pytest.importorskip("trimesh")

DATA = Path(__file__).resolve().parent / "data"


# --- shapes: well-triangulated capped tubes, united with manifold3d ------------------------------

def tube(p0, p1, r: float, edge: float = 1.5):
    """A closed capped cylinder from p0 to p1 (mm), radius r, triangles about ``edge`` mm."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    h = float(np.linalg.norm(d))
    d /= h
    seg = max(12, int(np.ceil(2 * np.pi * r / edge)))
    nz = max(2, int(np.ceil(h / edge)) + 1)
    nr = max(1, int(np.ceil(r / edge)))
    th = 2 * np.pi * np.arange(seg) / seg
    rings = ([(rad, 0.0) for rad in np.linspace(0, r, nr + 1)[1:-1]] + [(r, z) for z in np.linspace(0, h, nz)]
             + [(rad, h) for rad in np.linspace(r, 0, nr + 1)[1:-1]])
    V = [np.array([[0.0, 0, 0]])]
    for k, (rad, z) in enumerate(rings):
        a = th + (k % 2) * np.pi / seg
        V.append(np.stack([rad * np.cos(a), rad * np.sin(a), np.full(seg, z)], 1))
    V.append(np.array([[0.0, 0, h]]))
    V = np.concatenate(V)
    F = [[0, 1 + (i + 1) % seg, 1 + i] for i in range(seg)]
    for k in range(len(rings) - 1):
        a, b = 1 + k * seg, 1 + (k + 1) * seg
        for i in range(seg):
            i1 = (i + 1) % seg
            if k % 2 == 0:
                F += [[a + i, a + i1, b + i], [a + i1, b + i1, b + i]]
            else:
                F += [[a + i, a + i1, b + i1], [a + i, b + i1, b + i]]
    top, last = len(V) - 1, 1 + (len(rings) - 1) * seg
    F += [[top, last + i, last + (i + 1) % seg] for i in range(seg)]
    z = np.array([0, 0, 1.0])
    v = np.cross(z, d)
    s, c = np.linalg.norm(v), z @ d
    if s < 1e-12:
        R = np.eye(3) if c > 0 else np.diag([1.0, -1, -1])
    else:
        k = v / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * K + (1 - c) * K @ K
    V = V @ R.T + p0
    return m3d.Manifold(m3d.Mesh64(vert_properties=np.ascontiguousarray(V),
                                   tri_verts=np.ascontiguousarray(np.array(F), dtype=np.uint64)))


def solid(parts) -> tuple[np.ndarray, np.ndarray]:
    m = m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)
    mesh = m.to_mesh64()
    return np.array(mesh.vert_properties[:, :3], float), np.array(mesh.tri_verts, np.int64)


def t_shape():
    """A vertical tube (flat foot) under a horizontal bar: 2 parts at least (the bar standing on a
    cap, the stem cut off below it)."""
    return solid([tube((0, 0, 0), (0, 0, 68), 8), tube((-40, 0, 68), (40, 0, 68), 8)])


def y_shape(deg: float = 60.0):
    """A vertical stem with two branches at +-deg from vertical: with flat ends and deg = 60, 3
    parts (stem, each branch standing on its cut)."""
    a = np.radians(deg)
    L = 50
    return solid([tube((0, 0, 0), (0, 0, 52), 8), tube((0, 0, 50), (L * np.sin(a), 0, 50 + L * np.cos(a)), 7),
                  tube((0, 0, 50), (-L * np.sin(a), 0, 50 + L * np.cos(a)), 7)])


# --- helpers -------------------------------------------------------------------------------------

def _write_obj(path: Path, v: np.ndarray, f: np.ndarray) -> Path:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(args: list[str]) -> dict:
    from core.partition.command import add_arguments, run

    p = argparse.ArgumentParser()
    add_arguments(p)
    assert run(p.parse_args(args)) == 0
    out = Path(args[args.index("-o") + 1])
    return json.loads((out / "report.json").read_text())


def _check_parts(report: dict, overhang: float, model_volume: float, tolerance: float = 0.01,
                 all_free: bool = True) -> list:
    """Every written part closed, on z = 0, its support measured again on the file (as printed:
    up = +z) and equal to the report's; all support-free when all_free; volumes add up."""
    from core.partition.overhang import overhang_areas

    meshes, total = [], 0.0
    for part in report["parts"]:
        m = trimesh.load(part["file"], force="mesh")
        assert m.is_watertight and m.is_volume, part["name"]
        assert abs(m.bounds[0, 2]) < 1e-3, f"{part['name']} does not stand on z = 0"
        v, f = np.asarray(m.vertices), np.asarray(m.faces)
        support = float(overhang_areas(v, f, np.array([[0.0, 0, 1]]), overhang)[0])
        area = float(face_areas(v, f).sum())
        assert support == pytest.approx(part["support_area_mm2"], rel=0.02, abs=0.5), part["name"]
        assert part["support_free"] == (support <= tolerance * area + 1e-6), part["name"]
        if all_free:
            assert support <= tolerance * area + 1e-6, f"{part['name']}: {support:.1f} mm^2 of support of {area:.0f}"
        total += float(m.volume)
        meshes.append(m)
    assert abs(total - model_volume) <= 0.005 * model_volume
    return meshes


def _volume(v, f) -> float:
    return float(m3d.Manifold(m3d.Mesh64(vert_properties=np.array(v, dtype=np.float64, order="C"),
                                         tri_verts=np.array(f, dtype=np.uint64, order="C"))).volume())


# --- tests ---------------------------------------------------------------------------------------

def test_y_shape_three_parts(tmp_path):
    v, f = y_shape()
    rep = _run([str(_write_obj(tmp_path / "y.obj", v, f)), "-o", str(tmp_path / "out"), "--runs", "100"])
    assert rep["totals"]["parts"] == 3
    assert rep["totals"]["cuts"] == 2
    _check_parts(rep, 45.0, _volume(v, f))
    assert rep["single_orientation"]["support_area_mm2"] > 100     # one orientation needs support


def test_t_shape_support_free(tmp_path):
    v, f = t_shape()
    rep = _run([str(_write_obj(tmp_path / "t.obj", v, f)), "-o", str(tmp_path / "out"), "--runs", "100"])
    assert 2 <= rep["totals"]["parts"] <= 3          # the known minimum is 2
    _check_parts(rep, 45.0, _volume(v, f))
    search = rep["search"]
    for h in (search["history_learned"], search["history_random"]):
        assert len(h) == 100 and all(a >= b for a, b in zip(h, h[1:]))   # best count never grows


def test_support_free_model_is_one_part(tmp_path):
    v, f = solid([tube((0, 0, 0), (0, 0, 60), 8)])
    rep = _run([str(_write_obj(tmp_path / "i.obj", v, f)), "-o", str(tmp_path / "out"), "--runs", "50"])
    assert rep["totals"]["parts"] == 1 and rep["totals"]["cuts"] == 0
    assert rep["totals"]["seam_length_mm"] == 0
    _check_parts(rep, 45.0, _volume(v, f))


def test_larger_than_build_volume(tmp_path):
    v, f = solid([tube((0, 0, 0), (0, 0, 300), 10, edge=3.0)])
    rep = _run([str(_write_obj(tmp_path / "long.obj", v, f)), "-o", str(tmp_path / "out"), "--runs", "50",
                "--build-volume", "100", "100", "100"])
    assert rep["totals"]["parts"] >= 2
    for part in rep["parts"]:
        assert part["fits_build_volume"]
        assert all(s <= 100 + 1e-6 for s in part["bbox_mm"])
    meshes = _check_parts(rep, 45.0, _volume(v, f))
    for m in meshes:
        assert np.all(np.ptp(m.vertices, axis=0) <= 100 + 1e-3)


def test_wider_than_build_volume_is_cut_across_its_width(tmp_path):
    """A slab lying flat, wider than the printer but not taller: the fit cuts are vertical (across
    its length), every part fits; a build volume far too small is refused quickly, not looped on."""
    box = trimesh.creation.box(extents=(250.0, 40.0, 10.0))
    v, f = np.asarray(box.vertices) + [125.0, 20.0, 5.0], np.asarray(box.faces)
    path = str(_write_obj(tmp_path / "slab.obj", v, f))
    rep = _run([path, "-o", str(tmp_path / "out"), "--runs", "20", "--build-volume", "100", "100", "100"])
    assert rep["totals"]["parts"] >= 3
    assert all(p["fits_build_volume"] for p in rep["parts"])
    fit = [c for c in rep["cuts"] if c["kind"] == "build_volume"]
    assert fit and all(abs(c["normal"][2]) < 1e-6 for c in fit)
    _check_parts(rep, 45.0, 250.0 * 40.0 * 10.0)
    with pytest.raises(TesseraError, match="too small for this model"):
        _run([path, "-o", str(tmp_path / "tiny"), "--runs", "5", "--build-volume", "2", "2", "2"])


@pytest.mark.parametrize("args, words", [
    (["--overhang", "0"], "overhang"), (["--overhang", "95"], "overhang"), (["--runs", "0"], "runs"),
    (["--build-volume", "100", "-5", "100"], "build-volume"), (["--connector", "glue"], "connector"),
    (["--seed", "-1"], "seed"),
])
def test_bad_parameters(tmp_path, args, words):
    v, f = solid([tube((0, 0, 0), (0, 0, 30), 5, edge=3.0)])
    path = str(_write_obj(tmp_path / "i.obj", v, f))
    with pytest.raises(TesseraError, match=words):
        _run([path, "-o", str(tmp_path / "out")] + args)


def test_missing_file(tmp_path):
    with pytest.raises(TesseraError, match="not found"):
        _run([str(tmp_path / "nope.obj"), "-o", str(tmp_path / "out")])


def test_real_model_end_to_end(tmp_path):
    from core.mesh.intake import load_mesh, rescale

    rep = _run([str(DATA / "spot.obj"), "--size", "120", "-o", str(tmp_path / "out"), "--png", "--runs", "100"])
    mesh = rescale(load_mesh(DATA / "spot.obj"), 120)
    _check_parts(rep, 45.0, _volume(mesh.vertices, mesh.faces), all_free=False)
    out = tmp_path / "out"
    assert (out / "preview.png").stat().st_size > 1000
    text = (out / "skeleton.obj").read_text()
    assert text.count("\nv ") == rep["skeleton"]["nodes"] and text.count("\nl ") == rep["skeleton"]["arcs"]
    assert rep["totals"]["parts"] == len(list((out / "parts").glob("part_*.stl")))
    assert rep["totals"]["support_free_parts"] >= rep["totals"]["parts"] - 1
    assert rep["totals"]["support_area_mm2"] < 0.2 * rep["single_orientation"]["support_area_mm2"]
    assert rep["search"]["best_count_learned"] is not None and rep["search"]["best_count_random"] is not None
    assert rep["single_orientation"]["support_area_mm2"] > rep["totals"]["support_area_mm2"]


def test_pin_connectors_keep_parts_closed(tmp_path):
    pytest.importorskip("cadquery")
    v, f = y_shape()
    rep = _run([str(_write_obj(tmp_path / "y.obj", v, f)), "-o", str(tmp_path / "out"), "--runs", "100",
                "--connector", "pin"])
    assert rep["parameters"]["connector"].startswith("pin")
    placed = [c["connector"] for c in rep["cuts"]]
    assert placed and all(c["placed"] for c in placed), placed
    volume = 0.0
    for part in rep["parts"]:
        m = trimesh.load(part["file"], force="mesh")
        assert m.is_watertight and m.is_volume and abs(m.bounds[0, 2]) < 1e-3
        volume += m.volume
        assert part["support_free"], (part["name"], part["support_area_mm2"])
    # a boss in one part, its hole (with clearance) in the other: a little less material in all
    assert 0.97 * _volume(v, f) < volume < _volume(v, f)


def _skeleton(points, edges, radius=1.0):
    from core.curve_skeleton import CurveSkeleton

    nodes = np.asarray(points, dtype=float)
    e = np.sort(np.asarray(edges, dtype=np.int64), axis=1)
    return CurveSkeleton(nodes, e, np.arange(len(nodes)), np.full(len(nodes), radius), {"spacing_mm": 1.0})


def test_trim_bfs_known_counts():
    from core.partition.trim_bfs import decompose_skeleton

    line = _skeleton([[0, 0, z] for z in range(10)], [[i, i + 1] for i in range(9)])
    assert decompose_skeleton(line, runs=20).count == 1
    # an L: a vertical arm and a horizontal one (90 degrees apart): 2 subgraphs at 45 degrees
    pts = [[0, 0, z] for z in range(6)] + [[x, 0, 5] for x in range(1, 6)]
    ell = _skeleton(pts, [[i, i + 1] for i in range(10)])
    d = decompose_skeleton(ell, runs=50)
    assert d.count == 2
    # a printer that prints down to 30 degrees (cone of 60) takes the L in one part; a 50-degree
    # bend (half-span 25 degrees) fits the 45-degree cone but not the 20-degree cone of overhang 70
    assert decompose_skeleton(ell, overhang_deg=30, runs=50).count == 1
    bend = _skeleton([[0, 0, z] for z in range(6)] + [[0.77 * k, 0, 5 + 0.64 * k] for k in range(1, 6)],
                     [[i, i + 1] for i in range(10)])
    assert decompose_skeleton(bend, overhang_deg=45, runs=50).count == 1
    assert decompose_skeleton(bend, overhang_deg=70, runs=50).count == 2
    # a star of 6 arms in the plane: arms 60 degrees apart, two per 90-degree cone -> 3
    star = [[0, 0, 0]]
    edges = []
    for k in range(6):
        a = np.pi / 3 * k
        for r in range(1, 5):
            star.append([r * np.cos(a), r * np.sin(a), 0])
            edges.append([0 if r == 1 else len(star) - 2, len(star) - 1])
    assert decompose_skeleton(_skeleton(star, edges), runs=200).count == 3


def test_trim_bfs_build_volume():
    from core.partition.trim_bfs import decompose_skeleton

    line = _skeleton([[0, 0, z] for z in range(0, 300, 5)], [[i, i + 1] for i in range(59)], radius=5.0)
    d = decompose_skeleton(line, build_volume=(100, 100, 100), runs=20)
    assert d.count >= 2           # 300 mm does not fit 100 mm (173 mm on the diagonal)
    assert decompose_skeleton(line, runs=20).count == 1
