"""Growth on real meshes: Tessera against MeshLab's geodesic Voronoi from the same seeds.

Every model of ../shared/models and ../shared/models/corpus that intake accepts (repair on),
scaled to 150 mm, with 30 and 200 random seeds (``initial_seeds``, seed 0), in one run:

* Tessera on the mesh itself (``--growth-mesh input``: the input with long edges split) and on
  the uniform growth mesh (``uniform``: an isotropic remesh, fields carried back), each from the
  seeds and from a warm start (``--start voronoi``, "+voronoi"), each timed as
  setup (the growth problem: operators and eigenvalue; for uniform also the remesh and the
  transfer matrix), growth (the engine's clock) and the total a user waits for;
* MeshLab's "Voronoi Vertex Coloring" (``compute_color_by_point_cloud_voronoi_projection``) from
  the same seed vertices, in a subprocess (``bench.meshlab_voronoi``; the filter call alone);
* steps against a geodesic sphere (``core.mesh.models.geodesic_sphere``) with about as many
  vertices as the growth mesh and as many random seeds (the goal: at most 2x);
* accuracy: the area-weighted share of the input's vertices given the cell of a reference, the
  geodesic Voronoi of the seeds by heat-method distances (potpourri3d, one solve per seed) on the
  mesh refined until its edges are at most half its mean edge (about 4x the vertices).

    python -m bench.bench_growth_real [--cells 30 200] [--models NAME ...] [--json OUT] [--write]

potpourri3d is needed for the reference only (``pip install potpourri3d``); without it the
accuracy columns are left empty. ``--write`` replaces the "## Growth on real meshes" section of
BENCHMARKS.md (atomically).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from bench.bench_growth import bench_meshlab
from bench.common import ROOT, replace_section
from core.errors import TesseraError
from core.fields import get_backend
from core.mesh import operators as ops
from core.mesh.intake import load_mesh, rescale
from core.mesh.models import geodesic_sphere
from core.mesh.refine import refine_long_edges
from core.tessellation import seeds as seeding
from core.tessellation.tessellate import MeshContext, TessellationOptions, initial_seeds, tessellate

SHARED = Path(os.environ.get("TESSERA_SHARED_MODELS", ROOT.parent / "shared" / "models"))
SECTION = "## Growth on real meshes"
SIZE = 150.0   # mm, the models' largest extent
#: growth mesh and start of each Tessera run ("+voronoi": the warm start)
VARIANTS = ("input", "uniform", "input+voronoi", "uniform+voronoi")


def model_files(names: list[str] | None) -> list[Path]:
    files = sorted(SHARED.glob("*.obj")) + sorted((SHARED / "corpus").glob("*.obj"))
    return [f for f in files if not names or f.stem in names]


def reference_labels(vertices: np.ndarray, faces: np.ndarray, seeds: np.ndarray) -> np.ndarray | None:
    """(n,) nearest seed (index into seeds) by heat-method geodesic distance on the mesh refined to
    half its mean edge; None without potpourri3d."""
    try:
        import potpourri3d as pp3d
    except ImportError:
        return None
    n = len(vertices)
    fine_v, fine_f = refine_long_edges(vertices, faces, 0.5 * ops.mean_edge_length(vertices, faces))
    solver = pp3d.MeshHeatMethodDistanceSolver(fine_v, fine_f, use_robust=True)
    best = np.full(n, np.inf)
    label = np.full(n, -1, dtype=np.int64)
    for i, s in enumerate(seeds):
        d = solver.compute_distance(int(s))[:n]
        closer = d < best
        best[closer], label[closer] = d[closer], i
    return label


def sphere_steps(n_vertices: int, cells: int, backend, cache: dict) -> tuple[int, int]:
    """Steps of a geodesic sphere of about n_vertices vertices with ``cells`` random seeds."""
    f = max(2, int(round(np.sqrt(max(n_vertices - 2, 1) / 10.0))))
    if (f, cells) not in cache:
        v, fa = geodesic_sphere(f)
        tess = tessellate(MeshContext(v * 50.0, fa), TessellationOptions(cells=cells, growth_mesh="input"), backend)
        cache[(f, cells)] = (len(v), tess.steps)
    return cache[(f, cells)]


def run_model(path: Path, cells: int, backend, meshlab: bool, sphere_cache: dict, log) -> dict:
    mesh = rescale(load_mesh(path), SIZE)
    row: dict = {"model": path.stem, "cells": cells, "vertices": len(mesh.vertices)}
    ctx0 = MeshContext(mesh.vertices, mesh.faces)
    row["edge_irregularity"] = round(ctx0.edge_irregularity, 3)
    seeds = seeding.random_seeds(ctx0.input_mass, ctx0.components[: ctx0.n_input], cells, 0)
    mass = ctx0.input_mass
    ref = reference_labels(mesh.vertices, mesh.faces, seeds)

    def accuracy(labels: np.ndarray) -> float | None:
        return None if ref is None else float(mass[labels == ref].sum() / mass.sum())

    for variant in VARIANTS:
        kind, start = (variant.split("+") + ["seeds"])[:2]
        t0 = time.perf_counter()
        ctx = MeshContext(mesh.vertices, mesh.faces)
        options = TessellationOptions(cells=cells, growth_mesh=kind, start=start)
        try:
            if kind == "input":
                ctx.problem
            else:
                ctx.uniform(cells)
            setup = time.perf_counter() - t0
            if not np.array_equal(initial_seeds(ctx, options), seeds):
                raise RuntimeError("tessellate would place other seeds than the ones MeshLab gets")
            tess = tessellate(ctx, options, backend)
            total = time.perf_counter() - t0
        except TesseraError as exc:
            row[variant] = {"error": str(exc)[:120], "seconds_total": round(time.perf_counter() - t0, 2)}
            log(f"  {path.stem} {cells}: {variant} failed: {exc}")
            continue
        g = tess.growth_mesh
        n_sphere, s_steps = sphere_steps(g["vertices"], cells, backend, sphere_cache)
        row[variant] = {"kind": g["kind"], "growth_vertices": g["vertices"], "steps": tess.steps,
                     "seconds_setup": round(setup, 3), "seconds_growth": round(tess.seconds_growth, 3),
                     "seconds_total": round(total, 3), "sphere_vertices": n_sphere, "sphere_steps": s_steps,
                     "accuracy": accuracy(tess.input_labels.astype(np.int64)),
                     "split_cells": int((tess.cell_pieces(on_input=True) > 1).sum()),
                     "note": g.get("note", "")}
        log(f"  {path.stem} {cells}: {variant} ({g['kind']}, {g['vertices']} v) {tess.steps} steps "
            f"(sphere {s_steps}), growth {tess.seconds_growth:.2f} s, total {total:.2f} s")
    if meshlab:
        m = bench_meshlab(mesh.vertices, mesh.faces, seeds, timeout=300)
        if "error" in m:
            row["meshlab"] = {"error": m["error"]}
        else:
            row["meshlab"] = {"seconds": round(m["seeded"]["seconds"], 4),
                              "accuracy": accuracy(m["seeded"]["labels"])}
        log(f"  {path.stem} {cells}: meshlab {row['meshlab']}")
    return row


def _s(x) -> str:
    return "" if x is None else (f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s")


def _pct(x) -> str:
    return "" if x is None else f"{100 * x:.1f}%"


def table(rows: list[dict]) -> str:
    head = ("| model | cells | vertices | edge CV | growth mesh | growth vertices | steps (sphere) | setup | growth | "
            "total | accuracy | MeshLab time | MeshLab accuracy | total / MeshLab |")
    out = [head, "|" + "---|" * 14]
    for r in rows:
        ml = r.get("meshlab", {})
        for variant in VARIANTS:
            t = r.get(variant)
            if t is None:
                continue
            name = f"{r['model']} | {r['cells']} | {r['vertices']:,} | {r['edge_irregularity']:.2f}"
            if "error" in t:
                out.append(f"| {name} | {variant} | | failed: {t['error']} | | | {_s(t['seconds_total'])} | | | | |")
                continue
            asked = variant.split("+")[0]
            grown = variant if t["kind"] == asked else f"{variant}: grew on {t['kind']} ({t['note']})"
            ratio = "" if not ml.get("seconds") else f"{t['seconds_total'] / ml['seconds']:.0f}x"
            out.append(f"| {name} | {grown} | {t['growth_vertices']:,} | {t['steps']} ({t['sphere_steps']}) | "
                       f"{_s(t['seconds_setup'])} | {_s(t['seconds_growth'])} | {_s(t['seconds_total'])} | "
                       f"{_pct(t['accuracy'])} | {_s(ml.get('seconds'))} | {_pct(ml.get('accuracy'))} | {ratio} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_growth_real", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[30, 200])
    ap.add_argument("--models", nargs="+", help="model names (file stems); default all")
    ap.add_argument("--no-meshlab", action="store_true")
    ap.add_argument("--json", help="write the rows as JSON here")
    ap.add_argument("--write", action="store_true", help="replace the section of BENCHMARKS.md")
    ap.add_argument("--table-from", help="make the table (and --write) from a --json file of an earlier run")
    args = ap.parse_args(argv)
    backend = get_backend("auto")
    if args.table_from:
        rows = json.loads(Path(args.table_from).read_text())
    else:
        files = model_files(args.models)
        if not files:
            print(f"bench_growth_real: no models in {SHARED}", file=sys.stderr)
            return 1

        def log(msg: str) -> None:
            print(msg, file=sys.stderr, flush=True)

        rows, spheres = [], {}
        for path in files:
            for cells in args.cells:
                try:
                    rows.append(run_model(path, cells, backend, not args.no_meshlab, spheres, log))
                except TesseraError as exc:
                    log(f"  {path.stem}: refused by intake: {exc}")
    text = table(rows)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.write:
        when = _dt.date.today().isoformat()
        cpu = platform.processor() or platform.machine()
        body = (f"{SECTION}\n\n`python -m bench.bench_growth_real --write` on {when}: {os.cpu_count()} cores ({cpu}), "
                f"Tessera backend {backend.name} ({backend.device}). Models scaled to {SIZE:.0f} mm, random seeds "
                "(seed 0), the same seed vertices for Tessera and MeshLab. *setup*: the growth problem (for "
                "uniform: the remesh, the transfer matrix and the problem); *total*: setup, seeds and growth, "
                "what a user waits for; *steps (sphere)*: a geodesic sphere with about as many vertices as the "
                "growth mesh and as many seeds; *accuracy*: area share of the input's vertices in the cell of "
                "the heat-method geodesic Voronoi on the mesh refined to half its mean edge; MeshLab: the filter "
                "call alone.\n\n" + text + "\n")
        replace_section(SECTION, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
