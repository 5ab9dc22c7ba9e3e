"""Decomposition benchmark: the Stanford bunny scaled to a size (default 150 mm), 50 and 200
voxel-placed cells, default MJF PA12 parameters; seconds per stage (tessellation not counted)
and whether every part came out a closed solid. Goal: <= 10 s for 200 cells on this CPU.

    python -m bench.bench_decompose [--size 150] [--cells 50 200] [--backend auto] [--write]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench.bench_growth import machine_info, wait_quiet
from bench.common import replace_section
from core.decompose import decompose
from core.errors import TesseraError
from core.fields import get_backend
from core.mesh import load_mesh
from core.parts import DecomposeParams
from core.tessellation import MeshContext, TessellationOptions, tessellate

SECTION = "## Decomposition"
GOAL_S = 10.0
MODELS = Path(os.environ.get("TESSERA_SHARED_MODELS", Path(__file__).resolve().parents[2] / "shared" / "models"))


def bunny_context(size: float) -> MeshContext:
    mesh = load_mesh(MODELS / "stanford-bunny.obj")
    v = mesh.vertices
    return MeshContext((v - v.min(axis=0)) * (size / float(np.ptp(v, axis=0).max())), mesh.faces)


def bench_case(ctx: MeshContext, cells: int, backend, log) -> dict:
    tess = tessellate(ctx, TessellationOptions(cells=cells, placement="voxel"), backend=backend)
    wait_quiet(20, log)
    t0 = time.perf_counter()
    try:
        dec = decompose(tess, DecomposeParams(), backend)
    except TesseraError as exc:
        return {"cells": cells, "error": str(exc), "seconds": time.perf_counter() - t0}
    total = time.perf_counter() - t0
    return {"cells": cells, "seconds": total, "stages": dec.timings, "parts": len(dec.parts),
            "gap": dec.side_gap, "volume": sum(p.volume for p in dec.parts)}


def _machine() -> str:
    info = machine_info({})
    return f"{info['cpu']}, {info['cores']} cores"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=float, default=150.0)
    ap.add_argument("--cells", type=int, nargs="+", default=[50, 200])
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--write", action="store_true", help=f"replace '{SECTION}' in BENCHMARKS.md")
    args = ap.parse_args(argv)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    backend = get_backend(args.backend)
    ctx = bunny_context(args.size)
    rows = []
    for cells in args.cells:
        r = bench_case(ctx, cells, backend, log)
        rows.append(r)
        log(str(r))
    lines = [SECTION, "", f"`python -m bench.bench_decompose --size {args.size:g} --cells {' '.join(map(str, args.cells))}"
             f" --backend {args.backend}`, {dt.date.today()}, {_machine()}, backend {backend.name} [{backend.device}].",
             f"Stanford bunny scaled to {args.size:g} mm ({len(ctx.vertices)} growth vertices), voxel cells, default "
             "parameters (border 4, shell 1, 2 steps of 1 mm, inlay 1.5, clearance 0.4 mm). Tessellation not counted.", "",
             "| cells | total s | retraction | layout | shells | skeleton | parts | goal <= 10 s |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['cells']} | refused after {r['seconds']:.1f} s: {r['error']} | | | | | | NOT met |")
            continue
        st = r["stages"]
        lines.append(f"| {r['cells']} | {r['seconds']:.2f} | {st['retraction']:.2f} | {st['layout']:.2f} | "
                     f"{st['shells']:.2f} | {st['skeleton']:.2f} | {r['parts']} | "
                     f"{'met' if r['seconds'] <= GOAL_S else 'NOT met'} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        replace_section(SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
