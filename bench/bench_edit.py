"""Editing benchmark: the paper's Table 1 protocol for active-area edits.

Icospheres with 2,562 / 10,242 / 40,962 / 163,842 vertices, 50 random seeds, then random
insertions; the mean time of an active-area insertion against a full regrowth from the same
seeds, per backend, plus removals, moves, the move-drag preview and the bounded incremental
Dijkstra insertion of a graph Voronoi. Agreement = share of vertices whose label after the
insertions equals that of a full regrowth from the final seeds.

    python -m bench.bench_edit [--sizes 4 5 6 7] [--inserts 100] [--write]
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
import time

import numpy as np

from bench.bench_growth import machine_info, wait_quiet
from bench.common import replace_section
from core.tessellation import topology
from core.editing.editor import TessellationEditor
from core.fields import get_backend
from core.mesh.geodesic import edge_graph, graph_voronoi, insert_seed_bounded
from core.mesh.models import icosphere
from core.tessellation.tessellate import MeshContext, Tessellation, grow_from_seeds

SECTION = "## Editing (active areas)"
PAPER = {4: (50, 33), 5: (51, 58), 6: (78, 158), 7: (148, 701)}  # Titan Xp: active area, full regrowth ms
SEED = 0


def _labels_of(editor: TessellationEditor, state) -> np.ndarray:
    pins = editor.pins()
    return topology.connected_labels(state.labels(), editor.context.edges, pins.vertices, pins.cells,
                                     state.ids, state.vals)


def bench_case(sub: int, backend, inserts: int, others: int, log) -> dict:
    v, f = icosphere(sub)
    ctx = MeshContext(v, f)
    ctx.problem  # noqa: B018 - build operators before timing
    rng = np.random.default_rng(SEED)
    seeds = rng.choice(len(v), 50, replace=False)
    state, steps, _ = grow_from_seeds(ctx, seeds, backend)
    tess = Tessellation(ctx, seeds, state, steps, 0.0, backend.name, backend.device)
    editor = TessellationEditor.from_tessellation(tess, backend)
    picks = rng.choice(len(v), inserts + others, replace=False)
    picks = [int(p) for p in picks if p not in set(seeds.tolist())]
    wait_quiet(30, log)
    ins = [editor.insert_seed(p) for p in picks[:inserts]]
    t0 = time.perf_counter()
    full = editor.full_regrowth()
    full_ms = (time.perf_counter() - t0) * 1000.0
    agreement = float((_labels_of(editor, full) == editor.labels).mean())
    split = int((topology.cell_components(editor.labels, ctx.edges, editor.id_bound)[editor.cell_ids] != 1).sum())
    cells = editor.cell_ids
    rm = [editor.remove_cell(int(c)) for c in rng.choice(cells, others, replace=False)]
    movers = [c for c in editor.cell_ids if editor.cells[c].kind == "seed"]
    mv, pv_first, pv = [], [], []
    for c in rng.choice(movers, others, replace=False):
        own = np.flatnonzero(editor.labels[: ctx.n_input] == c)
        drag = [int(x) for x in rng.choice(own, min(4, len(own)), replace=False) if x != editor.cells[int(c)].pins[0]]
        if not drag:
            continue
        for k, target in enumerate(drag):  # a drag: several previews, then the move
            t0 = time.perf_counter()
            editor.preview_move(int(c), target)
            (pv_first if k == 0 else pv).append((time.perf_counter() - t0) * 1000.0)
        mv.append(editor.move_seed(int(c), drag[-1]))
    g = edge_graph(ctx.input_vertices, ctx.input_edges)
    glabels, gdist = graph_voronoi(g, seeds)
    dj = []
    for k, p in enumerate(picks[:inserts]):
        t0 = time.perf_counter()
        insert_seed_bounded(g, glabels, gdist, p, 50 + k)
        dj.append((time.perf_counter() - t0) * 1000.0)
    mean = lambda reps: float(np.mean([r.ms for r in reps])) if reps else float("nan")  # noqa: E731
    return {"sub": sub, "n": len(v), "backend": backend.name, "inserts": len(ins),
            "insert_ms": mean(ins), "insert_active": float(np.mean([r.active_vertices for r in ins])),
            "full_ms": full_ms, "agreement": agreement, "split": split,
            "remove_ms": mean(rm), "move_ms": mean(mv), "preview_ms": float(np.mean(pv)) if pv else float("nan"),
            "preview_first_ms": float(np.mean(pv_first)) if pv_first else float("nan"),
            "dijkstra_ms": float(np.mean(dj))}


def table(rows: list[dict]) -> str:
    out = ["| vertices | backend | inserts | insert ms (active vertices) | full regrowth ms | speed-up | "
           "remove ms | move ms | drag preview ms (first / next) | Dijkstra insert ms | agreement | split cells | paper insert / full ms |",
           "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        pa, pf = PAPER.get(r["sub"], ("-", "-"))
        out.append(f"| {r['n']:,} | {r['backend']} | {r['inserts']} | {r['insert_ms']:.0f} ({r['insert_active']:,.0f}) | "
                   f"{r['full_ms']:.0f} | {r['full_ms'] / r['insert_ms']:.1f}x | {r['remove_ms']:.0f} | "
                   f"{r['move_ms']:.0f} | {r['preview_first_ms']:.1f} / {r['preview_ms']:.1f} | {r['dijkstra_ms']:.2f} | "
                   f"{100 * r['agreement']:.2f}% | {r['split']} | {pa} / {pf} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_edit", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 5, 6, 7])
    ap.add_argument("--inserts", type=int, default=100)
    ap.add_argument("--numpy-inserts-largest", type=int, default=20,
                    help="insertions on the largest size for the (slow) numpy backend")
    ap.add_argument("--others", type=int, default=10, help="removals and moves per case")
    ap.add_argument("--backends", nargs="+", default=["opencl", "numpy"], choices=["opencl", "numpy"])
    ap.add_argument("--write", action="store_true", help="replace the Editing section of BENCHMARKS.md")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    backends = {name: get_backend(name) for name in args.backends}
    rows = []
    for sub in args.sizes:
        for name, be in backends.items():
            n_ins = args.inserts if not (name == "numpy" and sub == max(args.sizes) and sub >= 7) \
                else args.numpy_inserts_largest
            log(f"size {sub} on {name}: {n_ins} insertions")
            rows.append(bench_case(sub, be, n_ins, args.others, log))
            log(table(rows[-1:]))
    info = machine_info(backends)
    command = "python -m bench.bench_edit " + " ".join(argv if argv is not None else sys.argv[1:])
    text = "\n".join([
        SECTION, "",
        f"Command: `{command.strip()}`  ",
        f"Date: {dt.date.today().isoformat()}  ",
        f"Machine: {info['cpu']}, {info['cores']} cores; no GPU; OpenCL device: {info.get('opencl_device', '-')}",
        "",
        "Icospheres of radius 50 mm, 50 random seeds, then random insertions (one new cell each). Insert, "
        "remove and move times are the editor's compute time per edit (active-area extraction, regrowth "
        "to equilibrium on the sub-problem, write-back; labels not included). Full regrowth = growth from "
        "scratch from the final seed set. Agreement = labels after the insertions against that full "
        "regrowth. Drag preview = `preview_move` (graph Voronoi of the move's active area, fields "
        "untouched): the first update of a drag (after an edit) and the following ones (3 per drag). Dijkstra insert = bounded incremental insertion into a graph Voronoi (no band). "
        "The paper's numbers are on a Titan Xp GPU.",
        "", table(rows), ""])
    print(text)
    if args.write:
        replace_section(SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
