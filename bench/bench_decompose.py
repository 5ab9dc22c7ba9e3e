"""Decomposition benchmark: the Stanford bunny scaled to a size (default 150 mm), 50 and 200
voxel-placed cells, default MJF PA12 parameters; seconds per stage (tessellation not counted)
and whether every part came out a closed solid. Goal: <= 10 s for 200 cells on this CPU.

    python -m bench.bench_decompose [--sizes 150 300] [--cells 50 200] [--repeats 3] [--backend auto] [--write]

Each case is decomposed ``--repeats`` times from the same tessellation; the run with the median
total is reported (this VM's neighbours move single runs by about 10%).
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
from core.decomposition.decompose import decompose
from core.errors import TesseraError
from core.fields import get_backend
from core.mesh.intake import load_mesh
from core.decomposition.parts import DecomposeParams
from core.tessellation.tessellate import MeshContext, TessellationOptions, tessellate

SECTION = "## Decomposition"
GOAL_S = 10.0
MODELS = Path(os.environ.get("TESSERA_SHARED_MODELS", Path(__file__).resolve().parents[2] / "shared" / "models"))


def bunny_context(size: float) -> MeshContext:
    mesh = load_mesh(MODELS / "stanford-bunny.obj")
    v = mesh.vertices
    return MeshContext((v - v.min(axis=0)) * (size / float(np.ptp(v, axis=0).max())), mesh.faces)


def bench_case(ctx: MeshContext, cells: int, backend, log, repeats: int = 1) -> dict:
    """The median of ``repeats`` decompositions of one tessellation (all of its runs' totals kept)."""
    tess = tessellate(ctx, TessellationOptions(cells=cells, placement="voxel"), backend=backend)
    runs = []
    for _ in range(repeats):
        wait_quiet(20, log)
        t0 = time.perf_counter()
        try:
            dec = decompose(tess, DecomposeParams(), backend)
        except TesseraError as exc:
            return {"cells": cells, "error": str(exc), "seconds": time.perf_counter() - t0}
        total = time.perf_counter() - t0
        runs.append({"cells": cells, "seconds": total, "stages": dec.timings, "parts": len(dec.parts),
                     "gap": dec.side_gap, "min_gap": dec.exact_gap, "volume": sum(p.volume for p in dec.parts),
                     "narrow": len(dec.report()["narrow_steps_mm"]), "left_out": dec.steps_left_out()["area_mm2"]})
    runs.sort(key=lambda r: r["seconds"])
    return runs[len(runs) // 2] | {"runs": [r["seconds"] for r in runs]}


def _machine() -> str:
    info = machine_info({})
    return f"{info['cpu']}, {info['cores']} cores"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[150.0, 300.0])
    ap.add_argument("--cells", type=int, nargs="+", default=[50, 200])
    ap.add_argument("--repeats", type=int, default=3, help="decompositions per case; the median is reported")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--write", action="store_true", help=f"replace '{SECTION}' in BENCHMARKS.md")
    args = ap.parse_args(argv)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    backend = get_backend(args.backend)
    lines = [SECTION, "", f"`python -m bench.bench_decompose --sizes {' '.join(f'{x:g}' for x in args.sizes)} --cells "
             f"{' '.join(map(str, args.cells))} --repeats {args.repeats} --backend {args.backend}`, {dt.date.today()}, {_machine()}, backend "
             f"{backend.name} [{backend.device}].",
             "Stanford bunny scaled to each size, voxel cells, default parameters (border 4, shell 1, 2 steps of 1 mm, "
             f"inlay 1.5, clearance 0.4 mm). Tessellation not counted; each case is decomposed {args.repeats} times from one tessellation, the median run shown with its stages. Goal: <= {GOAL_S:g} s for 200 cells at 150 mm.", "",
             "| size | cells | total s (median) | runs s | retraction | layout | shells | skeleton | gap check | parts | side gap mm "
             "| min gap mm (exact) | cells with narrower steps | steps left out mm^2 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for size in args.sizes:
        ctx = bunny_context(size)
        for cells in args.cells:
            r = bench_case(ctx, cells, backend, log, args.repeats)
            log(str(r))
            if "error" in r:
                lines.append(f"| {size:g} | {cells} | refused after {r['seconds']:.1f} s: {r['error']} | | | | | | | | | | | |")
                continue
            st = r["stages"]
            runs = ", ".join(f"{x:.2f}" for x in r["runs"])
            lines.append(f"| {size:g} | {cells} | {r['seconds']:.2f} | {runs} | {st['retraction']:.2f} | {st['layout']:.2f} | "
                         f"{st['shells']:.2f} | {st['skeleton']:.2f} | {st['gap check']:.2f} | {r['parts']} | {r['gap']:.3f} | "
                         f"{r['min_gap']:.3f} | {r['narrow']} | {r['left_out']:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        replace_section(SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
