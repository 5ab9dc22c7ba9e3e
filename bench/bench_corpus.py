"""Real meshes at default parameters: how often `tessera decompose` (and `fabricate`) succeed.

Every model of ../shared/models and ../shared/models/corpus (they stay outside the repository:
without them the benchmark says so and runs the generated cases only) plus generated hard
cases (a thin plate, a torus with a thin handle, a sphere with holes, a part in three bodies, a
CAD block with sharp edges), each at the sizes and cell counts asked, through the command line
as a user runs it (one process per run, with a time limit). Per run: outcome (ok / refused and
why), adaptations by kind, parts, watertight parts, the smallest measured gap, seconds.

    .venv/bin/python -m bench.bench_corpus [--sizes 100 150 250] [--cells 20 60]
                                           [--fabricate] [--strict] [--timeout 900] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("TESSERA_SHARED_MODELS", ROOT.parent / "shared" / "models"))


def generated_cases(folder: Path) -> dict[str, Path]:
    """The hard cases, written as OBJ files into ``folder``: name -> path."""
    import trimesh

    plate = trimesh.creation.box([100.0, 60.0, 3.0]).subdivide_to_size(4.0)
    handle = trimesh.creation.torus(major_radius=40.0, minor_radius=4.0, major_sections=96, minor_sections=24)
    sphere = trimesh.creation.icosphere(4, radius=50.0)
    centres = sphere.triangles_center
    holes = np.zeros(len(sphere.faces), dtype=bool)
    for d in ([1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 0, 1]):
        holes |= centres @ np.asarray(d, dtype=float) > 44.0
    holed = trimesh.Trimesh(sphere.vertices, sphere.faces[~holes])
    bodies = trimesh.util.concatenate([trimesh.creation.icosphere(3, radius=30.0),
                                       trimesh.creation.box([40.0, 40.0, 40.0]).subdivide_to_size(5.0)
                                       .apply_translation([80.0, 0, 0]),
                                       trimesh.creation.icosphere(2, radius=8.0).apply_translation([0, 60.0, 0])])
    block = trimesh.creation.box([80.0, 50.0, 30.0]).subdivide_to_size(3.0)
    cases = {"gen-thin-plate": plate, "gen-thin-handle-torus": handle, "gen-sphere-with-holes": holed,
             "gen-three-bodies": bodies, "gen-cad-block": block}
    out = {}
    for name, mesh in cases.items():
        path = folder / f"{name}.obj"
        mesh.export(path)
        out[name] = path
    return out


def real_models() -> dict[str, Path]:
    """The shared models, or none (said on stderr) when the folder is absent."""
    files = sorted(SHARED.glob("*.obj")) + sorted((SHARED / "corpus").glob("*.obj"))
    if not files:
        print(f"bench_corpus: no models in {SHARED} (they are kept outside the repository): generated cases only",
              file=sys.stderr)
    return {p.stem: p for p in files}


def run_one(command: str, mesh: Path, size: float, cells: int, out: Path, timeout: float, extra=()) -> dict:
    """One CLI run; its outcome and the numbers of its report."""
    exe = Path(sys.executable).with_name("tessera")
    args = [str(exe), command, str(mesh), "--size", f"{size:g}", "--cells", str(cells), "-o", str(out), "--json", "-q",
            *extra]
    start = time.perf_counter()
    try:
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"outcome": "timeout", "reason": f"over {timeout:g} s", "seconds": timeout}
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("tessera: error")] or proc.stderr.splitlines()[-1:]
        return {"outcome": "refused" if proc.returncode == 2 else "crashed", "reason": (lines or ["?"])[-1][:400],
                "seconds": round(seconds, 1)}
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    dec = report.get("decomposition", report)
    parts = report.get("parts") if isinstance(report.get("parts"), list) else None
    entry = {"outcome": "ok", "seconds": round(seconds, 1),
             "adaptations": dict(Counter(a["kind"] for a in dec.get("adaptations", []))),
             "adapted_cells": len(dec.get("adapted_cells", [])), "cells": dec.get("cells"),
             "min_gap_mm": dec.get("min_gap_mm"), "repairs": [r["kind"] for r in (dec.get("mesh") or {}).get("repairs", [])]}
    if command == "decompose" and parts is not None:
        entry["parts"] = len(parts)
        entry["watertight_parts"] = sum(bool(p["watertight"]) for p in parts)
        entry["folded_faces"] = sum(f["faces"] for f in dec.get("skeleton_folds", []))
    elif command == "fabricate":
        import trimesh

        files = sorted((out / "parts").glob("*.stl"))
        entry["parts"] = report.get("shells", 0) + report.get("junctions", 0)
        entry["part_files"] = len(files)
        entry["watertight_parts"] = sum(bool(m.is_watertight and m.is_winding_consistent and m.volume > 0)
                                        for m in (trimesh.load(f, force="mesh") for f in files))
    return entry


def table(rows: list[dict]) -> str:
    """A markdown table: a model a row, a size and cell count a column; then the totals."""
    columns = list(dict.fromkeys((r["command"], r["size_mm"], r["cells_asked"]) for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    at = {(r["model"], r["command"], r["size_mm"], r["cells_asked"]): r for r in rows}
    head = " | ".join(f"{c} {s:g} mm / {n}" for c, s, n in columns)
    lines = [f"| model | {head} |", "|---|" + "---|" * len(columns)]
    for m in models:
        cells = []
        for c, s, n in columns:
            r = at.get((m, c, s, n))
            if r is None:
                cells.append("")
            elif r["outcome"] == "ok":
                kinds = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in sorted(r["adaptations"].items()))
                closed = f", {r['watertight_parts']}/{r.get('part_files', r['parts'])} parts closed" \
                    if "watertight_parts" in r else ""
                if "folded_faces" in r:
                    closed += f", {r['folded_faces']} skeleton faces folded"
                cells.append(f"ok: {r['adapted_cells']}/{r['cells']} cells adapted ({kinds or 'none'}){closed}, "
                             f"gap {r['min_gap_mm']:.2f} mm, {r['seconds']:.0f} s")
            else:
                reason = r["reason"].replace("tessera: error: ", "")
                cells.append(f"**{r['outcome']}**: {reason[:110]}{'...' if len(reason) > 110 else ''}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[100.0, 150.0, 250.0])
    ap.add_argument("--cells", type=int, nargs="+", default=[20, 60])
    ap.add_argument("--fabricate", action="store_true", help="also fabricate at 150 and 250 mm with 40 cells")
    ap.add_argument("--fabricate-only", action="store_true", help="only the fabricate runs (no decompose runs)")
    ap.add_argument("--models", nargs="*", help="only these models (names)")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--json", help="write every run's entry here")
    ap.add_argument("--strict", action="store_true", help="refuse on the first misfit (the behaviour before local "
                                                          "adaptation), for comparison")
    ap.add_argument("--table-from", help="print the markdown table of a --json file written before, and stop")
    args = ap.parse_args(argv)
    if args.table_from:
        print(table(json.loads(Path(args.table_from).read_text())))
        return 0
    with tempfile.TemporaryDirectory(prefix="tessera-corpus-") as tmp:
        tmp = Path(tmp)
        models = {**real_models(), **generated_cases(tmp)}
        if args.models:
            models = {k: v for k, v in models.items() if k in args.models}
        plan = [] if args.fabricate_only else [("decompose", m, s, c) for m in models for s in args.sizes
                                                for c in args.cells]
        if args.fabricate or args.fabricate_only:
            plan += [("fabricate", m, s, 40) for m in models for s in (150.0, 250.0)]
        rows = []
        for k, (command, name, size, cells) in enumerate(plan):
            entry = run_one(command, models[name], size, cells, tmp / f"run{k}", args.timeout,
                            ["--strict"] if args.strict else [])
            entry.update({"command": command, "model": name, "size_mm": size, "cells_asked": cells})
            rows.append(entry)
            print(json.dumps(entry), flush=True)
    for command in ("decompose", "fabricate"):
        mine = [r for r in rows if r["command"] == command]
        if not mine:
            continue
        ok = [r for r in mine if r["outcome"] == "ok"]
        share = [r["adapted_cells"] / max(r["cells"] or 1, 1) for r in ok]
        print(f"{command}: {len(ok)} of {len(mine)} ok ({100 * len(ok) / len(mine):.0f}%); adapted cells per ok run: "
              f"median {100 * float(np.median(share)) if share else 0:.0f}%", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
