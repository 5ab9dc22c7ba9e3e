"""Benchmark of ``tessera partition`` over the shared models (on demand, not part of the tests).

    .venv/bin/python bench/bench_partition.py [--models DIR ...] [--size MM] [--runs N] [--no-greedy]
                                              [--build-volume X Y Z]
                                              [--out /tmp/bench_partition.json]

Per model: parts, seam length, share of parts with zero support area (tolerance 1% of the part's
area), the support area of the best single orientation, the greedy baseline's parts and seams,
seconds, and the learned against plain random runs (best count after N runs each). Models that
intake refuses are listed with the reason. Raw results go to the JSON file.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

import trimesh  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.errors import TesseraError  # noqa: E402
from core.mesh.intake import load_mesh, rescale  # noqa: E402
from core.partition.baselines import greedy  # noqa: E402
from core.partition.params import PartitionParams  # noqa: E402
from core.partition.partition import partition  # noqa: E402

DEFAULT_DIRS = ["/work/shared/models", "/work/shared/models/corpus"]


def _first(history: list[int]) -> int | None:
    """The run (1-based) at which the final best count was first reached."""
    if not history:
        return None
    best = history[-1]
    return next(i + 1 for i, h in enumerate(history) if h == best)


def bench_model(path: str, size: float, runs: int, with_greedy: bool, build_volume=None) -> dict:
    row: dict = {"model": Path(path).stem}
    try:
        mesh = load_mesh(path)
    except TesseraError as e:
        row["refused"] = str(e)
        return row
    mesh = rescale(mesh, size)
    row["faces"] = int(len(mesh.faces))
    t = time.perf_counter()
    try:
        P = partition(mesh.vertices, mesh.faces, PartitionParams(runs=runs, compare=True, build_volume=build_volume))
    except TesseraError as e:
        row["failed"] = str(e)
        return row
    row["seconds"] = round(time.perf_counter() - t, 2)
    tol = P.params.tolerance
    free = [p.support_area <= tol * p.area for p in P.parts]
    vol = sum(p.volume for p in P.parts)
    dec = P.decomposition
    row.update({
        "parts": len(P.parts), "seam_mm": round(P.seam_length, 1),
        "closed_parts": int(sum(trimesh.Trimesh(p.vertices, p.faces, process=False).is_volume for p in P.parts)),
        "fitting_parts": int(sum(p.placement is None or p.placement.fits for p in P.parts)),
        "support_free_parts": int(sum(free)), "support_free_share": round(sum(free) / len(P.parts), 3),
        "support_area_mm2": round(sum(p.support_area for p in P.parts), 1),
        "single_support_mm2": round(P.single_support_area, 1),
        "volume_difference": (vol - P.model_volume) / P.model_volume,
        "skeleton_nodes": P.skeleton.n_nodes, "skeleton_loops": P.skeleton.loops(),
        "subgraphs": dec.count,
        "learned_best": dec.history[-1], "learned_first_run": _first(dec.history),
        "random_best": dec.random_history[-1] if dec.random_history else None,
        "random_first_run": _first(dec.random_history),
        "resplits": sum(c.kind == "resplit" for c in P.cuts),
        "stage_seconds": P.seconds,
    })
    if with_greedy:
        g = greedy(mesh.vertices, mesh.faces, P.params.overhang, tol)
        row.update({"greedy_parts": g["parts"], "greedy_seam_mm": g["seam_mm"],
                    "greedy_support_free": g["support_free_parts"], "greedy_seconds": g["seconds"]})
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="*", default=DEFAULT_DIRS, help="folders (or files) of .obj models")
    ap.add_argument("--size", type=float, default=150.0, help="each model scaled to this largest extent (mm)")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--no-greedy", action="store_true")
    ap.add_argument("--build-volume", type=float, nargs=3, metavar=("X", "Y", "Z"), help="printer build volume, mm")
    ap.add_argument("--out", default="/tmp/bench_partition.json")
    a = ap.parse_args(argv)
    files = []
    for m in a.models:
        files += [m] if m.endswith(".obj") else sorted(glob.glob(str(Path(m) / "*.obj")))
    rows = []
    for f in files:
        row = bench_model(f, a.size, a.runs, not a.no_greedy, tuple(a.build_volume) if a.build_volume else None)
        rows.append(row)
        print(json.dumps(row), flush=True)
        Path(a.out).write_text(json.dumps({"size_mm": a.size, "runs": a.runs, "rows": rows}, indent=1))
    ok = [r for r in rows if "parts" in r]
    cols = ("model", "faces", "parts", "seam_mm", "support_free_share", "single_support_mm2", "greedy_parts",
            "greedy_seam_mm", "seconds", "learned_best", "learned_first_run", "random_best", "random_first_run")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        if "parts" in r:
            print("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
        else:
            print(f"| {r['model']} | refused or failed: {r.get('refused') or r.get('failed')} |")
    if ok:
        parts = sum(r["parts"] for r in ok)
        free = sum(r["support_free_parts"] for r in ok)
        print(f"support-free parts: {free}/{parts} = {free / parts:.1%}; closed: {sum(r['closed_parts'] for r in ok)}, "
              f"fitting the build volume: {sum(r['fitting_parts'] for r in ok)}; largest volume difference "
              f"{max(abs(r['volume_difference']) for r in ok):.2e}")
        g = [r for r in ok if "greedy_parts" in r]
        if g:
            fewer = sum(r["parts"] < r["greedy_parts"] for r in g)
            same = sum(r["parts"] == r["greedy_parts"] for r in g)
            shorter = sum(r["seam_mm"] < r["greedy_seam_mm"] - 0.5 for r in g)
            tied = sum(abs(r["seam_mm"] - r["greedy_seam_mm"]) <= 0.5 for r in g)
            print(f"parts against greedy: fewer on {fewer}/{len(g)}, as many on {same}; "
                  f"seams: shorter on {shorter}/{len(g)}, within 0.5 mm on {tied}")
        slow = max(ok, key=lambda r: r["seconds"])
        print(f"slowest: {slow['model']} ({slow['faces']} faces) {slow['seconds']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
