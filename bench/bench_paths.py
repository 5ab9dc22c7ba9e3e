"""Nonplanar print paths: Tessera's ``slice_paths`` against compas_slicer 0.7.0's interpolation
slicer on the same meshes, base and targets.

Cases: ``y`` (a trunk forking into two unequal arms), ``handle`` (arms that split and join
again, genus 1), ``vase`` (an open vase), from ``core.paths.shapes``; ``bunny`` (the Stanford
bunny of ../shared/models, open at its base, turned z-up, 150 mm tall, decimated to about 12K
vertices with pymeshlab when available) and ``spot`` (closed, turned z-up, 120 mm). The base
and the upper targets are Tessera's (the lowest boundary loop or the z-min band; targets near the
maxima of the base distance) and both tools get the same vertex sets.

Each tool's layers are measured by the same code here: the layer height of a point is its
distance to the previous path of its segment (compas_slicer's vertical layer, Tessera's part;
a segment's first path against the base and the segments printed before), the spread of a
layer is its max / min layer height, coverage the largest distance from the surface (vertices,
face centres, edge midpoints) to the nearest path or the base. compas_slicer runs in its own
venv (``bench/peers/compas_slicer_setup.sh``) in a subprocess, one case at a time.

    python -m bench.bench_paths [--cases y handle vase bunny spot] [--no-peer]
                                [--peer-python /work/peers/compas-slicer/bin/python]
                                [--json /tmp/bench_paths.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from core.geometry.isolines import SegmentDistance
from core.mesh.intake import from_arrays, load_mesh, rescale
from core.paths import shapes
from core.paths.heat import HeatGeodesics
from core.paths.printdata import coverage
from core.paths.slicer import PathsOptions, slice_paths
from core.paths.targets import choose_base, suggest_targets

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT.parent / "shared" / "models"
PEER_PYTHON = "/work/peers/compas-slicer/bin/python"
PEER_SCRIPT = ROOT / "bench" / "peers" / "compas_slicer_run.py"
LAYER, MIN_H, MAX_H = 1.4, 0.6, 2.0


def _z_up(v: np.ndarray) -> np.ndarray:
    """A y-up model turned z-up (rotation about x by +90 degrees)."""
    return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])


def _decimate(v: np.ndarray, f: np.ndarray, faces: int) -> tuple[np.ndarray, np.ndarray, str]:
    try:
        import pymeshlab
    except ImportError:
        return v, f, "full resolution (pymeshlab missing)"
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=faces, preserveboundary=True, preservenormal=True,
                                                optimalplacement=True, qualitythr=0.5)
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix(), f"decimated to {faces} faces (pymeshlab quadric edge collapse)"


def make_case(name: str) -> tuple[np.ndarray, np.ndarray, str]:
    """(vertices, faces, note) of a case, cleaned by Tessera's intake (mm)."""
    if name in shapes.SHAPES:
        v, f = shapes.SHAPES[name]()
        m = from_arrays(v, f, source=name)
        return m.vertices, m.faces, "generated (core.paths.shapes)"
    if name == "bunny":
        m = load_mesh(MODELS / "stanford-bunny.obj")
        v, f, note = _decimate(_z_up(m.vertices), m.faces, 24000)
        m = rescale(from_arrays(v, f, source="bunny"), 150.0)
        return m.vertices, m.faces, "stanford-bunny.obj z-up at 150 mm, " + note
    if name == "spot":
        m = load_mesh(MODELS / "spot.obj")
        m = rescale(from_arrays(_z_up(m.vertices), m.faces, source="spot"), 120.0)
        return m.vertices, m.faces, "spot.obj z-up at 120 mm (closed)"
    raise SystemExit(f"unknown case {name!r}")


def measure(segments_layers: list[list[list[np.ndarray]]], base: np.ndarray, V: np.ndarray, F: np.ndarray) -> dict:
    """The common measures (module doc). segments_layers: per segment, per layer, polylines (k, 3)
    (closed ones with their first point repeated at the end); base (s, 2, 3). The spread is per
    path (one polyline), as compas_slicer's layers are (a Tessera layer can hold one polyline
    per branch)."""
    heights, spreads, printed, every = [], [], [base], [base]
    lengths = 0.0
    layers = 0
    for seg in segments_layers:
        prev = np.concatenate(printed)
        for layer in seg:
            layer = [p for p in layer if len(p) >= 2]
            if not layer:
                continue
            layers += 1
            sd = SegmentDistance(prev)
            for p in layer:
                h = sd(p)
                heights.append(h)
                spreads.append(float(h.max() / max(h.min(), 1e-3)))
            prev = np.concatenate([np.stack([p[:-1], p[1:]], 1) for p in layer])
            every.append(prev)
            lengths += float(sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in layer))
        printed.append(prev)
    allh = np.concatenate(heights) if heights else np.zeros(1)
    segs = np.concatenate(every)
    cov, cov99, at = coverage(V, F, segs)
    sp = np.array(spreads) if spreads else np.zeros(1)
    return {"layers": layers, "paths": len(spreads), "height_min": float(allh.min()), "height_mean": float(allh.mean()),
            "height_max": float(allh.max()), "spread_worst": float(sp.max()), "spread_median": float(np.median(sp)),
            "coverage": cov, "coverage_p99": cov99, "coverage_at": [float(x) for x in at], "length_mm": lengths,
            "points": int(len(allh))}


def run_tessera(V, F, base_file: str, targets_file: str, union: str, radius: float, partition: bool) -> dict:
    t = time.perf_counter()
    r = slice_paths(V, F, PathsOptions(base=base_file, targets=targets_file, layer_height=LAYER, min_height=MIN_H,
                                       max_height=MAX_H, union=union, radius=radius, partition_saddles=partition))
    seconds = time.perf_counter() - t
    by_part: dict[int, list] = {}
    for layer in r.layers:
        polys = [np.vstack([p.points, p.points[:1]]) if p.closed else p.points for p in layer.polylines]
        by_part.setdefault(layer.part, []).append(polys)
    out = measure([by_part[k] for k in sorted(by_part)], r.base.segments, V, F)
    out.update({"seconds": seconds, "stage_seconds": r.seconds, "saddles": len(r.saddles), "parts": r.parts})
    return out


def run_peer(V, F, base_ids, target_ids, base_segments, union: str, radius: float, python: str,
             cache: Path | None = None) -> dict:
    """compas_slicer on one case in its own venv; its raw output is kept in ``cache`` (a JSON
    file) and read back instead of running again when it exists."""
    if cache is not None and cache.exists():
        data = json.loads(cache.read_text())
        wall = data.get("wall_seconds", 0.0)
    else:
        data, wall = _peer_subprocess(V, F, base_ids, target_ids, union, radius, python)
        if "error" in data:
            return data
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_text(json.dumps(data | {"wall_seconds": wall}))
    layers = [[[np.vstack([np.asarray(p), np.asarray(p)[:1]]) for p in [path]] for path in vl if len(path) >= 2]
              for vl in data["layers"]]
    res = measure(layers, base_segments, V, F)
    res.update({"seconds": data["seconds"]["total"], "stage_seconds": data["seconds"], "wall_seconds": wall,
                "vertical_layers": data.get("vertical_layers"), "saddles": data.get("saddles"),
                "failure": data.get("failure")})
    return res


def _peer_subprocess(V, F, base_ids, target_ids, union: str, radius: float, python: str) -> tuple[dict, float]:
    with tempfile.TemporaryDirectory() as tmp:
        case = Path(tmp) / "case.json"
        out = Path(tmp) / "out.json"
        case.write_text(json.dumps({"vertices": V.tolist(), "faces": F.tolist(), "base": [int(x) for x in base_ids],
                                    "targets": [int(x) for x in target_ids], "layer_height": LAYER,
                                    "min_height": MIN_H, "max_height": MAX_H, "union": union, "radius": radius}))
        t = time.perf_counter()
        proc = subprocess.run([python, str(PEER_SCRIPT), str(case), str(out)], capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - t
        if proc.returncode != 0:
            return {"error": proc.stderr[-2000:], "wall_seconds": wall}, wall
        return json.loads(out.read_text()), wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["y", "handle", "vase", "bunny", "spot"])
    ap.add_argument("--no-peer", action="store_true", help="run Tessera only")
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--peer-smooth", action="store_true", help="also run compas_slicer's smooth union")
    ap.add_argument("--json", default="/tmp/bench_paths.json")
    ap.add_argument("--peer-cache", default="/tmp/bench_paths_peer",
                    help="folder keeping compas_slicer's raw output per case (reused when present; remove to rerun)")
    args = ap.parse_args(argv)
    path = Path(args.json)
    results = json.loads(path.read_text()) if path.exists() else {}
    results["_machine"] = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": sys.version.split()[0],
                           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    for name in args.cases:
        V, F, note = make_case(name)
        hg = HeatGeodesics(V, F)
        base, _ = choose_base(V, F, "auto", 0.5 * LAYER)
        d = hg.distance(base.vertices, base.segments)
        edge = float(np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean())
        targets = suggest_targets(V, F, d, base, max(3 * LAYER, 0.03 * float(d.max()), 2 * edge))
        D = max(float(d[t.vertices].mean()) for t in targets)
        radius = 0.2 * D
        tmp = Path(tempfile.mkdtemp(prefix=f"bench_paths_{name}_"))
        base_file, targets_file = tmp / "base.json", tmp / "targets.json"
        base_file.write_text(json.dumps([{"vertices": base.vertices.tolist()}]))
        targets_file.write_text(json.dumps([{"vertices": t.vertices.tolist()} for t in targets]))
        case = {"vertices": int(len(V)), "faces": int(len(F)), "note": note, "targets": len(targets),
                "radius_mm": radius, "runs": results.get(name, {}).get("runs", {})}
        for union in ("min", "smooth"):
            for part in (False, True):
                key = f"tessera_{union}" + ("_partition" if part else "")
                case["runs"][key] = run_tessera(V, F, str(base_file), str(targets_file), union, radius, part)
                r = case["runs"][key]
                print(f"{name:7s} {key:26s} {r['seconds']:7.2f} s  layers {r['layers']:4d}/{r['paths']:4d}  h {r['height_min']:.2f}/"
                      f"{r['height_mean']:.2f}/{r['height_max']:.2f}  spread {r['spread_worst']:.2f}/{r['spread_median']:.2f}"
                      f"  coverage {r['coverage']:.2f}", flush=True)
        if not args.no_peer:
            target_ids = np.unique(np.concatenate([t.vertices for t in targets]))
            for union in (("min", "smooth") if args.peer_smooth and len(targets) > 1 else ("min",)):
                key = f"compas_slicer_{union}"
                r = run_peer(V, F, base.vertices, target_ids, base.segments, union, radius, args.peer_python,
                             Path(args.peer_cache) / f"{name}_{union}.json")
                case["runs"][key] = r
                if "error" in r:
                    print(f"{name:7s} {key:26s} failed after {r['wall_seconds']:.0f} s: {r['error'][-300:]}", flush=True)
                else:
                    print(f"{name:7s} {key:26s} {r['seconds']:7.2f} s  layers {r['layers']:4d}/{r['paths']:4d}  h {r['height_min']:.2f}/"
                          f"{r['height_mean']:.2f}/{r['height_max']:.2f}  spread {r['spread_worst']:.2f}/"
                          f"{r['spread_median']:.2f}  coverage {r['coverage']:.2f}", flush=True)
        results[name] = case
        path.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
