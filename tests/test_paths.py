"""Nonplanar print paths (core/paths, ``tessera paths``): geodesics, unions, layers, saddles,
partitioning, files and errors. Meshes are generated (core.paths.shapes) or read from tests/data."""

from __future__ import annotations

import argparse
import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from core.errors import TesseraError
from core.mesh.intake import from_arrays
from core.paths import shapes
from core.paths.command import add_arguments, run
from core.paths.critical import classify
from core.paths.heat import HeatGeodesics
from core.paths.layers import isolines
from core.paths.printdata import windowed_change
from core.paths.slicer import PathsOptions, slice_paths
from core.paths.unions import union_all, union_chamfer, union_min, union_smooth, union_stairs

DATA = Path(__file__).resolve().parent / "data"


@lru_cache(maxsize=None)
def mesh(name: str):
    v, f = shapes.SHAPES[name]()
    m = from_arrays(v, f, source=name)
    return m.vertices, m.faces


@lru_cache(maxsize=None)
def sliced(name: str, union: str = "min", partition: bool = False, radius: float | None = None):
    V, F = mesh(name)
    return slice_paths(V, F, PathsOptions(union=union, partition_saddles=partition, radius=radius))


def _cli(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    add_arguments(p)
    return run(p.parse_args(argv))


# --- geodesics ------------------------------------------------------------------------------

def test_heat_distance_matches_exact_geodesics():
    """From a cylinder's bottom loop the exact distance is the height; from a sphere's pole the
    arc length. Measured: cylinder max error 0.001% of the height, sphere (10,242 vertices) mean
    0.35% and max 0.8% of the largest distance (potpourri3d's heat method: 0.36% / 0.81%)."""
    V, F = mesh("cylinder")
    d = HeatGeodesics(V, F).distance(np.flatnonzero(V[:, 2] == 0))
    assert np.abs(d - V[:, 2]).max() < 1e-3 * V[:, 2].max()
    from core.mesh.models import icosphere

    v, f = icosphere(5, 50.0)
    pole = int(np.argmax(v[:, 2]))
    exact = 50.0 * np.arccos(np.clip(v @ v[pole] / 2500.0, -1, 1))
    err = np.abs(HeatGeodesics(v, f).distance([pole]) - exact) / exact.max()
    assert err.mean() < 0.005 and err.max() < 0.012


def test_near_field_correction_is_exact_next_to_a_curve():
    """Within a few edges of a source curve the distance is the exact one to the curve."""
    V, F = mesh("cylinder")
    hg = HeatGeodesics(V, F)
    bottom = np.flatnonzero(V[:, 2] == 0)
    ring = np.stack([V[bottom], np.roll(V[bottom], -1, axis=0)], 1)
    d = hg.distance(bottom, ring)
    near = V[:, 2] < 2.0
    assert np.abs(d[near] - V[near, 2]).max() < 0.02


# --- unions ---------------------------------------------------------------------------------

def test_unions_lie_below_the_minimum_and_equal_it_far_from_the_blend():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0, 50, 1000), rng.uniform(0, 50, 1000)
    r = 10.0
    m = union_min(a, b, r)
    for op in (union_smooth, union_chamfer, union_stairs):
        assert (op(a, b, r) <= m + 1e-12).all()
    far = np.abs(a - b) >= r
    assert np.allclose(union_smooth(a, b, r)[far], m[far])
    assert np.allclose(union_smooth(a, a, r), a - r / 4)
    # every union grows with its arguments (the field's bisection relies on it)
    for kind in ("min", "smooth", "chamfer", "stairs"):
        lo = union_all(np.stack([a, b]), kind, r)
        hi = union_all(np.stack([a + 0.5, b + 0.25]), kind, r)
        assert (hi >= lo - 1e-9).all(), kind
    with pytest.raises(TesseraError):
        union_all(np.stack([a, b]), "blend", r)


# --- critical points and isolines -----------------------------------------------------------

def test_height_on_a_sphere_has_one_minimum_one_maximum_no_saddle():
    from core.mesh.models import icosphere

    v, f = icosphere(3, 50.0)
    z = v[:, 2] + 1e-6 * v[:, 0]
    mins, maxs, sad = classify(f, z, np.zeros(len(v), dtype=bool))
    assert len(mins) == 1 and len(maxs) == 1 and len(sad) == 0


def test_isolines_are_closed_oriented_loops_on_a_cylinder():
    V, F = mesh("cylinder")
    lines = isolines(V, F, V[:, 2], np.array([10.0, 30.5]))
    for level, pls in zip((10.0, 30.5), lines):
        assert len(pls) == 1 and pls[0].closed
        p = pls[0].points
        assert np.allclose(p[:, 2], level)
        assert abs(pls[0].length - 2 * np.pi * 20.0) < 0.05
        # the higher side on the left seen from outside: counter-clockwise seen from above
        area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        assert area > 0


# --- the method -----------------------------------------------------------------------------

def test_cylinder_gives_planar_layers_at_the_requested_height():
    r = sliced("cylinder")
    z = [np.concatenate([p.points for p in l.polylines])[:, 2] for l in r.layers]
    assert all(len(l.polylines) == 1 and l.polylines[0].closed for l in r.layers)
    assert max(float(np.ptp(zz)) for zz in z) < 0.02           # each layer planar (mm)
    spacing = np.diff([0.0] + [float(zz.mean()) for zz in z])
    assert np.abs(spacing - spacing.mean()).max() < 0.02
    assert abs(spacing.mean() - 1.4) < 0.05                    # 60 mm / 43 layers = 1.395 mm
    h = r.all_heights()
    assert abs(h.mean() - 1.4) < 0.05 and h.max() - h.min() < 0.02
    assert r.coverage_mm <= 0.5 * 1.4 + 0.01
    assert not r.warnings and not r.saddles


def test_vase_layers_stay_in_range_and_cover_the_surface():
    r = sliced("vase")
    h = r.all_heights()
    assert 1.35 < h.mean() < 1.45 and h.min() > 1.3 and h.max() < 1.55
    assert r.coverage_mm < 0.8 and not r.warnings


def test_y_has_exactly_one_saddle_found_and_partitioned():
    plain = sliced("y")
    cut = sliced("y", partition=True)
    assert [c.kind for c in plain.critical].count("saddle") == 1   # of the base distance
    assert len(plain.saddles) == 1 and len(cut.saddles) == 1      # of the interpolating field
    s = np.array(cut.saddles[0].position)
    assert abs(s[0]) < 3 and 60 < s[2] < 80                      # at the fork, between the arms
    assert cut.cuts == 1 and cut.parts == 3                       # trunk and two arms
    assert plain.parts == 1 and plain.cuts == 0
    # each part prints with one closed path per layer
    assert all(len(l.polylines) == 1 and l.polylines[0].closed for l in cut.layers)
    # the partition narrows the wide layers at the fork (measured: max layer height 2.85 -> 2.54 mm
    # with the min union, 3.02 -> 2.16 mm with the smooth one) and the gap there
    assert cut.all_heights().max() < 0.95 * plain.all_heights().max()
    assert sliced("y", "smooth", True).all_heights().max() < 0.8 * sliced("y", "smooth").all_heights().max()
    assert cut.coverage_mm <= min(plain.coverage_mm, 1.0 + 0.01)     # half of --max-height (2 mm)


def _near_saddle(r, radius: float = 20.0):
    """(polyline, point data, mask of its points within radius mm of the field's saddle) of
    every path that comes that near."""
    s = np.array(r.saddles[0].position)
    for layer in r.layers:
        for pl, d in zip(layer.polylines, layer.data):
            near = np.linalg.norm(pl.points - s, axis=1) < radius
            if near.any() and len(pl.points) > 5:
                yield pl, d, near


def _turn(pl, arm: float = 1.0) -> np.ndarray:
    """(k,) degrees the path turns at each point between the chords to the points 1 mm before
    and after it (along the arc)."""
    p = pl.points
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    total = s[-1] + np.linalg.norm(p[0] - p[-1])
    ss, pp = np.concatenate([s - total, s, s + total]), np.vstack([p, p, p])
    a = np.stack([np.interp(s - arm, ss, pp[:, j]) for j in range(3)], 1)
    b = np.stack([np.interp(s + arm, ss, pp[:, j]) for j in range(3)], 1)
    t1, t2 = p - a, b - p
    c = np.einsum("ij,ij->i", t1, t2) / np.maximum(np.linalg.norm(t1, axis=1) * np.linalg.norm(t2, axis=1), 1e-12)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def test_smooth_union_layer_heights_vary_continuously_across_the_saddle():
    """Criteria, on the paths within 20 mm of the saddle of the Y (no partition):

    - layer height: the largest change over 2 mm of path (|h(s + 1) - h(s - 1)| / 2, mm per mm);
      the min union's kink where the two arms' distances meet makes it jump (measured 0.57),
      the smooth union (default radius, 19 mm) keeps it at 0.38: asserted smooth <= 0.75 x min;
    - orientation: per path the sharpest turn between 1 mm chords, its 90th percentile over the
      paths: the min union's corners turn 58 degrees, the smooth union's 23: asserted <= 0.6 x.
    """
    rate, turn = {}, {}
    for union in ("min", "smooth"):
        r = sliced("y", union)
        rate[union] = max(float(windowed_change(d.height, pl.points, pl.closed, 2.0)[near].max())
                          for pl, d, near in _near_saddle(r))
        turn[union] = float(np.percentile([_turn(pl)[near].max() for pl, d, near in _near_saddle(r)], 90))
    assert rate["smooth"] <= 0.75 * rate["min"], rate
    assert turn["smooth"] <= 0.6 * turn["min"], turn


def test_source_values_keep_uneven_arms_evenly_spaced():
    """The shorter arm is reached earlier (its k < 1), so both arms keep about the layer height."""
    r = sliced("y")
    assert len(r.targets) == 2
    assert max(r.source_values) == 1.0 and 0.7 < min(r.source_values) < 0.95
    h = r.all_heights()
    assert abs(h.mean() - 1.4) < 0.05 and np.median(h) > 1.2


# --- the command, files and errors ------------------------------------------------------------

def _spot() -> Path:
    path = DATA / "spot.obj"
    if not path.is_file():
        pytest.fail(f"test data missing: {path} (tests/data is part of the repository; restore it)")
    return path


def test_command_runs_end_to_end_on_a_real_model(tmp_path, capsys):
    """spot.obj (closed): --base auto takes the z-min band and says so; every file is written."""
    out = tmp_path / "out"
    assert _cli([str(_spot()), "--size", "100", "-o", str(out), "--json", "--png", "--union", "smooth"]) == 0
    report = json.loads(capsys.readouterr().out)
    for name in ("paths.json", "paths.csv", "paths.obj", "segmentation.ply", "report.json", "paths.png"):
        assert (out / name).stat().st_size > 0, name
    assert report["layers"] > 20 and report["base"]["kind"] == "zmin"
    assert any("closed" in n for n in report["notes"])
    assert {"min", "mean", "max"} <= set(report["layer_height_mm"])
    assert all(c["kind"] in ("minimum", "maximum", "saddle") for c in report["critical_points"])
    assert report["seconds"]["total"] > 0
    paths = json.loads((out / "paths.json").read_text())
    pt = paths["layers"][3]["polylines"][0]["points"][0]
    assert set(pt) == {"position", "up", "layer_height", "speed"}
    assert abs(np.linalg.norm(pt["up"]) - 1) < 1e-3 and 10 <= pt["speed"] <= 20
    rows = (out / "paths.csv").read_text().splitlines()
    assert rows[0].startswith("layer,part,polyline,point,x,y,z") and len(rows) == report["points"] + 1
    obj = (out / "paths.obj").read_text()
    assert obj.count("\nl ") == sum(len(l["polylines"]) for l in paths["layers"])
    import trimesh

    ply = trimesh.load(out / "segmentation.ply", process=False)
    assert "part" in ply.metadata["_ply_raw"]["vertex"]["data"].dtype.names


def test_partitioned_y_writes_one_part_id_per_vertex(tmp_path):
    V, F = mesh("y")
    import trimesh

    src = tmp_path / "y.obj"
    trimesh.Trimesh(V, F, process=False).export(src)
    out = tmp_path / "y"
    assert _cli([str(src), "--partition-saddles", "-o", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["parts"] == 3 and report["cuts"] == 1 and len(report["saddles"]) == 1
    ply = trimesh.load(out / "segmentation.ply", process=False)
    part = ply.metadata["_ply_raw"]["vertex"]["data"]["part"]
    assert set(np.unique(part)) == {0, 1, 2}


def test_targets_file_with_vertices_and_polylines(tmp_path):
    V, F = mesh("y")
    top = np.flatnonzero(V[:, 2] > V[:, 2].max() - 0.5)
    right = V[V[:, 0] > 10]
    tip = right[np.argmax(right[:, 2])]
    targets = tmp_path / "t.json"
    targets.write_text(json.dumps([{"vertices": top.tolist()}, [tip.tolist()]]))
    r = slice_paths(V, F, PathsOptions(targets=str(targets)))
    assert len(r.targets) == 2 and r.targets[0].kind == "vertices" and r.targets[1].kind == "points"
    assert len(r.layers) > 50


@pytest.mark.parametrize("content, words", [
    ("not json at all", "not valid JSON"),
    ("{\"a\": 1}", "non-empty list"),
    ("[[1, 2]]", "[x, y, z]"),
    ("[{\"vertices\": [999999]}]", "out of range"),
    ("[[0, 0, 500]]", "from the surface"),
    ("[{\"points\": [[0, 0, 10]], \"value\": 3}]", "value"),
])
def test_bad_targets_file_is_a_clear_error(tmp_path, content, words):
    bad = tmp_path / "targets.json"
    bad.write_text(content)
    V, F = mesh("cylinder")
    with pytest.raises(TesseraError, match=None) as info:
        slice_paths(V, F, PathsOptions(targets=str(bad)))
    assert words in str(info.value) and "targets" in str(info.value)


def test_bad_parameters_are_clear_errors(tmp_path):
    with pytest.raises(TesseraError, match="min-height.*max-height"):
        _cli(["default", "--min-height", "2.5", "--max-height", "2.0", "-o", str(tmp_path / "a")])
    with pytest.raises(TesseraError, match="layer-height"):
        _cli(["default", "--layer-height", "3", "-o", str(tmp_path / "b")])
    with pytest.raises(TesseraError, match="--base"):
        _cli(["default", "--base", str(tmp_path / "missing.json"), "-o", str(tmp_path / "c")])
    with pytest.raises(TesseraError, match="no such file"):
        _cli(["default", "--targets", str(tmp_path / "missing.json"), "-o", str(tmp_path / "d")])
    with pytest.raises(TesseraError, match="radius"):
        _cli(["default", "--union", "smooth", "--radius", "-1", "-o", str(tmp_path / "e")])
    with pytest.raises(TesseraError):
        _cli([str(tmp_path / "nothing.obj"), "-o", str(tmp_path / "f")])


def test_closed_mesh_with_zmin_base_works():
    """A closed mesh (an icosphere) has no boundary loop: auto and zmin both start at the bottom."""
    from core.mesh.models import icosphere

    v, f = icosphere(3, 30.0)
    for base in ("auto", "zmin"):
        r = slice_paths(v, f, PathsOptions(base=base))
        assert r.base.kind == "zmin" and len(r.layers) > 20
        assert abs(r.all_heights().mean() - 1.4) < 0.15


# --- Tessera's own outputs: shells and the skeleton's top ---------------------------------------

@lru_cache(maxsize=None)
def _default_decomposition():
    """The built-in vase decomposed into 12 cells (numpy backend), as ``tessera paths`` makes it."""
    from core.cli import _decompose_cli, _decompose_params, _parser

    args = _parser().parse_args(["paths", "default", "--cells", "12", "--backend", "numpy", "-o", "unused", "-q"])
    return _decompose_cli(args, _decompose_params(args))


def test_shells_surface_slices_each_shell_on_its_own(tmp_path):
    """--surface shells: one folder per shell, each shell's outer face an open patch sliced from
    its rim; every path lies on that shell's face; the summary counts them all."""
    from core.geometry.distance import TriangleDistance
    from core.paths.sources import shell_surfaces, slice_decomposition, write_surfaces

    dec = _default_decomposition()
    options = PathsOptions()
    shells = shell_surfaces(dec)
    assert len(shells) == len(dec.shells) >= 8
    pairs = slice_decomposition(dec, "shells", options)
    report = write_surfaces(pairs, "shells", tmp_path)
    assert len(report["surfaces"]) == len(shells)
    assert report["layers"] == sum(r["layers"] for r in report["surfaces"]) > len(shells)
    for s, r in pairs:
        assert (tmp_path / s.name / "paths.json").is_file()
        pts = np.concatenate([p.points for layer in r.layers for p in layer.polylines])
        gap = TriangleDistance(s.vertices[s.faces], k=64)(pts)
        assert gap.max() < 1e-6, s.name   # mm: isoline points lie on the mesh edges


def test_skeleton_top_paths_stay_on_the_band(tmp_path, capsys):
    """--surface skeleton-top through the tessera command: every path segment's midpoint lies on
    the skeleton's band (not over a cell), and the report says what was clipped."""
    from core.cli import main
    from core.geometry.distance import TriangleDistance
    from core.paths.sources import skeleton_top_surface

    out = tmp_path / "top"
    assert main(["paths", "default", "--surface", "skeleton-top", "--cells", "12", "--backend", "numpy",
                 "-o", str(out), "--json", "-q"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["surface"] == "skeleton-top" and report["layers"] > 10
    assert any("clipped to the skeleton top" in n for n in report["notes"])
    top = skeleton_top_surface(_default_decomposition())
    band = TriangleDistance(top.vertices[top.faces[top.printed]])
    paths = json.loads((out / "paths.json").read_text())
    pts = [np.array([p["position"] for p in pl["points"]]) for layer in paths["layers"] for pl in layer["polylines"]]
    mids = np.concatenate([(p[1:] + p[:-1]) / 2 for p in pts if len(p) > 1])
    assert np.quantile(band(mids), 0.99) < 0.05     # mm; chords of a curved band leave it by a hair


def test_shells_surface_needs_a_decomposition_caller(tmp_path):
    """Without a way to decompose (core.paths.command.run called on its own), --surface shells is
    a clear error, not a crash."""
    p = argparse.ArgumentParser()
    add_arguments(p)
    with pytest.raises(TesseraError, match="needs a decomposition"):
        run(p.parse_args(["default", "--surface", "shells", "-o", str(tmp_path / "x")]))
