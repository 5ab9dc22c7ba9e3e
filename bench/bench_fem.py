"""Benchmark of ``tessera analyse`` (on demand, not part of the tests).

    .venv/bin/python bench/bench_fem.py table2 [--cells 16] [--element-size 2.5] [--out /tmp/bench_fem]
    .venv/bin/python bench/bench_fem.py corpus [--models DIR ...] [--size 150] [--cells 20] [--out ...]

``table2``: the paper's Table 2 case on the built-in chair (base held, 10 N down on a 10 mm patch
in the middle of the seat, MJF PA12): the decomposition with a 2-step and a 3-step skeleton
(1 mm shells), solid skins of 1 and 2 mm and the skin of the 2-step decomposition's volume; prints
the table with the paper's figures beside it and the three goals of issue 22.
``corpus``: each model scaled to ``--size`` mm, decomposed and analysed at the preview element
size against a 2 mm skin, held below 1 mm above its lowest point, 10 N down at its highest point;
what failed is listed with its reason. Raw results (every report.json) go under ``--out``.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.cli import main as tessera  # noqa: E402
from core.errors import TesseraError  # noqa: E402
from core.mesh.intake import open_model  # noqa: E402

#: The paper's Table 2: (configuration, volume cm^3, max displacement mm).
PAPER = {"skin 1 mm": (56, 1.535), "skin 1.122 mm": (63, 1.197), "skin 2 mm": (112, 0.422),
         "decomposition, 2 steps": (63, 0.873), "decomposition, 3 steps": (None, None)}


def _run(args: list[str]) -> dict:
    t = time.perf_counter()
    rc = tessera(args + ["-q"])
    if rc != 0:
        raise TesseraError(f"tessera {' '.join(args)} exited with {rc}")
    out = Path(args[args.index("-o") + 1])
    report = json.loads((out / "report.json").read_text())
    report["wall_s"] = round(time.perf_counter() - t, 1)
    return report


def table2(a) -> int:
    out = Path(a.out)
    common = ["analyse", "chair", "--cells", str(a.cells), "--element-size", str(a.element_size)]
    two = _run(common + ["--steps", "2", "--compare-skins", "1,2", "-o", str(out / "steps2")])
    three = _run(common + ["--steps", "3", "--compare-skins", "none", "--no-equal-volume-skin",
                           "-o", str(out / "steps3")])
    rows = {}
    for c in two["configurations"]:
        label = "decomposition, 2 steps" if c["kind"] == "decomposition" else f"skin {c['name'][5:-2]} mm"
        rows[label] = c
    rows["decomposition, 3 steps"] = three["configurations"][0]
    print(f"chair, {a.cells} cells, element size {a.element_size} mm; wall {two['wall_s']} s + {three['wall_s']} s")
    print("| configuration | volume cm^3 | max displacement mm | max von Mises MPa | nodes | mesh s | solve s "
          "| paper volume cm^3 | paper displacement mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, c in rows.items():
        pv, pd = PAPER.get(label, (None, None))
        print(f"| {label} | {c['volume_mm3'] / 1000:.1f} | {c['max_displacement_mm']:.3f} | {c['max_von_mises_mpa']:.2f} "
              f"| {c['nodes']} | {c['seconds'].get('mesh', 0):.0f} | {c['seconds'].get('solve', 0):.0f} "
              f"| {pv if pv is not None else '-'} | {pd if pd is not None else '-'} |")
    dec2, dec3 = rows["decomposition, 2 steps"], rows["decomposition, 3 steps"]
    skins = sorted((c for c in two["configurations"] if c["kind"] == "skin"), key=lambda c: c["volume_mm3"])
    equal = min(skins, key=lambda c: abs(c["volume_mm3"] - dec2["volume_mm3"]))
    dv = equal["volume_mm3"] / dec2["volume_mm3"] - 1
    print(f"goal 1, equal volume: {equal['name']} ({dv:+.1%} volume) deflects {equal['max_displacement_mm']:.3f} mm, "
          f"the 2-step decomposition {dec2['max_displacement_mm']:.3f} mm: "
          f"{'met' if abs(dv) <= 0.05 and dec2['max_displacement_mm'] < equal['max_displacement_mm'] else 'NOT met'}")
    double = rows["skin 2 mm"]
    r = dec3["max_displacement_mm"] / double["max_displacement_mm"] - 1
    print(f"goal 2, 3 steps against the 2 mm skin (twice the 1 mm shell): {dec3['max_displacement_mm']:.3f} against "
          f"{double['max_displacement_mm']:.3f} mm ({r:+.0%}): {'met' if abs(r) <= 0.25 else 'NOT met'}")
    d = [c["max_displacement_mm"] for c in skins]
    print(f"goal 3, skins by thickness {[c['name'] for c in skins]}: {[round(x, 3) for x in d]}: "
          f"{'monotonic' if all(x > y for x, y in zip(d, d[1:])) else 'NOT monotonic'}")
    (out / "table2.json").write_text(json.dumps({"rows": rows, "cells": a.cells, "element_size": a.element_size}, indent=1))
    return 0


def corpus(a) -> int:
    files = []
    for m in a.models:
        files += [m] if m.endswith(".obj") else sorted(glob.glob(str(Path(m) / "*.obj")))
    print("| model | result | decomposition cm^3 | max displacement mm | skin 2 mm cm^3 | skin max displacement mm "
          "| wall s |")
    print("|---|---|---|---|---|---|---|")
    done = 0
    for f in files:
        name = Path(f).stem
        try:
            v = open_model(f, size=a.size).vertices
            top = v[v[:, 2].argmax()]
            rep = _run(["analyse", f, "--size", str(a.size), "--cells", str(a.cells), "--preview", "--compare-skins", "2",
                        "--no-equal-volume-skin", "--at", *[f"{c:.3f}" for c in top], "-o", str(Path(a.out) / name)])
        except TesseraError as exc:
            print(f"| {name} | failed: {exc} | | | | | |", flush=True)
            continue
        dec, skin = rep["configurations"]
        left = f" ({len(dec['left_out'])} parts left out)" if dec["left_out"] else ""
        print(f"| {name} | solved{left} | {dec['volume_mm3'] / 1000:.1f} | {dec['max_displacement_mm']:.3f} "
              f"| {skin['volume_mm3'] / 1000:.1f} | {skin['max_displacement_mm']:.3f} | {rep['wall_s']} |", flush=True)
        done += 1
    print(f"solved {done} of {len(files)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    t = sub.add_parser("table2")
    t.add_argument("--cells", type=int, default=16)
    t.add_argument("--element-size", type=float, default=2.5)
    t.add_argument("--out", default="/tmp/bench_fem")
    c = sub.add_parser("corpus")
    c.add_argument("--models", nargs="*", default=["/work/shared/models", "/work/shared/models/corpus"])
    c.add_argument("--size", type=float, default=150.0)
    c.add_argument("--cells", type=int, default=20)
    c.add_argument("--out", default="/tmp/bench_fem_corpus")
    a = ap.parse_args(argv)
    return table2(a) if a.what == "table2" else corpus(a)


if __name__ == "__main__":
    raise SystemExit(main())
